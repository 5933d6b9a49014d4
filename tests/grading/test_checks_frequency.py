"""check_loop_shape and check_frequency_response: right answers pass, wrong ones fail with a
message naming what was measured, and hostile answers never raise."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.analysis.frequency import lead_for_phase_margin
from labkit.controllers import PID
from labkit.grading import check_frequency_response, check_loop_shape, grading_context
from labkit.grading._answers import Unreadable
from labkit.rig.virtual import VirtualRig

GPOS = VirtualRig().continuous_model() * ct.tf([1], [1, 0])
SPEC = dict(min_phase_margin=45.0, crossover=(120.0, 200.0))


def _grade(fn, *args, **kwargs):
    with grading_context(seed=1) as book:
        fn(*args, **kwargs)
    (result,) = book.values()
    return result


def test_a_lead_that_meets_the_spec_passes():
    r = _grade(check_loop_shape, "q", lead_for_phase_margin(GPOS, 50.0, 150.0), GPOS, **SPEC)
    assert r.correct and "PM 50" in r.message


@pytest.mark.parametrize("answer, words", [
    (ct.tf([1 / abs(GPOS(150j))], [1]), "unstable"),              # P at the crossover
    (ct.tf([0.05], [1]), "gain crossover"),                         # stable, too slow
    (ct.tf([1, 0, 0], [1]), "improper"),
    (ct.tf([1], [1, -0.5], 0.01), "discrete"),
    (np.array([1.0, 2.0]), "not a transfer function"),
    (Unreadable("MyLead"), "not a transfer function"),
    ("lead", "not a transfer function"),
])
def test_wrong_and_hostile_controllers_fail_with_a_reason(answer, words):
    r = _grade(check_loop_shape, "q", answer, GPOS, **SPEC)
    assert not r.correct and words in r.message


def test_a_pid_answer_is_its_transfer_function_and_none_is_not_answered():
    r = _grade(check_loop_shape, "q", PID(0.3, 0.0, 0.003, N=2000.0), GPOS,
               min_phase_margin=10.0)
    assert "PM" in r.message
    assert _grade(check_loop_shape, "q", None, GPOS, **SPEC).message == "not yet answered"


def test_a_nan_controller_is_a_wrong_answer_not_a_crash():
    r = _grade(check_loop_shape, "q", ct.tf([math.nan], [1.0]), GPOS, **SPEC)
    assert not r.correct


def test_frequency_response_passes_any_realisation_of_the_right_system():
    ref = ct.sample_system(PID(0.02, 1.0).tf(), 0.005, "tustin")
    w = np.array([0.5, 5.0, 50.0, 500.0])
    twice = ct.tf(2 * ref.num[0][0], 2 * ref.den[0][0], 0.005)   # a common factor
    assert _grade(check_frequency_response, "q", twice, ref, w).correct
    assert _grade(check_frequency_response, "q", ct.ss(ref), ref, w).correct


@pytest.mark.parametrize("answer, words", [
    (lambda ref: ct.sample_system(PID(0.02, 1.0).tf(), 0.005, "backward_diff"), "off by"),
    (lambda ref: ct.sample_system(PID(0.02, 1.0).tf(), 0.01, "tustin"), "dt = 0.01"),
    (lambda ref: PID(0.02, 1.0).tf(), "continuous"),
    (lambda ref: ct.tf([0.0], [1.0], 0.005), "zero or infinite"),
    (lambda ref: {"num": [1]}, "not a transfer function"),
])
def test_frequency_response_names_what_is_wrong(answer, words):
    ref = ct.sample_system(PID(0.02, 1.0).tf(), 0.005, "tustin")
    r = _grade(check_frequency_response, "q", answer(ref), ref, [0.5, 5.0, 50.0, 500.0])
    assert not r.correct and words in r.message
