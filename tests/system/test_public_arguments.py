"""Every public function refuses NaN, inf and wrong-typed numbers where they make no sense,
with a ValueError that names the argument (a property test over their numeric parameters).

Before: ``PID(kp='2')`` was accepted (``float('2')``), ``alias_frequency(nan, 100)`` returned
nan, ``delay_phase_lag(10, inf)`` inf, ``loop_margins('x')`` raised AttributeError from inside
python-control, and a dataset whose header said ``sample_time: 1e400`` loaded.
"""

from __future__ import annotations

import math
import re

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from labkit.analysis.digital import (
    alias_frequency,
    delay_phase_lag,
    discretize_pid,
    hold_phase_lag,
    sample_time_for_phase_loss,
    sampled_loop,
)
from labkit.analysis.frequency import (
    evaluate,
    frequency_at_phase,
    frequency_grid,
    lead_for_phase_margin,
    loop_margins,
)
from labkit.analysis.locus import closed_loop_poles, gain_for_damping, locus_geometry
from labkit.controllers import NPID, PID, PracticePID, default_template
from labkit.data import Dataset, load
from labkit.errors import DatasetError
from labkit.identify import fpe, gauss_newton, tfest
from labkit.metrics import integral_errors, step_metrics
from labkit.models import DCMotor, Encoder, LeadScrewServo, Tachometer
from labkit.sim import closed_loop, open_loop, stepper
from labkit.tuning import (
    harmony_search,
    p_sweep,
    reaction_curve,
    relay_test,
    simc,
    step_cost,
    ultimate_gain,
    ziegler_nichols,
    ziegler_nichols_open_loop,
)

MOTOR = DCMotor.preset("lab_pmdc_12v").linear()
G = MOTOR.speed_tf()
T = np.linspace(0.0, 0.02, 21)
STEP_T = np.linspace(0.0, 1.0, 201)
STEP_Y = np.where(STEP_T > 0.1, 1.0 - np.exp(-(STEP_T - 0.1) / 0.2), 0.0)
DATA = Dataset(t=STEP_T, u=np.ones_like(STEP_T), y=STEP_Y,
               units={"t": "s", "u": "V", "y": "rad/s"})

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
    # the gains were checked before; the limits were not (kp is an int here: not varied)
    "PracticePID": (PracticePID, dict(kp=1, u_min=-5.0, u_max=5.0)),
    "default_template": (default_template, dict(Ts=0.001, speed_limit=6.0, u_limit=5.0,
                                                e_max_outer=1.0, e_max_inner=1.0)),
    "DCMotor.simulate": (MOTOR.simulate, dict(t=T, v=1.0, load_torque=0.0)),
    "closed_loop": (closed_loop, dict(plant=MOTOR, controller=PID(1.0, 1.0), t=T, r=1.0,
                                      disturbance=0.0)),
    "open_loop": (open_loop, dict(plant=MOTOR, t=T, u=1.0)),
    "stepper": (stepper, dict(plant=MOTOR, n=1, dt=0.001)),
    "step_metrics": (step_metrics, dict(t=STEP_T, y=STEP_Y, settling_band=0.02)),
    "gauss_newton": (gauss_newton, dict(residual=lambda th: th - 1.0, theta0=[0.0], tol=1e-8)),
    "step_cost": (step_cost, dict(t=STEP_T, y=STEP_Y, r=1.0, beta=0.7)),
    "frequency_grid": (frequency_grid, dict(loop=G, points=50, decades_beyond=1.5)),
    "evaluate": (evaluate, dict(loop=G, omega=10.0)),
    "locus_geometry": (locus_geometry, dict(loop=G, tolerance=1e-6)),
    "closed_loop_poles": (closed_loop_poles, dict(loop=G, gain=2.0)),
    "gain_for_damping": (gain_for_damping, dict(loop=G * G * 3.0, zeta=0.7)),
    # phase_margin and crossover were checked before (ints here: not varied); gain was not
    "lead_for_phase_margin": (lead_for_phase_margin, dict(plant=G * G, phase_margin=50,
                                                          crossover=300, gain=1.0)),
    "tfest": (tfest, dict(data=DATA, poles=1, delay=0.0, max_nfev=5)),
    "harmony_search": (harmony_search, dict(objective=lambda X: np.sum(X ** 2, axis=1),
                                            bounds=[(-1, 1)], memory_size=3, improvisations=3,
                                            bandwidth=0.05)),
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
    if bad is None and name in ("N", "Ts", "u_min", "u_max") and case != "default_template":
        return  # None is their documented "none" (no filter, continuous, no limit)
    if isinstance(bad, list) and name in ("omega", "frequency_hz", "gain"):
        return  # an array of frequencies (gains) is what they take
    with pytest.raises(ValueError, match=name):
        fn(**{**kwargs, name: bad})


#: name → (the public callable, arguments it accepts, its whole-number parameters): each is
#: replaced in turn by a float (even a whole one), a string, a bool, None, nan, a list.
COUNTS = {
    "DCMotor.simulate": (MOTOR.simulate, dict(t=T, v=1.0, substeps=2), ["substeps"]),
    "LeadScrewServo": (LeadScrewServo, dict(encoder_counts=100), ["encoder_counts"]),
    "stepper": (stepper, dict(plant=MOTOR, n=2, dt=0.001, delay_steps=1), ["n", "delay_steps"]),
    "fpe": (fpe, dict(residuals=np.ones(10), n_params=2), ["n_params"]),
    "gauss_newton": (gauss_newton, dict(residual=lambda th: th - 1.0, theta0=[0.0],
                                        max_halvings=5), ["max_halvings"]),
    "ultimate_gain": (ultimate_gain, dict(plant=MOTOR, delay=0.001, pade_order=3),
                      ["pade_order"]),
    "p_sweep": (p_sweep, dict(plant=MOTOR, kps=[1.0], t=T, pade_order=3), ["pade_order"]),
    "relay_test": (relay_test, dict(plant=MOTOR, delay=0.001, periods=2), ["periods"]),
    "frequency_grid": (frequency_grid, dict(loop=G, points=50), ["points"]),
    "sample_time_for_phase_loss": (sample_time_for_phase_loss,
                                   dict(crossover=100.0, phase_loss=10.0, delay_samples=1),
                                   ["delay_samples"]),
    "Tachometer": (Tachometer, dict(bits=10), ["bits"]),
    "Encoder": (Encoder, dict(counts_per_rev=400), ["counts_per_rev"]),
    "sampled_loop": (sampled_loop, dict(plant=G, controller=PID(1.0, 1.0), Ts=0.001,
                                        delay_samples=1), ["delay_samples"]),
    "reaction_curve": (reaction_curve, dict(t=STEP_T, y=STEP_Y, u_step=1.0, window=7),
                       ["window"]),
}
BAD_COUNTS = [3.0, 2.5, math.nan, math.inf, "3", True, None, [3]]
NONE_MEANS_AUTO = {("reaction_curve", "window")}   # its documented "choose for me"
COUNT_PARAMETERS = [(case, name, bad) for case, (_, _, names) in COUNTS.items() for name in names
                    for bad in BAD_COUNTS if not (bad is None and (case, name) in NONE_MEANS_AUTO)]


def test_every_count_case_accepts_its_good_arguments():
    for fn, kwargs, _ in COUNTS.values():
        fn(**kwargs)


@pytest.mark.parametrize("case, name, bad", COUNT_PARAMETERS,
                         ids=[f"{c}.{n}={b!r}" for c, n, b in COUNT_PARAMETERS])
def test_a_count_must_be_a_whole_number(case, name, bad):
    fn, kwargs, _ = COUNTS[case]
    with pytest.raises(ValueError, match=re.escape(f"{name} must be a whole number, got {bad!r}")):
        fn(**{**kwargs, name: bad})


def test_a_numpy_integer_count_is_still_a_count():
    a = MOTOR.simulate(T, 1.0, substeps=np.int64(2)).omega
    b = MOTOR.simulate(T, 1.0, substeps=2).omega
    assert np.array_equal(a, b)


@pytest.mark.parametrize("call, words", [
    (lambda: PID(kp="2"), "kp must be a number, got '2'"),
    (lambda: alias_frequency(math.nan, 100), "frequency_hz must be finite and >= 0, got nan"),
    (lambda: alias_frequency([10.0, -5.0], 100), "got -5.0 (element 1)"),
    (lambda: delay_phase_lag(10, math.inf), "Ts must be finite, got inf"),
    (lambda: loop_margins("x"), "loop must be a python-control system"),
    (lambda: step_metrics(np.linspace(0, 1, 11), np.full(11, math.nan)), "y"),
    (lambda: PracticePID(1.0, u_max=math.inf), "PracticePID: u_max must be finite, got inf"),
    (lambda: closed_loop(MOTOR, PID(1.0), T, r="2"), "r must be a number"),
    (lambda: step_metrics(STEP_T, STEP_Y, rise_limits=(0.1, math.nan)),
     "step_metrics: rise_limits must be finite, got nan"),
    (lambda: step_metrics(STEP_T, STEP_Y, rise_limits=0.5), "rise_limits must be a pair"),
    (lambda: stepper(MOTOR, True, 0.001), "stepper: n must be a whole number, got True"),
    (lambda: integral_errors(STEP_T, 1.0), "integral_errors: e must be an array of numbers"),
    (lambda: integral_errors(STEP_T, STEP_Y.astype(str)), "e must be an array of numbers"),
    (lambda: integral_errors(STEP_T, STEP_Y[:-1]), "with 201 values (one per time)"),
    (lambda: integral_errors(STEP_T[::-1], STEP_Y), "t must be strictly increasing"),
    (lambda: gain_for_damping(G * G * 3.0, 0.7, gain_range=(None, 1e6)),
     "gain_for_damping: gain_range must be a number, got None"),
    (lambda: gain_for_damping(G * G * 3.0, 0.7, gain_range=1.5), "gain_range must be a pair"),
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
