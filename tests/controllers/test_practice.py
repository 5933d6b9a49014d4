"""PracticePID and its loop: the rig's law as a special case, and each practice measured."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import PID, PracticePID
from labkit.models import DCMotor
from labkit.sim import closed_loop, practice_loop

MOTOR = DCMotor.preset("lab_pmdc_12v")
TS = 1e-3
T = np.arange(0.0, 1.0, TS)
STEP = np.where(T >= 0.1, 200.0, 0.0)
LOAD = np.where(T >= 0.6, -2.0, 0.0)


@pytest.mark.parametrize("limits", [(None, None), (-12.0, 12.0)])
def test_with_b_c_one_and_clamping_it_is_the_rigs_law_sample_for_sample(limits):
    lo, hi = limits
    pid = PID(0.03, 1.0, 2e-4, N=500.0, Ts=TS, u_min=lo, u_max=hi)
    rig = closed_loop(MOTOR, pid, T, STEP, disturbance=LOAD)
    ours = practice_loop(MOTOR, PracticePID(0.03, 1.0, 2e-4, N=500.0, u_min=lo, u_max=hi), T,
                         STEP, disturbance=LOAD)
    np.testing.assert_array_equal(rig.u, ours.u)
    np.testing.assert_array_equal(rig.y, ours.y)


def test_derivative_on_the_measurement_has_no_kick_and_the_same_load_response():
    gains = dict(kp=0.03, ki=1.0, kd=2e-4, N=500.0)
    on_e = practice_loop(MOTOR.linear(), PracticePID(**gains, c=1.0), T, STEP, disturbance=LOAD)
    on_y = practice_loop(MOTOR.linear(), PracticePID(**gains, c=0.0), T, STEP, disturbance=LOAD)
    kick = 0.03 * 200 + 2e-4 * 200 / (1 / 500 + TS)
    assert np.max(on_e.u) == pytest.approx(kick)
    assert np.max(on_y.u) < 0.5 * kick
    late = T >= 0.6
    iae = [np.sum(np.abs(STEP[late] - r.y[late])) for r in (on_e, on_y)]
    assert iae[0] == pytest.approx(iae[1], rel=1e-3)


def test_setpoint_weight_lowers_overshoot_not_load_rejection():
    r = np.where(T >= 0.1, 100.0, 0.0)
    runs = [practice_loop(MOTOR, PracticePID(0.0857, 11.76, b=b, u_min=-12, u_max=12), T, r,
                          disturbance=LOAD) for b in (1.0, 0.0)]
    before, late = (T > 0.1) & (T < 0.6), T >= 0.6
    assert np.max(runs[0].y[before]) > np.max(runs[1].y[before]) + 5.0
    iae = [np.sum(np.abs(r[late] - run.y[late])) for run in runs]
    assert iae[0] == pytest.approx(iae[1], rel=1e-6)


def test_both_anti_windups_beat_none():
    r = np.where(T >= 0.1, 400.0, 0.0)
    over = {aw: practice_loop(MOTOR, PracticePID(0.0857, 11.76, u_min=-12, u_max=12,
                                                 anti_windup=aw), T, r).metrics().overshoot
            for aw in ("none", "clamp", "back-calculation")}
    assert over["none"] > 2 * over["clamp"] and over["none"] > 2 * over["back-calculation"]


def test_manual_to_automatic_is_bumpless_only_when_the_integral_tracks():
    manual = np.where(T < 0.5, 6.0, np.nan)
    r = np.full(T.size, 250.0)
    k = int(np.searchsorted(T, 0.5))
    jumps = {b: practice_loop(MOTOR, PracticePID(0.0857, 11.76, u_min=-12, u_max=12,
                                                 bumpless=b), T, r, manual=manual)
             for b in (True, False)}
    assert jumps[True].u[k] == pytest.approx(6.0, abs=1e-9)
    assert abs(jumps[False].u[k] - 6.0) > 1.0
    assert np.all(jumps[True].u[:k] == 6.0)


def test_bad_settings_and_inputs_are_refused_by_name():
    with pytest.raises(ValueError, match="anti_windup"):
        PracticePID(1.0, 1.0, anti_windup="sometimes")
    with pytest.raises(ValueError, match="back-calculation needs an integral"):
        PracticePID(1.0, anti_windup="back-calculation")
    with pytest.raises(ValueError, match="u_min"):
        PracticePID(1.0, u_min=5.0, u_max=-5.0)
    with pytest.raises(ValueError, match="kp"):
        PracticePID(float("nan"))
    with pytest.raises(ValueError, match="PracticePID is needed"):
        practice_loop(MOTOR, PID(1.0), T)
    with pytest.raises(ValueError, match="one value per time"):
        practice_loop(MOTOR, PracticePID(1.0), T, manual=np.zeros(3))
