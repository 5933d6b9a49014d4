"""Tests of labkit.controllers.NPID: the cosh gains of eqs. 17–19 and the sampled law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from labkit.controllers import NPID, PID
from labkit.models import DCMotor
from labkit.sim import closed_loop


# ------------------------------------------------------------ nonlinear gains
def test_gains_are_one_at_zero_error():
    c = NPID(1.0, 2.0, 0.1, w1=0.67, w2=0.034, w3=0.93, e_max=3.0)
    assert [float(k) for k in c.nonlinear_gains(0.0)] == [1.0, 1.0, 1.0]


@pytest.mark.parametrize("e_max", [0.5, 2.0, 7.0])
def test_gains_saturate_at_e_max(e_max):
    w = (0.67, 0.034, 0.93)
    c = NPID(1.0, 2.0, 0.1, *w, e_max=e_max)
    for sign in (1.0, -1.0):
        at = c.nonlinear_gains(sign * e_max)
        beyond = c.nonlinear_gains(sign * np.array([1.0001, 2.0, 10.0, 1e6]) * e_max)
        for wi, k, kb in zip(w, at, beyond, strict=True):
            assert float(k) == pytest.approx(math.cosh(wi * e_max), rel=1e-14)
            np.testing.assert_array_equal(kb, np.full(4, k))


def test_gains_are_vectorised_even_and_bounded():
    c = NPID(1.0, w1=0.5, w2=1.0, w3=2.0, e_max=1.5)
    e = np.linspace(-3, 3, 60).reshape(3, 20)
    for wi, k in zip(c.weights, c.nonlinear_gains(e), strict=True):
        assert k.shape == e.shape
        np.testing.assert_allclose(k, np.cosh(wi * np.clip(e, -1.5, 1.5)), rtol=1e-15)
        np.testing.assert_allclose(k, k[::-1, ::-1], rtol=1e-13)       # even in e
        assert np.all(k >= 1.0) and np.all(k <= math.cosh(wi * 1.5) * (1 + 1e-15))


# ------------------------------------------------------------- the sampled law
def _errors(n=300, seed=0):
    return np.random.default_rng(seed).normal(0.0, 2.0, n)


@pytest.mark.parametrize("n_filter", [None, 80.0])
@pytest.mark.parametrize("limits", [(None, None), (-1.5, 2.0)])
@pytest.mark.parametrize("anti_windup", ["clamp", "none"])
def test_zero_weights_equal_pid_sample_for_sample(n_filter, limits, anti_windup):
    ts = 1e-2
    pid = PID(1.3, 4.0, 0.02, N=n_filter, Ts=ts, u_min=limits[0], u_max=limits[1],
              anti_windup=anti_windup)
    npid = NPID(1.3, 4.0, 0.02, e_max=0.7, N=n_filter, Ts=ts, u_min=limits[0],
                u_max=limits[1], anti_windup=anti_windup)
    assert npid.linear() == pid
    lp, ln = pid.law(), npid.law()
    for e in _errors():
        up = lp.update(e)
        un = ln.update(e)
        assert un == up
        sp, sn = lp.state, ln.state
        assert (sn.integral, sn.derivative, sn.last_error) == \
            (sp.integral, sp.derivative, sp.last_error)


def test_zero_weights_equal_pid_in_closed_loop():
    """An NPID (w = 0) stepped by hand around a motor equals labkit.sim's sampled PID loop."""
    motor = DCMotor.preset("datadriven_pmdc")
    ts, t = 2e-3, np.arange(0, 1.0, 2e-3)
    pid = PID(0.8, 12.0, 0.01, N=100.0, Ts=ts, u_min=-3.0, u_max=3.0)
    ref = closed_loop(motor, pid, t, 2.0, method="sampled")
    npid = NPID(0.8, 12.0, 0.01, e_max=1.0, N=100.0, Ts=ts, u_min=-3.0, u_max=3.0)
    sys = motor.ss()
    from labkit._base.linalg import zoh

    phi, gam = zoh(np.asarray(sys.A), np.asarray(sys.B), ts)
    x, law, y = np.zeros(2), npid.law(), np.empty(t.size)
    for k in range(t.size):
        y[k] = x[1]
        u = law.update(2.0 - y[k])
        x = phi @ x + gam[:, 0] * u
    np.testing.assert_allclose(y, ref.y, rtol=1e-10, atol=1e-12)


def test_closed_loop_runs_an_npid_as_stepped_by_hand():
    """labkit.sim.closed_loop takes an NPID: the same loop as its law stepped by hand."""
    motor = DCMotor.preset("datadriven_pmdc")
    ts, t = 2e-3, np.arange(0, 1.0, 1e-3)  # the controller holds its output for 2 grid steps
    npid = NPID(0.8, 12.0, 0.01, w1=1.5, w2=0.4, w3=0.8, e_max=1.0, N=100.0, Ts=ts,
                u_min=-3.0, u_max=3.0)
    resp = closed_loop(motor, npid, t, 2.0)
    from labkit._base.linalg import zoh

    sys = motor.ss()
    phi, gam = zoh(np.asarray(sys.A), np.asarray(sys.B), 1e-3)
    x, law, y, u = np.zeros(2), npid.law(), np.empty(t.size), 0.0
    for k in range(t.size):
        y[k] = x[1]
        if k % 2 == 0:
            u = law.update(2.0 - y[k])
        x = phi @ x + gam[:, 0] * u
    np.testing.assert_allclose(resp.y, y, rtol=1e-10, atol=1e-12)
    linear = closed_loop(motor, npid.linear(), t, 2.0)
    assert np.max(np.abs(resp.y - linear.y)) > 0.01  # the nonlinear gains do act
    assert resp.label.startswith("NPID(") and resp.stable


def test_closed_loop_refuses_exact_for_an_npid_and_reports_divergence():
    motor = DCMotor.preset("datadriven_pmdc")
    t = np.arange(0, 1.0, 1e-3)
    with pytest.raises(ValueError, match="method='exact' needs a linear controller"):
        closed_loop(motor, NPID(1.0, w1=1.0), t, method="exact")
    wild = closed_loop(motor, NPID(-50.0, w1=2.0, Ts=1e-3), t)
    assert not wild.stable and "diverged" in wild.message
    with pytest.raises(TypeError, match="PID or NPID"):
        closed_loop(motor, "PID", t)


def test_each_gain_acts_on_its_own_term():
    ts, e_max = 1e-2, 1.0
    kp, ki, kd, n = 2.0, 3.0, 0.5, 50.0
    w = (0.7, 1.1, 1.9)
    npid = NPID(kp, ki, kd, *w, e_max=e_max, N=n, Ts=ts)
    lin = npid.linear()
    es = [0.4, -0.9, 2.5, 0.1]
    ln, lp = npid.law(), lin.law()
    integral = 0.0
    for e in es:
        kn1, kn2, kn3 = (math.cosh(wi * max(-e_max, min(e_max, e))) for wi in w)
        u = ln.update(e)
        lp.update(e)
        sn, sp = ln.state, lp.state
        # The filtered derivative state is the linear one; only its output is scaled.
        assert sn.derivative == pytest.approx(sp.derivative, rel=1e-15)
        assert u == pytest.approx(kp * kn1 * e + integral + kn3 * sn.derivative, rel=1e-14)
        integral += ki * ts * kn2 * e
        assert sn.integral == pytest.approx(integral, rel=1e-14)


def test_batched_rows_match_single_controllers():
    ts = 1e-2
    rows = np.array([[1.0, 2.0, 0.1, 0.0, 0.0, 0.0], [2.0, 1.0, 0.0, 0.5, 0.2, 0.0],
                     [0.5, 0.0, 0.3, 1.0, 0.0, 2.0]])
    tpl = NPID(0.0, e_max=1.2, N=40.0, Ts=ts, u_min=-2.0, u_max=2.0)
    kp, ki, kd, w1, w2, w3 = rows.T
    batch = tpl.law(kp=kp, ki=ki, kd=kd, w1=w1, w2=w2, w3=w3)
    singles = [tpl.with_gains(*row).law() for row in rows]
    for e in _errors(100, seed=3):
        ub = batch.update(np.full(3, e))
        us = [law.update(e) for law in singles]
        np.testing.assert_allclose(ub, us, rtol=1e-14, atol=1e-15)


# --------------------------------------------------------- limits, anti-windup
def test_output_limits_and_clamping_anti_windup():
    ts = 1e-2
    kw = dict(w1=0.5, w2=0.8, e_max=2.0, Ts=ts, u_min=-1.0, u_max=1.0)
    clamp, free = NPID(0.5, 5.0, **kw), NPID(0.5, 5.0, anti_windup="none", **kw)
    lc, lf = clamp.law(), free.law()
    for _ in range(100):                     # a large error: saturated high
        assert lc.update(3.0) == 1.0
        assert lf.update(3.0) == 1.0
    # Clamp integrates only until the output saturates; "none" keeps winding up.
    assert lc.state.integral < 1.0
    assert lf.state.integral == pytest.approx(100 * 5.0 * ts * math.cosh(0.8 * 2.0) * 3.0)
    # The error reverses: the clamped one leaves saturation at once, the wound one does not.
    assert lc.update(-0.5) < 1.0
    assert lf.update(-0.5) == 1.0
    # Saturated low as well.
    assert clamp.law().update(-50.0) == -1.0


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize("kwargs, match", [
    (dict(w1=-0.1), "w1 must be >= 0"),
    (dict(w3=float("nan")), "w3 must be finite"),
    (dict(w2=float("inf")), "w2 must be finite"),
    (dict(e_max=0.0), "e_max must be > 0"),
    (dict(e_max=-1.0), "e_max must be > 0"),
    (dict(e_max=float("inf")), "e_max must be finite"),
    (dict(kp=float("nan")), "kp must be finite"),
    (dict(N=0.0), "N must be > 0"),
    (dict(u_min=2.0, u_max=1.0), "u_min"),
    (dict(anti_windup="back"), "anti_windup"),
])
def test_validation(kwargs, match):
    args = dict(kp=1.0, ki=1.0, kd=0.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match) as err:
        NPID(**args)
    assert str(err.value).startswith("NPID:")


def test_str_and_with_gains():
    c = NPID(1.0, 2.0, 0.0, w1=0.3, e_max=2.0, Ts=1e-3, u_min=-5, u_max=5)
    assert str(c).startswith("NPID(kp=1, ki=2, kd=0, w1=0.3")
    d = c.with_gains(3.0, 0.0, 0.1, w3=0.2)
    assert (d.kp, d.ki, d.kd, d.w1, d.w3, d.e_max, d.u_max) == (3.0, 0.0, 0.1, 0.3, 0.2, 2.0, 5.0)
