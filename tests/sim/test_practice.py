"""Tests of labkit.sim._practice: the loop of a PracticePID around a plant (sampled at its Ts,
a manual mode where ``manual`` is not NaN, divergence reported), against the rig's loop."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import PID, PracticePID
from labkit.sim import closed_loop, practice_loop
from tests.controllers.test_practice import MOTOR, STEP, T

SHORT = np.arange(0.0, 0.2, 1e-3)
R = np.where(SHORT >= 0.02, 150.0, 0.0)


def test_a_diverging_loop_is_reported_not_overflowed():
    resp = practice_loop(MOTOR.linear(), PracticePID(-1.0, -50.0), T, STEP)
    assert not resp.stable and "diverged" in resp.message
    assert np.isnan(resp.y[-1])


def test_a_slower_controller_holds_its_output_and_is_the_rigs_loop_at_that_ts():
    ts = 4e-3
    ours = practice_loop(MOTOR, PracticePID(0.03, 1.0, u_min=-12, u_max=12), SHORT, R, Ts=ts)
    rig = closed_loop(MOTOR, PID(0.03, 1.0, Ts=ts, u_min=-12, u_max=12), SHORT, R)
    np.testing.assert_array_equal(ours.u, rig.u)
    np.testing.assert_array_equal(ours.y, rig.y)
    blocks = ours.u.reshape(-1, 4)
    np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :1], 4, axis=1))
    with pytest.raises(ValueError, match=r"the controller's Ts = 0.0025 s must be a whole "
                                         r"number of time steps \(dt = 0.001 s\)"):
        practice_loop(MOTOR, PracticePID(0.03, 1.0), SHORT, R, Ts=2.5e-3)
    with pytest.raises(ValueError, match="practice_loop: Ts must be > 0"):
        practice_loop(MOTOR, PracticePID(0.03, 1.0), SHORT, R, Ts=0.0)


def test_manual_mode_applies_the_operators_output_and_no_manual_is_automatic():
    pid = PracticePID(0.03, 1.0, u_min=-12, u_max=12)
    manual = np.where(SHORT < 0.1, 3.0, np.nan)
    run = practice_loop(MOTOR, pid, SHORT, R, manual=manual)
    np.testing.assert_array_equal(run.u[SHORT < 0.1], 3.0)
    assert not np.all(run.u[SHORT >= 0.1] == 3.0)
    auto = practice_loop(MOTOR, pid, SHORT, R)
    np.testing.assert_array_equal(auto.u, practice_loop(MOTOR, pid, SHORT, R,
                                                        manual=np.full(SHORT.size, np.nan)).u)
    clipped = practice_loop(MOTOR, pid, SHORT, R, manual=np.full(SHORT.size, 50.0))
    np.testing.assert_array_equal(clipped.u, 12.0)                 # the limits hold in manual


def test_the_response_is_labelled_and_the_position_loop_feeds_back_the_angle():
    run = practice_loop(MOTOR, PracticePID(0.03, 1.0), SHORT, 1.0)
    assert run.label == "PracticePID" and "speed" in run.y_label and "V" in run.u_label
    np.testing.assert_array_equal(run.r, 1.0)
    angle = practice_loop(MOTOR.linear(), PracticePID(2.0, 0.0, 0.05, N=200.0), SHORT, 1.0,
                          output="position", label="PD on angle")
    assert angle.label == "PD on angle" and "angle" in angle.y_label
    assert angle.stable and angle.y[-1] == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("kwargs, match", [
    (dict(r=np.ones(3)), r"\br must be a scalar or have one value per time sample \(200\)"),
    (dict(disturbance=np.r_[0.0, np.nan, np.zeros(198)]), r"disturbance\[1\] is nan"),
    (dict(t=np.array([0.0, 0.001, 0.003])), "uniformly sampled"),
    (dict(manual="auto"), r"practice_loop: manual must be an array of outputs \(NaN: "
                          r"automatic\), got 'auto'"),
    (dict(manual=[[1.0]] * 200), r"manual must have one value per time \(200\), got shape "
                                 r"\(200, 1\)"),
    (dict(manual=np.r_[np.full(5, np.nan), np.inf, np.zeros(194)]),
     r"practice_loop: manual\[5\] is inf"),
])
def test_practice_loop_names_the_argument_it_refuses(kwargs, match):
    args = dict(t=SHORT, r=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        practice_loop(MOTOR, PracticePID(0.03, 1.0), **args)
