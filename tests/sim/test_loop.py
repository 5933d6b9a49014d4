"""Tests of labkit.sim: exact and sampled closed loops, batches, stability handling."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.controllers import PID
from labkit.errors import UnstableLoopError
from labkit.models import DCMotor
from labkit.sim import BatchResponse, closed_loop, closed_loop_batch

s = ct.tf("s")
DD = DCMotor.preset("datadriven_pmdc")
SE = DCMotor.preset("separately_excited")
GA_GAINS = (95.007, 119.972, 8.219)  # the GA gains of the data-driven paper

# Plants with a controller that stabilises each one (checked against python-control below),
# and a time span of a few closed-loop time constants.
CASES = {
    "datadriven_pmdc": (DD.speed_tf(), PID(1.0, 0.5, 0.05, N=50.0), 2.0),
    "datadriven_pid_ga_n1e4": (DD.speed_tf(), PID(*GA_GAINS, N=1e4), 0.2),
    "separately_excited_pi": (SE.speed_tf(), PID(2.182, 35.81), 1.0),
    "separately_excited_pi_fast": (SE.speed_tf(), PID(100.0, 100.0), 0.5),
    "third_order": (1 / (s + 1) ** 3, PID(2.0, 0.5, 1.0, N=20.0), 20.0),
    "with_zero": ((s + 2) / ((s + 1) * (s + 3) * (s + 0.5)), PID(2.0, 1.0, 0.1, N=200.0), 10.0),
    "lightly_damped": (4 / (s**2 + 0.2 * s + 4), PID(0.3, 0.4, 0.05, N=30.0), 30.0),
    "p_only": (1 / (s + 1) ** 3, PID(2.0), 20.0),
    "pd_filtered": (DD.speed_tf(), PID(1.0, 0.0, 0.01, N=100.0), 1.0),
}


def _grid(t_end: float, n: int = 2001) -> np.ndarray:
    return np.linspace(0.0, t_end, n)


def _fr(sys, t, u) -> np.ndarray:
    return np.asarray(ct.forced_response(sys, t, u).outputs)


def _ct_stable(sys) -> bool:
    # minreal: PID.tf() with ki = 0 keeps a cancelling s/s, which is not a loop mode.
    return bool(np.all(ct.minreal(sys, verbose=False).poles().real < 0))


def _zoh(sys, dt):
    # Discretise in state-space form: c2d of a transfer function goes back to polynomials,
    # whose roots near z = 1 lose about 1e-6 of accuracy on these grids.
    return ct.c2d(ct.ss(sys), dt, "zoh")


def _close(actual, expected, tol):
    scale = max(1.0, float(np.max(np.abs(expected))))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=tol * scale)


# ------------------------------------------------------------------ exact method
@pytest.mark.parametrize("case", sorted(CASES))
def test_exact_step_matches_forced_response(case):
    g, pid, t_end = CASES[case]
    t = _grid(t_end)
    cl = ct.feedback(pid.tf() * g, 1)
    assert _ct_stable(cl)
    res = closed_loop(g, pid, t)
    assert res.stable and res.message == ""
    _close(res.y, _fr(cl, t, np.ones_like(t)), 1e-9)
    _close(res.u, _fr(ct.feedback(pid.tf(), g), t, np.ones_like(t)), 1e-9)
    np.testing.assert_array_equal(res.r, 1.0)
    np.testing.assert_array_equal(res.t, t)


@pytest.mark.parametrize("case", sorted(CASES))
def test_exact_disturbance_matches_forced_response(case):
    g, pid, t_end = CASES[case]
    t = _grid(t_end)
    d = np.full_like(t, 0.5)
    res = closed_loop(g, pid, t, r=0.0, disturbance=d)
    _close(res.y, _fr(ct.feedback(g, pid.tf()), t, d), 1e-9)
    # u = −C·y_d  →  U/D = −C G/(1 + C G)
    _close(res.u, _fr(-ct.feedback(pid.tf() * g, 1), t, d), 1e-9)


@pytest.mark.parametrize("case", ["datadriven_pmdc", "third_order", "with_zero",
                                  "lightly_damped", "separately_excited_pi"])
def test_exact_nonstep_reference_matches_zoh_closed_loop(case):
    # labkit holds r between samples: the exact answer is the ZOH-discretised loop.
    g, pid, t_end = CASES[case]
    t = _grid(t_end)
    dt = t[1] - t[0]
    rng = np.random.default_rng(3)
    r = np.sin(2 * np.pi * t / t_end * 3) + (t > 0.4 * t_end) + 0.1 * rng.standard_normal(t.size)
    d = 0.3 * np.cos(2 * np.pi * t / t_end * 5)
    res = closed_loop(g, pid, t, r=r, disturbance=d)
    ry = _zoh(ct.feedback(pid.tf() * g, 1), dt)
    dy = _zoh(ct.feedback(g, pid.tf()), dt)
    _close(res.y, _fr(ry, t, r) + _fr(dy, t, d), 1e-9)
    ru = _zoh(ct.feedback(pid.tf(), g), dt)
    du = _zoh(-ct.feedback(pid.tf() * g, 1), dt)
    _close(res.u, _fr(ru, t, r) + _fr(du, t, d), 1e-9)


def test_exact_nonstep_reference_is_not_linear_interpolation():
    # Documented: a ramp is held between samples, so on a coarse grid the result differs from
    # forced_response (which interpolates) by about one sample of lag.
    g, pid, _ = CASES["third_order"]
    t = np.linspace(0.0, 20.0, 41)
    res = closed_loop(g, pid, t, r=t)
    interp = _fr(ct.feedback(pid.tf() * g, 1), t, t)
    assert np.max(np.abs(res.y - interp)) > 1e-3


@pytest.mark.parametrize("motor", [DD, SE])
@pytest.mark.parametrize("output", ["speed", "position"])
def test_dcmotor_plant_equals_its_transfer_function(motor, output):
    pid = PID(0.5, 0.2, 0.02, N=100.0) if output == "speed" else PID(0.5, 0.0, 0.05, N=100.0)
    g = motor.speed_tf() if output == "speed" else motor.position_tf()
    t = _grid(3.0)
    res = closed_loop(motor, pid, t, output=output)
    cl = ct.feedback(pid.tf() * g, 1)
    assert res.stable == _ct_stable(cl) and res.stable
    _close(res.y, _fr(cl, t, np.ones_like(t)), 1e-9)
    assert ("speed" in res.y_label) == (output == "speed")
    assert "V" in res.u_label


def test_state_space_plant_is_accepted():
    g, pid, t_end = CASES["with_zero"]
    t = _grid(t_end)
    a = closed_loop(ct.ss(g), pid, t)
    b = closed_loop(g, pid, t)
    _close(a.y, b.y, 1e-10)


@pytest.mark.parametrize("gains, t_end", [((1.5, 2.0, 0.05), 1.0), (GA_GAINS, 0.01),
                                          ((2.0, 0.0, 0.03), 1.0)])
def test_ideal_derivative_matches_forced_response(gains, t_end):
    g = DD.speed_tf()
    pid = PID(*gains)  # N=None: C(s) = kp + ki/s + kd s is improper
    t = _grid(t_end, 5001)
    cl = ct.feedback(pid.tf() * g, 1)
    assert _ct_stable(cl)
    res = closed_loop(g, pid, t)
    assert res.stable
    assert "impulse" in res.message
    _close(res.y, _fr(cl, t, np.ones_like(t)), 1e-9)
    # u leaves out the kd·δ(t) of the reference step: driving G with u plus that impulse
    # must give y back (forced_response interpolates u linearly, hence the looser tolerance).
    y_from_u = _fr(g, t, res.u) + gains[2] * np.asarray(ct.impulse_response(g, t).outputs)
    _close(y_from_u, res.y, 2e-3)
    # ... and the same with a disturbance: U/D = −C G/(1 + C G) is proper.
    res_d = closed_loop(g, pid, t, r=0.0, disturbance=1.0)
    _close(res_d.y, _fr(ct.feedback(g, pid.tf()), t, np.ones_like(t)), 1e-9)


def test_ideal_derivative_is_filter_limit():
    g = DD.speed_tf()
    t = _grid(1.0)
    ideal = closed_loop(g, PID(1.5, 2.0, 0.05), t)
    filt = closed_loop(g, PID(1.5, 2.0, 0.05, N=1e7), t)
    _close(filt.y, ideal.y, 1e-4)


def test_ideal_derivative_needs_strictly_proper_plant():
    with pytest.raises(ValueError, match="strictly proper"):
        closed_loop((s + 1) / (s + 2), PID(1.0, 1.0, 0.1), _grid(1.0))


def test_exact_needs_strictly_proper_plant():
    with pytest.raises(ValueError, match="strictly proper"):
        closed_loop((s + 1) / (s + 2), PID(1.0, 1.0), _grid(1.0), method="exact")


# ---------------------------------------------------------------------- batches
def _random_gains(rng, n):
    return np.column_stack([rng.uniform(0.2, 5.0, n), rng.uniform(0.5, 20.0, n),
                            rng.uniform(0.0, 0.03, n)])


def test_batch_rows_equal_single_calls_exact():
    rng = np.random.default_rng(2024)
    gains = _random_gains(rng, 50)
    template = PID(0.0, N=100.0)
    g = DD.speed_tf()
    t = _grid(1.0, 1001)
    r = np.where(t < 0.5, 1.0, -0.5)
    batch = closed_loop_batch(g, template, gains, t, r=r, disturbance=0.1)
    assert isinstance(batch, BatchResponse) and len(batch) == 50
    assert batch.y.shape == batch.u.shape == (50, t.size)
    assert batch.stable.all()
    np.testing.assert_array_equal(batch.gains, gains)
    for i, (kp, ki, kd) in enumerate(gains):
        one = closed_loop(g, PID(kp, ki, kd, N=100.0), t, r=r, disturbance=0.1)
        np.testing.assert_allclose(batch.y[i], one.y, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.u[i], one.u, rtol=0, atol=1e-10)
        assert one.stable
        resp = batch.response(i)
        np.testing.assert_array_equal(resp.y, batch.y[i])
        assert resp.stable
    # Every row is also right in absolute terms (spot-check three against python-control).
    for i in (0, 17, 49):
        pid = PID(*gains[i], N=100.0)
        ref = _fr(_zoh(ct.feedback(pid.tf() * g, 1), t[1]), t, r) + \
            _fr(_zoh(ct.feedback(g, pid.tf()), t[1]), t, np.full_like(t, 0.1))
        _close(batch.y[i], ref, 1e-9)


def test_batch_rows_equal_single_calls_sampled():
    rng = np.random.default_rng(11)
    gains = _random_gains(rng, 20)
    template = PID(0.0, N=100.0, Ts=2e-3, u_min=-3.0, u_max=3.0)
    t = _grid(0.5, 501)
    batch = closed_loop_batch(DD, template, gains, t)
    for i, row in enumerate(gains):
        one = closed_loop(DD, template.with_gains(*row), t)
        np.testing.assert_allclose(batch.y[i], one.y, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.u[i], one.u, rtol=0, atol=1e-12)
        assert bool(batch.stable[i]) == one.stable


def test_batch_integral_errors():
    t = _grid(2.0)
    gains = [[1.0, 0.5, 0.05], [-1.0, 0.5, 0.0]]
    batch = closed_loop_batch(DD, PID(0.0, N=50.0), gains, t)
    assert batch.stable.tolist() == [True, False]
    costs = batch.integral_errors()
    one = closed_loop(DD, PID(1.0, 0.5, 0.05, N=50.0), t)
    assert costs["iae"][0] == pytest.approx(np.trapezoid(np.abs(1 - one.y), t), rel=1e-12)
    assert costs["ise"][0] == pytest.approx(np.trapezoid((1 - one.y) ** 2, t), rel=1e-12)
    assert costs["itae"][0] == pytest.approx(np.trapezoid(t * np.abs(1 - one.y), t), rel=1e-12)
    for key in ("iae", "ise", "itae"):
        assert costs[key][1] == math.inf


def test_a_constant_reference_is_a_read_only_view_and_a_given_one_is_kept_as_given():
    """As documented on Response and BatchResponse: a scalar reference costs no memory and
    cannot be changed by accident in place; an array reference is the caller's own."""
    t = _grid(1.0)
    for res in (closed_loop(DD, PID(1.0, 0.5, N=50.0), t, r=2.0),
                closed_loop_batch(DD, PID(0.0, N=50.0), [[1.0, 0.5, 0.0]], t, r=2.0)):
        assert res.r.strides == (0,) and np.all(res.r == 2.0)
        with pytest.raises(ValueError, match="read-only"):
            res.r[0] = 0.0
        changed = res.r.copy()
        changed[0] = 0.0                                  # the way the docstring gives
    ramp = np.linspace(0.0, 1.0, t.size)
    assert closed_loop_batch(DD, PID(0.0, N=50.0), [[1.0, 0.5, 0.0]], t, r=ramp).r is ramp


@pytest.mark.parametrize("gains, match", [
    (np.ones(3), r"shape \(n, 3\)"),
    (np.ones((2, 2)), r"shape \(n, 3\)"),
    ([[1, 1, 0], [1, 1, 0], [1, 1, 0], [1, math.nan, 0]], r"gains\[3\] has a non-finite ki"),
    ([[math.inf, 1, 0]], r"gains\[0\] has a non-finite kp"),
    ([[1, 1, 0], [1, 1, -math.inf]], r"gains\[1\] has a non-finite kd"),
])
@pytest.mark.parametrize("template", [PID(0.0), PID(0.0, Ts=1e-3)])
def test_batch_bad_gains(gains, match, template):
    with pytest.raises(ValueError, match=match):
        closed_loop_batch(DD, template, gains, _grid(0.1, 101))


# ------------------------------------------------------------------ instability
UNSTABLE = {
    "third_order_kp10": (1 / (s + 1) ** 3, PID(10.0)),          # Ku = 8
    "third_order_kp10_pi": (1 / (s + 1) ** 3, PID(10.0, 0.1)),
    "negative_kp": (DD.speed_tf(), PID(-2.0, 1.0, 0.0, N=100.0)),
    "negative_kp_ideal_d": (DD.speed_tf(), PID(-2.0, 1.0, 0.01)),
}


@pytest.mark.parametrize("case", sorted(UNSTABLE))
@pytest.mark.parametrize("t_end", [10.0, 300.0])  # before and long after overflow
def test_unstable_loop_is_reported_not_overflowed(case, t_end):
    g, pid = UNSTABLE[case]
    cl = ct.feedback(pid.tf() * g, 1)
    assert not _ct_stable(cl)
    t = _grid(t_end, 3001)
    res = closed_loop(g, pid, t)
    assert res.stable is False
    assert "unstable" in res.message and "pole" in res.message
    worst = cl.poles()[np.argmax(cl.poles().real)]
    assert f"{worst.real:.4g}" in res.message  # it names the right-half-plane pole
    assert not np.isinf(res.y).any() and not np.isinf(res.u).any()
    finite = np.isfinite(res.y)
    assert finite[0]
    # NaN only from the divergence on: a finite prefix, then all NaN.
    k = finite.size if finite.all() else int(np.argmin(finite))
    assert finite[:k].all() and not finite[k:].any()
    with pytest.raises(UnstableLoopError, match="pole"):
        res.metrics()


def test_unstable_row_does_not_spoil_stable_rows():
    g = 1 / (s + 1) ** 3
    t = _grid(200.0, 4001)
    r = np.sin(0.1 * t) + 1.0  # not a step: the FFT convolution path
    gains = [[1.0, 0.2, 0.0], [10.0, 0.0, 0.0], [-3.0, 0.0, 0.0], [0.5, 0.1, 0.0]]
    batch = closed_loop_batch(g, PID(0.0), gains, t, r=r)
    assert batch.stable.tolist() == [True, False, False, True]
    for i in (0, 3):
        one = closed_loop(g, PID(*gains[i]), t, r=r)
        _close(batch.y[i], one.y, 1e-9)
        assert np.isfinite(batch.y[i]).all()
    assert not np.isinf(batch.y).any() and not np.isinf(batch.u).any()
    assert batch.messages[0] == "" and "pole" in batch.messages[1]


def test_p_only_and_pd_loops_are_not_marginally_stable():
    # Regression: with ki = 0 the unused integrator state used to be reported as a
    # closed-loop pole at s = 0 (or z = 1), flagging every P and PD loop as unstable.
    g = DD.speed_tf()
    t = _grid(3.0, 3001)
    for pid in (PID(1.0), PID(1.0, 0.0, 0.01, N=100.0), PID(1.0, 0.0, 0.01),
                PID(1.0, Ts=1e-3), PID(1.0, 0.0, 0.01, N=100.0, Ts=1e-3),
                PID(1.0, 0.0, 0.001, Ts=1e-3)):
        res = closed_loop(g, pid, t)
        assert res.stable, (str(pid), res.message)
        assert res.metrics().steady_state_error == pytest.approx(1 - 1000 / 2010, rel=1e-3)
    # ... while unstable ones with ki = 0 are still caught, for each method.
    for pid in (PID(-2.0), PID(-2.0, 0.0, 0.01), PID(-2.0, Ts=1e-3)):
        assert not closed_loop(g, pid, t).stable


# ---------------------------------------------------------------- sampled method
def _discrete_pid(pid: PID, ts: float) -> ct.StateSpace:
    """C(z) of the documented law: kp + ki·Ts/(z − 1) + c·(z − 1)/(z − a), as a state space.

    From I_{k+1} = I_k + ki·Ts·e_k and D_k = a·D_{k−1} + c·(e_k − e_{k−1}).
    """
    a, c = pid.discretization(ts)
    integral = ct.ss(ct.tf([pid.ki * ts], [1.0, -1.0], dt=ts))
    deriv = ct.ss(ct.tf([c, -c], [1.0, -a], dt=ts))
    return pid.kp + integral + deriv


def _discrete_loop(pid: PID, g, ts: float) -> ct.StateSpace:
    return ct.feedback(_discrete_pid(pid, ts) * _zoh(g, ts), 1)


@pytest.mark.parametrize("case", ["datadriven_pmdc", "third_order", "with_zero",
                                  "separately_excited_pi", "p_only"])
@pytest.mark.parametrize("hold", [1, 4])
def test_sampled_linear_loop_matches_discrete_closed_loop(case, hold):
    g, pid, t_end = CASES[case]
    t = _grid(t_end, 2001)
    dt = t[1] - t[0]
    ts = hold * dt
    pid_s = PID(pid.kp, pid.ki, pid.kd, N=pid.N, Ts=ts)
    r = np.where(t < 0.5 * t_end, 1.0, 0.3)
    res = closed_loop(g, pid_s, t, r=r)
    loop = _discrete_loop(pid_s, g, ts)
    assert res.stable == bool(np.all(np.abs(loop.poles()) < 1 - 1e-9))
    ks = np.arange(0, t.size, hold)
    expected = _fr(loop, t[ks], r[ks])
    _close(res.y[ks], expected, 1e-8)
    # The controller output is held for `hold` grid steps.
    blocks = res.u[: (t.size // hold) * hold].reshape(-1, hold)
    np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :1], hold, axis=1))


def test_sampled_approaches_exact_as_ts_shrinks():
    g, pid, _ = CASES["datadriven_pmdc"]
    t = _grid(2.0, 20001)
    exact = closed_loop(g, pid, t)
    errs = []
    for ts in (1e-3, 1e-4):
        res = closed_loop(g, PID(pid.kp, pid.ki, pid.kd, N=pid.N, Ts=ts), t)
        assert res.stable
        errs.append(np.max(np.abs(res.y - exact.y)))
    assert errs[1] < 0.2 * errs[0]
    assert errs[1] < 5e-3
    # Without Ts the sampled method runs the law at the grid step.
    grid = closed_loop(g, pid, t, method="sampled")
    np.testing.assert_allclose(grid.y, closed_loop(g, PID(pid.kp, pid.ki, pid.kd, N=pid.N,
                                                          Ts=1e-4), t).y, rtol=0, atol=1e-12)


def test_ga_gains_sampled_at_10ms_are_unstable_but_continuous_is_stable():
    g = DD.speed_tf()
    # Continuous, ideal derivative: stable (phase margin 90°).
    cont = closed_loop(g, PID(*GA_GAINS), _grid(1.0))
    assert cont.stable
    assert _ct_stable(ct.feedback(PID(*GA_GAINS).tf() * g, 1))
    # Sampled at 10 ms: the eigenvalue test flags it before anything has blown up.
    pid = PID(*GA_GAINS, Ts=0.01)
    short = closed_loop(g, pid, np.linspace(0.0, 0.02, 3))
    assert not short.stable
    assert "sampled closed loop is unstable" in short.message and "pole at z =" in short.message
    assert np.isfinite(short.y).all()
    # Independent check of that verdict: poles of the discrete loop from python-control.
    loop = _discrete_loop(pid, g, 0.01)
    radius = np.max(np.abs(loop.poles()))
    assert radius > 1
    assert f"{radius:.4g}" in short.message
    # Over 10 s it really diverges: masked, never inf.
    long = closed_loop(g, pid, np.linspace(0.0, 10.0, 1001))
    assert not long.stable
    assert not np.isinf(long.y).any() and not np.isinf(long.u).any()
    assert np.isnan(long.y[-1])
    with pytest.raises(UnstableLoopError):
        long.metrics()


def test_sampled_stability_agrees_with_python_control_on_random_gains():
    rng = np.random.default_rng(5)
    g = DD.speed_tf()
    ts = 0.01
    gains = np.column_stack([rng.uniform(-1.0, 20.0, 30), rng.uniform(0.0, 50.0, 30),
                             rng.uniform(0.0, 0.02, 30)])
    template = PID(0.0, N=200.0, Ts=ts)
    batch = closed_loop_batch(g, template, gains, np.linspace(0.0, 0.05, 6))
    expected = [bool(np.all(np.abs(_discrete_loop(template.with_gains(*row), g, ts).poles())
                            < 1)) for row in gains]
    assert batch.stable.tolist() == expected
    assert 0 < sum(expected) < len(expected)  # the sample covers both verdicts


def test_output_limits_are_honoured():
    t = _grid(1.0, 1001)
    for lo, hi in [(-1.5, 1.5), (0.0, 2.0), (None, 1.2)]:
        pid = PID(5.0, 50.0, 0.01, N=100.0, Ts=1e-3, u_min=lo, u_max=hi)
        res = closed_loop(DD, pid, t, r=np.where(t < 0.5, 1.0, -1.0))
        if hi is not None:
            assert res.u.max() <= hi and np.any(res.u == hi)
        if lo is not None:
            assert res.u.min() >= lo and np.any(res.u == lo)


def test_limits_make_auto_choose_sampled():
    t = _grid(1.0, 1001)
    limited = closed_loop(DD, PID(5.0, 50.0, u_min=-1.2, u_max=1.2), t)
    exact = closed_loop(DD, PID(5.0, 50.0), t)
    assert exact.u.max() > 1.2  # unlimited it would exceed the limit ...
    assert limited.u.max() <= 1.2  # ... so the limited controller was simulated as sampled
    with pytest.raises(ValueError, match="continuous, unlimited controller"):
        closed_loop(DD, PID(5.0, 50.0, u_min=-1.2, u_max=1.2), t, method="exact")
    with pytest.raises(ValueError, match="continuous, unlimited controller"):
        closed_loop(DD, PID(5.0, 50.0, Ts=1e-3), t, method="exact")


def test_clamp_anti_windup_reduces_overshoot():
    t = _grid(3.0, 3001)
    common = dict(N=100.0, Ts=1e-3, u_min=-1.2, u_max=1.2)
    clamp = closed_loop(DD, PID(2.0, 20.0, 0.0, anti_windup="clamp", **common), t)
    none = closed_loop(DD, PID(2.0, 20.0, 0.0, anti_windup="none", **common), t)
    assert np.any(clamp.u == 1.2) and np.any(none.u == 1.2)  # it saturates
    os_clamp, os_none = clamp.metrics().overshoot, none.metrics().overshoot
    assert os_clamp < os_none - 5.0
    assert clamp.metrics().settling_time < none.metrics().settling_time
    # Both still reach the set point (integral action).
    assert abs(clamp.y[-1] - 1.0) < 5e-3 and abs(none.y[-1] - 1.0) < 5e-2


def test_sampled_disturbance_rejection():
    t = _grid(3.0, 3001)
    res = closed_loop(DD, PID(1.0, 10.0, Ts=1e-3), t, r=0.0, disturbance=np.where(t > 1, 1, 0))
    assert res.stable
    assert np.max(np.abs(res.y)) > 0.05  # the load is felt ...
    assert abs(res.y[-1]) < 0.1 * np.max(np.abs(res.y))  # ... and rejected by the integrator
    assert res.u[-1] == pytest.approx(-1.0, abs=1e-2)


@pytest.mark.parametrize("ts, dt", [(1.5e-3, 1e-3), (1e-3, 3e-4), (5e-4, 1e-3)])
def test_ts_not_a_multiple_of_grid_step_raises(ts, dt):
    t = np.arange(0, 200) * dt
    with pytest.raises(ValueError, match="whole number of time steps"):
        closed_loop(DD, PID(1.0, 1.0, Ts=ts), t)


def test_nonlinear_motor_is_simulated_sampled():
    motor = DCMotor.preset("lab_pmdc_12v")
    assert not motor.is_linear
    t = np.linspace(0.0, 0.3, 3001)
    pid = PID(0.05, 2.0, Ts=1e-3, u_min=-12.0, u_max=12.0)
    res = closed_loop(motor, pid, t, r=200.0)
    assert res.stable
    assert res.y[-1] == pytest.approx(200.0, rel=1e-3)
    assert np.all(np.abs(res.u) <= 12.0)
    # Friction and dead zone matter: the same loop on motor.linear() differs.
    lin = closed_loop(motor.linear(), pid, t, r=200.0)
    assert np.max(np.abs(res.y - lin.y)) > 1.0
    with pytest.raises(ValueError, match=r"method='exact' needs a linear plant.*friction"):
        closed_loop(motor, PID(0.05, 2.0), t, r=200.0, method="exact")


def test_nonlinear_motor_small_command_does_not_move():
    # A P controller whose first command (0.1 V) is inside the 0.4 V dead zone.
    motor = DCMotor.preset("lab_pmdc_12v")
    t = np.linspace(0.0, 0.1, 1001)
    res = closed_loop(motor, PID(0.001, Ts=1e-3), t, r=100.0)
    np.testing.assert_array_equal(res.y, 0.0)
    np.testing.assert_allclose(res.u, 0.1)


def test_inactive_nonlinearities_reproduce_the_linear_loop():
    # v_max far above anything used: the nonlinear stepping path must equal the linear one.
    motor = DCMotor.preset("datadriven_pmdc", v_max=1e9)
    assert not motor.is_linear
    t = _grid(1.0, 1001)
    pid = PID(1.0, 0.5, 0.05, N=50.0, Ts=2e-3)
    nl = closed_loop(motor, pid, t, disturbance=0.2)
    lin = closed_loop(DD, pid, t, disturbance=0.2)
    np.testing.assert_allclose(nl.y, lin.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(nl.u, lin.u, rtol=0, atol=1e-12)


def test_nonlinear_motor_position_output():
    motor = DCMotor.preset("datadriven_pmdc", v_max=0.5)
    t = _grid(4.0, 4001)
    res = closed_loop(motor, PID(2.0, 0.0, 0.2, N=100.0, Ts=1e-3), t, r=1.0, output="position")
    assert "angle" in res.y_label
    assert res.y[-1] == pytest.approx(1.0, abs=1e-2)


# ------------------------------------------------------------- arguments, misc
def test_bad_method_and_plant_arguments():
    t = _grid(1.0, 101)
    with pytest.raises(ValueError, match="method must be"):
        closed_loop(DD, PID(1.0), t, method="euler")
    with pytest.raises(ValueError, match="sampled controller"):
        closed_loop(ct.c2d(DD.speed_tf(), 0.01), PID(1.0), t, method="exact")
    with pytest.raises(ValueError, match="must both equal it"):
        closed_loop(ct.c2d(DD.speed_tf(), 0.02), PID(1.0, Ts=0.02), t)
    with pytest.raises(ValueError, match="single-input single-output"):
        closed_loop(ct.rss(2, 2, 1), PID(1.0), t)
    with pytest.raises(ValueError, match="improper"):
        closed_loop(ct.tf([1.0, 0.0, 0.0], [1.0, 1.0]), PID(1.0), t)
    with pytest.raises(TypeError, match="plant must be"):
        closed_loop("motor", PID(1.0), t)
    with pytest.raises(TypeError, match="controller must be a labkit PID"):
        closed_loop(DD, ct.tf([1.0], [1.0]), t)


@pytest.mark.parametrize("kwargs, match", [
    (dict(t=np.array([0.0, 0.1, 0.3])), "uniformly sampled"),
    (dict(t=np.array([0.0, 0.2, 0.1])), "strictly increasing"),
    (dict(r=np.ones(7)), r"\br must be a scalar or have one value per time sample"),
    (dict(disturbance=[0.0, math.nan, 0.0, 0.0, 0.0]), r"disturbance\[1\] is nan"),
])
def test_bad_time_and_signals(kwargs, match):
    args = dict(t=np.linspace(0.0, 0.4, 5), r=1.0, disturbance=0.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        closed_loop(DD, PID(1.0), args["t"], args["r"], disturbance=args["disturbance"])


def test_response_label_and_metrics():
    g, pid, t_end = CASES["separately_excited_pi"]
    res = closed_loop(g, pid, _grid(t_end), label="PI")
    assert res.label == "PI"
    assert closed_loop(g, pid, _grid(t_end)).label == str(pid)
    m = res.metrics()
    assert m.steady_state_error == pytest.approx(0.0, abs=1e-4)
    assert m.overshoot > 0


def test_discrete_plant_equals_continuous_plant_sampled_at_the_same_ts():
    """A ZOH-discretised plant in the loop gives what the continuous plant gives sampled."""
    t = np.arange(500) * 0.01
    pid = PID(2.0, 20.0, Ts=0.01, u_min=-5.0, u_max=5.0)
    cont = closed_loop(DD, pid, t)
    disc = closed_loop(ct.c2d(DD.speed_tf(), 0.01, "zoh"), pid, t)
    assert cont.stable and disc.stable
    np.testing.assert_allclose(disc.y, cont.y, atol=1e-9)
    np.testing.assert_allclose(disc.u, cont.u, atol=1e-9)
