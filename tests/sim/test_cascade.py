"""Tests of labkit.sim._cascade: the PD/NPD position loop around a PID/NPID speed loop on the lead
screw, simulated (the controller is tested in tests/controllers/test_cascade.py)."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import COLUMNS, NPID, PID, Cascade, default_template
from labkit.models import LeadScrewServo
from labkit.models._leadscrew import INCH
from labkit.sim import simulate_cascade, simulate_cascade_batch

SERVO = LeadScrewServo()
TS = 1e-3
T = np.arange(0.0, 3.0, TS)

# Hand-picked PD–PI gains (outer kp (in/s)/in, kd s; inner kp V/(in/s), ki, kd). A quick
# harmony_search on cascade_objective(kind="PID", eq20, 4 s record, 300 improvisations,
# seed 1) went to the same region ([20, 0.094, 0.89, 39.8, 0], rise 1.02 s, settling
# 1.30 s, overshoot 0.06 %): the move is limited by the 6 in/s speed reference.
GAINS = [10.0, 0.05, 2.0, 20.0, 0.0]


def _template(kind="PID"):
    return default_template(kind, Ts=TS)


def test_tracks_a_seven_inch_step():
    res = simulate_cascade(SERVO, _template().with_params(GAINS), T, 7.0)
    assert res.stable and res.message == ""
    m = res.metrics()
    # Measured: rise 1.02 s, settling 1.34 s, overshoot 0.18 %.
    assert 0.9 < m.rise_time < 1.2
    assert m.settling_time < 1.6
    assert m.overshoot < 2.0
    after = T >= m.settling_time
    assert np.all(np.abs(res.y[after] - 7.0) <= 0.02 * 7.0)   # settles and stays in the band
    assert abs(res.y[-1] - 7.0) < 1e-3
    assert np.all(np.abs(res.u) <= 5.0)                     # the inner limit, in volts
    assert np.all(np.abs(res.speed_ref) <= 6.0)             # the outer limit, in in/s
    assert 5.0 < res.speed.max() < 6.0      # cruising at full drive (5 V less the dead zone)
    assert res.y_label == "table position (in)"


def test_position_is_the_screw_angle_through_the_lead():
    """Without backlash the table (inches) is the screw angle × screw ratio."""
    c = _template().with_params(GAINS)
    res = simulate_cascade(SERVO, c, T, 7.0, backlash=False)
    run = SERVO.as_motor().simulate(T, res.u)
    np.testing.assert_allclose(res.y, run.theta * SERVO.screw_ratio / INCH, atol=1e-9)
    np.testing.assert_allclose(res.speed, run.omega * SERVO.screw_ratio / INCH, atol=1e-9)
    with_gap = simulate_cascade(SERVO, c, T, 7.0)
    assert 0 < np.max(np.abs(with_gap.y - res.y)) < 0.05


def test_batched_rows_equal_single_runs():
    tpl = _template("NPID")
    rows = np.array([
        [10.0, 0.05, 0.0, 0.0, 2.0, 20.0, 0.0, 0.0, 0.0, 0.0],
        [5.0, 0.0, 0.5, 0.3, 1.0, 10.0, 0.001, 0.4, 0.2, 0.1],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ])
    batch = simulate_cascade_batch(SERVO, tpl, rows, T[:1500], 7.0)
    assert batch.columns == COLUMNS["NPID"] and len(batch) == 3
    for i, row in enumerate(rows):
        one = simulate_cascade(SERVO, tpl.with_params(row), T[:1500], 7.0)
        np.testing.assert_allclose(batch.y[i], one.y, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(batch.u[i], one.u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(batch.speed[i], one.speed, rtol=1e-12, atol=1e-12)


def test_npid_cascade_with_zero_weights_equals_a_pid_cascade_by_hand():
    """NPID cascade, w = 0 == a PD–PID cascade stepped with the PIDs' laws in a plain loop."""
    t = T[:1200]
    gains = [8.0, 0.03, 1.5, 15.0, 0.002]
    pid_c = _template("PID").with_params(gains)
    npid_c = _template("NPID").as_kind("NPID").with_params(
        [8.0, 0.03, 0.0, 0.0, 1.5, 15.0, 0.002, 0.0, 0.0, 0.0])
    assert isinstance(npid_c.outer, NPID) and npid_c.outer.linear() == pid_c.outer
    got_n = simulate_cascade(SERVO, npid_c, t, 7.0)
    got_p = simulate_cascade(SERVO, pid_c, t, 7.0)
    np.testing.assert_array_equal(got_n.y, got_p.y)
    # The reference loop.
    motor, ratio = SERVO.as_motor(), SERVO.screw_ratio / INCH
    step = motor.discretize(TS)
    o, i = pid_c.outer, pid_c.inner
    lo, li = o.law(), i.law()
    x, stuck, table, half = np.zeros((1, 3)), np.array([True]), 0.0, SERVO.backlash / INCH / 2
    y = np.empty(t.size)
    for k in range(t.size):
        y[k] = table
        vref = lo.update(7.0 - table)
        u = li.update(vref - x[0, 1] * ratio)
        x, stuck = step.step(x, motor.drive(np.atleast_1d(u)), stuck)
        table = min(max(table, x[0, 2] * ratio - half), x[0, 2] * ratio + half)
    np.testing.assert_allclose(got_p.y, y, rtol=1e-12, atol=1e-12)


def test_nonlinear_gains_change_the_response():
    t = T[:1500]
    base = [5.0, 0.0, 0.0, 0.0, 1.0, 10.0, 0.0, 0.0, 0.0, 0.0]
    boosted = [5.0, 0.0, 1.0, 0.0, 1.0, 10.0, 0.0, 0.0, 0.0, 0.0]
    b = simulate_cascade_batch(SERVO, _template("NPID"), [base, boosted], t, 0.5)
    # A larger gain away from the target: faster to half the step.
    k0, k1 = (np.argmax(row >= 0.25) for row in b.y)
    assert k1 < k0


# ------------------------------------------------------------ divergence, cost
def test_divergence_is_flagged_not_overflowed():
    servo = LeadScrewServo(u_max=1e12)                 # no drive limit: it can blow up
    tpl = Cascade(PID(0.0, Ts=TS), PID(0.0, Ts=TS))
    b = simulate_cascade_batch(servo, tpl, [GAINS, [-50.0, 0.0, 50.0, 0.0, 0.0]], T[:1000],
                               7.0)
    assert b.stable.tolist() == [True, False]
    assert "diverged" in b.messages[1] and b.messages[0] == ""
    assert np.isnan(b.y[1, -1]) and np.all(np.isfinite(b.y[0]))
    with pytest.raises(RuntimeError, match="no step metrics"):
        b.response(1).metrics()
