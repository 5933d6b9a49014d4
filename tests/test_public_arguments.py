"""Every public function refuses NaN, inf and wrong-typed numbers where they make no sense,
with a ValueError that names the argument (a property test over their numeric parameters).

Before: ``PID(kp='2')`` was accepted (``float('2')``), ``alias_frequency(nan, 100)`` returned
nan, ``delay_phase_lag(10, inf)`` inf, ``loop_margins('x')`` raised AttributeError from inside
python-control, and a dataset whose header said ``sample_time: 1e400`` loaded.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from labkit import NPID, PID, DCMotor
from labkit.data import DatasetError, load
from labkit.digital import (
    alias_frequency,
    delay_phase_lag,
    discretize_pid,
    hold_phase_lag,
    sample_time_for_phase_loss,
)
from labkit.frequency import frequency_at_phase, loop_margins
from labkit.metrics import step_metrics
from labkit.tuning import simc, ziegler_nichols, ziegler_nichols_open_loop

G = DCMotor.preset("lab_pmdc_12v").linear().speed_tf()

#: name → (the public callable, arguments it accepts): each float among them is replaced by
#: a bad value in turn.
CASES = {
    "PID": (PID, dict(kp=1.0, ki=1.0, kd=0.1, N=100.0, Ts=0.01, u_min=-5.0, u_max=5.0)),
    "NPID": (NPID, dict(kp=1.0, ki=1.0, kd=0.1, w1=0.5, w2=0.5, w3=0.5, e_max=1.0)),
    "DCMotor": (DCMotor, dict(R=1.0, L=0.1, J=0.01, b=0.01, K=1.0)),
    "delay_phase_lag": (delay_phase_lag, dict(omega=10.0, Ts=0.01, samples=1.0)),
    "hold_phase_lag": (hold_phase_lag, dict(omega=10.0, Ts=0.01)),
    "alias_frequency": (alias_frequency, dict(frequency_hz=1200.0, sample_rate_hz=1000.0)),
    "sample_time_for_phase_loss": (sample_time_for_phase_loss,
                                   dict(crossover=100.0, phase_loss=10.0)),
    "discretize_pid": (discretize_pid, dict(pid=PID(1.0, 1.0), Ts=0.01)),
    "ziegler_nichols": (ziegler_nichols, dict(Ku=10.0, Tu=0.1)),
    "ziegler_nichols_open_loop": (ziegler_nichols_open_loop, dict(K=2.0, L=0.1, T=1.0)),
    "simc": (simc, dict(K=2.0, tau=1.0, theta=0.1)),
    "frequency_at_phase": (frequency_at_phase, dict(loop=G, phase=-90.0)),
}
PARAMETERS = [(case, name) for case, (_, kwargs) in CASES.items()
              for name, value in kwargs.items() if isinstance(value, float)]
BAD = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf]),
                st.floats(allow_nan=False).map(str),          # "2.5": a number, but a string
                st.sampled_from([True, b"1", None, [1.0, 2.0], {"kp": 1}]))


def test_every_case_accepts_its_good_arguments():
    for fn, kwargs in CASES.values():
        fn(**kwargs)


@pytest.mark.parametrize("case, name", PARAMETERS, ids=[f"{c}.{n}" for c, n in PARAMETERS])
@settings(max_examples=15, deadline=None, derandomize=True)
@given(bad=BAD)
def test_a_bad_number_is_refused_by_name(case, name, bad):
    fn, kwargs = CASES[case]
    if bad is None and name in ("N", "Ts", "u_min", "u_max"):
        return  # None is their documented "none" (no filter, continuous, no limit)
    if isinstance(bad, list) and name in ("omega", "frequency_hz"):
        return  # an array of frequencies is what they take
    with pytest.raises(ValueError, match=name):
        fn(**{**kwargs, name: bad})


@pytest.mark.parametrize("call, words", [
    (lambda: PID(kp="2"), "kp must be a number, got '2'"),
    (lambda: alias_frequency(math.nan, 100), "frequency_hz must be finite and >= 0, got nan"),
    (lambda: alias_frequency([10.0, -5.0], 100), "got -5.0 (element 1)"),
    (lambda: delay_phase_lag(10, math.inf), "Ts must be finite, got inf"),
    (lambda: loop_margins("x"), "loop must be a python-control system"),
    (lambda: step_metrics(np.linspace(0, 1, 11), np.full(11, math.nan)), "y"),
])
def test_the_cases_of_the_issue(call, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
        call()


def test_a_dataset_with_an_infinite_sample_time_is_refused(tmp_path):
    path = tmp_path / "inf.csv"
    path.write_text('# labkit-dataset: 1\n# sample_time: 1e400\n'
                    '# units: {"t": "s", "u": "V", "y": "rad/s"}\n'
                    't,u,y\n0,0,0\n0.001,1,0\n0.002,1,0.1\n')
    with pytest.raises(DatasetError, match="sample_time in the metadata is inf"):
        load(path)


def test_a_loop_margins_answer_for_a_real_loop_is_unchanged():
    m = loop_margins(G * ct.tf([0.02, 1.0], [1.0, 0.0]))
    assert math.isfinite(m.phase_margin) and m.stable
