"""Exercise 08 q4 (the longest sample time for 60° of phase margin): every honest way of
finding it passes on any CPU, and an answer past the crossing gets a note a student can act on.

The phase margin computed near 60° carries noise in its last ~1e-10°, which differs from CPU
to CPU; before, a brentq answer a hair past the grader's own bisection lost the point on an
AVX-512 CPU, with "your longest sample time is 0.007851 s; it should be at most 0.007851 s".
The check cell runs here as it runs when grading: in the grader's process, on the answer.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import numpy as np
import pytest
from scipy.optimize import brentq

from labkit.analysis.digital import discretize_pid, sampled_loop
from labkit.analysis.frequency import loop_margins
from labkit.controllers import PID
from labkit.grading import check_between, grading_context
from labkit.models import DCMotor

SOLUTIONS = Path(__file__).resolve().parents[2] / "solutions"

CHECK = next(c.source for c in nbformat.read(SOLUTIONS / "08_digital_control.ipynb", 4).cells
             if c.source.startswith("# CHECK q4"))
G = DCMotor.preset("lab_pmdc_12v").linear().speed_tf()


def margin_60(ts: float) -> float:
    """The student's function, written as the exercise's setup suggests: PM − 60 (°)."""
    return loop_margins(sampled_loop(G, discretize_pid(PID(kp=0.02, ki=1.0), ts, "tustin"))) \
        .phase_margin - 60.0


def grade_q4(answer):
    with grading_context(seed=1) as book:
        exec(compile(CHECK, "CHECK q4", "exec"), {"Ts_max": answer})
    return book["q4"]


def bisection(steps: int) -> float:
    lo, hi = 1e-4, 0.05
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if margin_60(mid) >= 0 else (lo, mid)
    return lo


def fine_grid() -> float:
    grid = np.arange(0.00780, 0.00790, 1e-6)  # a microsecond apart
    ok = [ts for ts in grid if margin_60(ts) >= 0]
    return float(max(ok))


@pytest.mark.parametrize("method", ["brentq", "brentq's far end", "bisection 20",
                                    "bisection 60", "grid"])
def test_every_honest_method_passes(method):
    answers = {"brentq": lambda: brentq(margin_60, 1e-4, 0.05),
               # past the crossing by solver noise
               "brentq's far end": lambda: brentq(margin_60, 1e-4, 0.05) * (1 + 1e-9),
               "bisection 20": lambda: bisection(20), "bisection 60": lambda: bisection(60),
               "grid": fine_grid}
    answer = answers[method]()
    result = grade_q4(answer)
    assert result.correct, result.message


@pytest.mark.parametrize("answer, words", [
    (0.0080, "your phase margin at Ts_max = 0.008 s is 59."),    # 1.9 % past the crossing
    (0.01, "your sample time is past the crossing"),
    (0.0070, "it should be at least"),                           # 11 % too short
    (1.0, "longest sample time is 1 s; it should be at most 0.05 s"),
    ("0.0078", "not a number"), (None, "not yet answered"),
])
def test_wrong_answers_say_what_to_do(answer, words):
    result = grade_q4(answer)
    assert not result.correct and words in result.message, result.message


def test_a_bound_is_shown_with_the_digits_that_tell_it_from_the_answer():
    with grading_context(seed=1) as book:
        check_between("q", 0.0078506496, high=0.0078506495, name="Ts", unit="s")
    assert book["q"].message == "your Ts is 0.00785065 s; it should be at most 0.007850649 s"
