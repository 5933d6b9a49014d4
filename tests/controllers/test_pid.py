"""Tests of labkit.controllers: PID transfer function, argument checks and the sampled law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from labkit.controllers import PID, PIDState

FREQS = np.array([0.01, 0.3, 1.0, 7.0, 50.0, 400.0, 3e3, 1e5])


def _freq(sys, w=FREQS) -> np.ndarray:
    return np.array([complex(sys(1j * wk)) for wk in w])


def _c_by_hand(kp, ki, kd, n, w=FREQS) -> np.ndarray:
    s = 1j * w
    deriv = kd * s if n is None else kd * n * s / (s + n)
    return kp + ki / s + deriv


# ------------------------------------------------------------------ tf()
@pytest.mark.parametrize("kp, ki, kd, n", [
    (2.182, 35.81, 0.0, None),      # PI (Table IV of the separately excited motor)
    (100.0, 100.0, 0.0, None),
    (1.0, 0.5, 0.05, 50.0),         # PID with filter
    (95.007, 119.972, 8.219, 100.0),
    (95.007, 119.972, 8.219, 1e4),
    (3.0, 0.0, 0.2, 20.0),          # PD with filter
    (1.5, 2.0, 0.1, None),          # ideal derivative (improper)
    (4.0, 0.0, 0.0, None),          # P only
    (0.0, 3.0, 0.0, None),          # I only
])
def test_tf_matches_parallel_form(kp, ki, kd, n):
    c = PID(kp, ki, kd, N=n)
    np.testing.assert_allclose(_freq(c.tf()), _c_by_hand(kp, ki, kd, n), rtol=1e-12)


def test_tf_has_the_documented_names_and_is_continuous():
    c = PID(1.0, 2.0, 0.1, N=10.0).tf()
    assert c.isctime()
    assert c.input_labels == ["e"] and c.output_labels == ["u"]


def test_filtered_derivative_tends_to_ideal_for_large_n():
    ideal = _freq(PID(1.0, 2.0, 0.1).tf(), FREQS[:5])
    filt = _freq(PID(1.0, 2.0, 0.1, N=1e7).tf(), FREQS[:5])
    np.testing.assert_allclose(filt, ideal, rtol=1e-4)


# ------------------------------------------------------------- arguments
@pytest.mark.parametrize("field", ["kp", "ki", "kd"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nonfinite_gain_raises_naming_it(field, value):
    kwargs = dict(kp=1.0, ki=1.0, kd=1.0)
    kwargs[field] = value
    with pytest.raises(ValueError, match=rf"PID: {field} must be finite"):
        PID(**kwargs)


@pytest.mark.parametrize("field", ["N", "Ts"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_nonpositive_n_or_ts_raises(field, value):
    with pytest.raises(ValueError, match=rf"PID: {field} must be > 0"):
        PID(1.0, **{field: value})


@pytest.mark.parametrize("field", ["N", "Ts", "u_min", "u_max"])
def test_nonfinite_option_raises(field):
    with pytest.raises(ValueError, match=rf"PID: {field} must be finite"):
        PID(1.0, **{field: math.nan})


@pytest.mark.parametrize("lo, hi", [(1.0, 1.0), (2.0, -2.0)])
def test_u_min_not_below_u_max_raises(lo, hi):
    with pytest.raises(ValueError, match="u_min.*u_max"):
        PID(1.0, u_min=lo, u_max=hi)


def test_unknown_anti_windup_raises():
    with pytest.raises(ValueError, match=r"anti_windup must be one of.*'backcalc'"):
        PID(1.0, anti_windup="backcalc")


def test_one_sided_limit_is_allowed():
    assert PID(1.0, u_max=5.0).is_limited
    assert PID(1.0, u_min=-5.0).is_limited
    assert not PID(1.0).is_limited


def test_with_gains_keeps_structure():
    base = PID(1.0, 2.0, 0.1, N=50.0, Ts=1e-3, u_min=-12, u_max=12, anti_windup="none")
    other = base.with_gains(3.0, 4.0, 0.5)
    assert other.gains == (3.0, 4.0, 0.5)
    assert (other.N, other.Ts, other.u_min, other.u_max, other.anti_windup) == \
        (50.0, 1e-3, -12.0, 12.0, "none")


def test_discretization_coefficients():
    ts, n, kd = 1e-3, 200.0, 0.05
    a, c = PID(1.0, 0.0, kd, N=n, Ts=ts).discretization()
    tf_ = 1.0 / n
    assert a == pytest.approx(tf_ / (tf_ + ts), rel=1e-15)
    assert c == pytest.approx(kd / (tf_ + ts), rel=1e-15)
    a, c = PID(1.0, 0.0, kd).discretization(ts)
    assert a == 0.0 and c == pytest.approx(kd / ts, rel=1e-15)
    with pytest.raises(ValueError, match="Ts"):
        PID(1.0).discretization()  # continuous controller and no Ts given


def test_str_mentions_structure():
    text = str(PID(2.0, 30.0, 0.01, N=200, Ts=1e-3, u_min=-12, u_max=12))
    for part in ("kp=2", "ki=30", "kd=0.01", "N=200", "Ts=0.001", "[-12, 12]"):
        assert part in text


# ---------------------------------------------------- the sampled law by hand
def _reference_law(errors, kp, ki, kd, ts, n=None, u_min=None, u_max=None,
                   anti_windup="clamp"):
    """The recurrence of the controllers module docstring, one scalar tick at a time."""
    if n is None:
        a, c = 0.0, kd / ts
    else:
        tf_ = 1.0 / n
        a, c = tf_ / (tf_ + ts), kd / (tf_ + ts)
    integral, deriv, e_prev = 0.0, 0.0, 0.0
    out, integrals = [], []
    for e in errors:
        deriv = a * deriv + c * (e - e_prev)
        v = kp * e + integral + deriv
        u = v
        if u_max is not None and v > u_max:
            u = u_max
        if u_min is not None and v < u_min:
            u = u_min
        # Conditional integration: hold I when saturated and e pushes further out.
        pushes_out = (v > u and ki * e > 0) or (v < u and ki * e < 0)
        if not (anti_windup == "clamp" and pushes_out):
            integral += ki * ts * e
        e_prev = e
        out.append(u)
        integrals.append(integral)
    return np.array(out), np.array(integrals)


def _run_law(pid: PID, errors, shape=()):
    law = pid.law(shape=shape)
    out, integrals = [], []
    for e in errors:
        out.append(law.update(np.broadcast_to(e, shape)))
        integrals.append(np.copy(law.state.integral))
    return np.array(out), np.array(integrals)


ERRORS = [1.0, 0.8, 0.5, -0.2, -0.6, 0.1, 0.0, 0.3]


def test_first_ticks_by_hand_ideal_derivative():
    # kp=2, ki=10, kd=0.05, Ts=0.1, N=None: c = kd/Ts = 0.5, a = 0.
    pid = PID(2.0, 10.0, 0.05, Ts=0.1)
    u, integral = _run_law(pid, [1.0, 0.5, 0.25])
    # k=0: D = 0.5·(1 − 0) = 0.5;  u = 2 + 0 + 0.5 = 2.5;       I ← 0 + 10·0.1·1 = 1
    # k=1: D = 0.5·(0.5 − 1) = −0.25; u = 1 + 1 − 0.25 = 1.75;  I ← 1 + 0.5 = 1.5
    # k=2: D = 0.5·(0.25 − 0.5) = −0.125; u = 0.5 + 1.5 − 0.125 = 1.875; I ← 1.75
    np.testing.assert_allclose(u, [2.5, 1.75, 1.875], rtol=1e-15)
    np.testing.assert_allclose(integral, [1.0, 1.5, 1.75], rtol=1e-15)


def test_first_ticks_by_hand_filtered_derivative():
    # Ts = 0.1, N = 10 → Tf = 0.1, a = 0.5, c = kd/(Tf+Ts) = 0.2/0.2 = 1.
    pid = PID(1.0, 0.0, 0.2, N=10.0, Ts=0.1)
    u, _ = _run_law(pid, [1.0, 1.0, 1.0, 0.0])
    # D: 1, 0.5, 0.25, 0.125 − 1 = −0.875;  u = e + D
    np.testing.assert_allclose(u, [2.0, 1.5, 1.25, -0.875], rtol=1e-15)


@pytest.mark.parametrize("kwargs", [
    dict(kp=2.0, ki=10.0, kd=0.05, ts=0.1),
    dict(kp=1.2, ki=30.0, kd=0.02, ts=0.01, n=100.0),
    dict(kp=0.5, ki=5.0, kd=0.0, ts=0.05),
])
def test_unlimited_law_matches_recurrence(kwargs):
    ts = kwargs.pop("ts")
    n = kwargs.pop("n", None)
    pid = PID(**kwargs, N=n, Ts=ts)
    u, integral = _run_law(pid, ERRORS)
    u_ref, i_ref = _reference_law(ERRORS, **kwargs, ts=ts, n=n)
    np.testing.assert_allclose(u, u_ref, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(integral, i_ref, rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("anti_windup", ["clamp", "none"])
def test_limited_law_matches_recurrence(anti_windup):
    errors = [3.0, 3.0, 2.5, 2.0, 0.5, -0.5, -8.0, -8.0, -6.0, -1.0, 0.2, 0.2]
    kw = dict(kp=1.0, ki=5.0, kd=0.01, ts=0.1, n=50.0, u_min=-2.0, u_max=2.5)
    pid = PID(kw["kp"], kw["ki"], kw["kd"], N=kw["n"], Ts=kw["ts"], u_min=kw["u_min"],
              u_max=kw["u_max"], anti_windup=anti_windup)
    u, integral = _run_law(pid, errors)
    u_ref, i_ref = _reference_law(errors, **kw, anti_windup=anti_windup)
    np.testing.assert_allclose(u, u_ref, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(integral, i_ref, rtol=1e-13, atol=1e-14)
    assert np.all(u <= 2.5) and np.all(u >= -2.0)
    assert np.any(u == 2.5) and np.any(u == -2.0)  # the case really saturates both ways


def test_output_clipping_by_hand():
    pid = PID(10.0, 0.0, 0.0, Ts=0.1, u_min=-1.0, u_max=2.0)
    u, _ = _run_law(pid, [0.05, 0.5, -0.05, -3.0])
    np.testing.assert_array_equal(u, [0.5, 2.0, -0.5, -1.0])


def test_one_sided_limit():
    pid = PID(10.0, 0.0, 0.0, Ts=0.1, u_max=2.0)
    u, _ = _run_law(pid, [1.0, -1.0])
    np.testing.assert_array_equal(u, [2.0, -10.0])


def test_clamp_holds_integrator_while_saturated_by_hand():
    # kp = 1, ki = 10, Ts = 0.1, u_max = 1.5; constant error 1.
    # k=0: v = 1 + 0 = 1 (not saturated) → I = 1
    # k=1: v = 1 + 1 = 2 > 1.5, error positive → clamp holds I = 1 ("none": I = 2)
    # k=2: same → I stays 1 ("none": I = 3)
    # k=3: e = −0.2: v = −0.2 + 1 = 0.8, not saturated → I = 1 − 0.2 = 0.8 ("none": 2.8)
    errors = [1.0, 1.0, 1.0, -0.2]
    clamp = PID(1.0, 10.0, Ts=0.1, u_max=1.5, anti_windup="clamp")
    none = PID(1.0, 10.0, Ts=0.1, u_max=1.5, anti_windup="none")
    u_c, i_c = _run_law(clamp, errors)
    u_n, i_n = _run_law(none, errors)
    np.testing.assert_allclose(i_c, [1.0, 1.0, 1.0, 0.8], rtol=1e-15)
    np.testing.assert_allclose(u_c, [1.0, 1.5, 1.5, 0.8], rtol=1e-15)
    np.testing.assert_allclose(i_n, [1.0, 2.0, 3.0, 2.8], rtol=1e-15)
    np.testing.assert_allclose(u_n, [1.0, 1.5, 1.5, 1.5], rtol=1e-15)  # wound up: still stuck


def test_clamp_integrates_when_error_pulls_out_of_saturation():
    # Saturated high but the error is negative: integrating helps leave saturation.
    pid = PID(1.0, 10.0, Ts=0.1, u_max=1.0)
    law = pid.law()
    law.state = state = PIDState(np.array(5.0), np.array(0.0), np.array(0.0))
    u = law.update(-0.5)
    state = law.state
    assert u == 1.0  # v = −0.5 + 5 = 4.5, clipped
    assert state.integral == pytest.approx(5.0 - 0.5, rel=1e-15)
    assert state.last_error == -0.5


def test_batched_gains_match_scalar_runs():
    rng = np.random.default_rng(7)
    kp = rng.uniform(0.1, 3.0, 6)
    ki = rng.uniform(0.0, 20.0, 6)
    kd = rng.uniform(0.0, 0.05, 6)
    ts, n, u_lim = 0.01, 100.0, 1.5
    template = PID(1.0, 1.0, 1.0, N=n, Ts=ts, u_min=-u_lim, u_max=u_lim)
    law = template.law(kp=kp, ki=ki, kd=kd)
    errors = rng.normal(0.0, 1.0, 30)
    batched = np.array([law.update(np.full(6, e)) for e in errors])
    for j in range(6):
        ref, _ = _reference_law(errors, kp[j], ki[j], kd[j], ts, n, -u_lim, u_lim)
        np.testing.assert_allclose(batched[:, j], ref, rtol=1e-12, atol=1e-13)


def test_a_new_law_is_at_rest_and_reset_returns_it_there():
    law = PID(1.0, 2.0, Ts=0.1).law(shape=(3,))
    st = law.state
    for arr in (st.integral, st.derivative, st.last_error):
        np.testing.assert_array_equal(arr, np.zeros(3))
    law.update(np.array([1.0, -2.0, 3.0]))
    assert np.all(law.state.integral != 0)
    law.reset(np.array([True, False, False]))
    assert law.state.integral[0] == 0 and law.state.integral[1] != 0
    law.reset()
    np.testing.assert_array_equal(law.state.integral, np.zeros(3))


def test_per_tick_limits_replace_the_controllers_own():
    law = PID(10.0, Ts=0.1, u_min=-5.0, u_max=5.0).law()
    assert float(law.update(1.0)) == 5.0
    assert float(law.update(1.0, u_min=-1.0, u_max=2.0)) == 2.0


def test_a_continuous_controller_needs_a_sample_time_for_its_law():
    with pytest.raises(ValueError, match="Ts"):
        PID(1.0).law()


def test_gain_units_are_those_of_the_parallel_form():
    """With kp in V/(rad/s), ki is V/rad and kd V·s²/rad — not "per second" and "seconds"
    (those are the ideal form's Ti and Td)."""
    from labkit.tuning import PIDGains
    from labkit.widgets import MotorDashboard

    assert "V/rad" in PID.__doc__ and "V·s²/rad" in PID.__doc__
    assert "(per second)" not in PID.__doc__ and "(seconds)" not in PID.__doc__
    assert "V/rad" in MotorDashboard.__doc__ and "per second" not in MotorDashboard.__doc__
    shown = str(PIDGains(0.5, 10.0, 0.01))
    assert "1/s" not in shown and " s" not in shown.replace("parallel form", "")
