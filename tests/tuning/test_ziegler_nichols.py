"""Ultimate gain, Ziegler–Nichols/SIMC rules and the reaction curve (the relay test is in
test_relay.py, the P sweep in test_p_sweep.py)."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from scipy.signal import lfilter

from labkit import data
from labkit.controllers import PID
from labkit.errors import NoUltimateGain
from labkit.identify import fit_fopdt
from labkit.identify._tfest import zoh_filter
from labkit.models import DCMotor
from labkit.sim import closed_loop_batch
from labkit.tuning import (
    PIDGains,
    reaction_curve,
    simc,
    ultimate_gain,
    ziegler_nichols,
    ziegler_nichols_open_loop,
)

CUBIC = ct.tf([1.0], [1.0, 3.0, 3.0, 1.0])       # 1/(s+1)^3: Ku = 8, ωu = √3
MOTOR = DCMotor.preset("datadriven_pmdc")         # 1000/(s² + 11 s + 1010)


# ------------------------------------------------------------- ultimate gain
def test_ultimate_gain_of_third_order_lag_is_exact():
    u = ultimate_gain(CUBIC)
    assert u.Ku == pytest.approx(8.0, abs=1e-6)
    assert u.wu == pytest.approx(math.sqrt(3.0), abs=1e-6)
    assert u.Tu == pytest.approx(2 * math.pi / math.sqrt(3.0), abs=1e-6)


def test_ultimate_gain_of_delayed_motor_matches_the_notes():
    u = ultimate_gain(MOTOR, delay=0.01, pade_order=5)
    assert u.Ku == pytest.approx(1.138, rel=0.01)
    assert u.wu == pytest.approx(45.10, rel=0.01)
    assert u.Tu == pytest.approx(0.1393, rel=0.01)
    # The same plant as a transfer function and as a state-space model.
    for form in (MOTOR.speed_tf(), ct.ss(MOTOR.speed_tf())):
        assert ultimate_gain(form, delay=0.01).Ku == pytest.approx(u.Ku, rel=1e-9)


def test_ultimate_gain_marks_the_stability_boundary():
    u = ultimate_gain(CUBIC)
    t = np.linspace(0, 5, 501)
    batch = closed_loop_batch(CUBIC, PID(0.0), [[0.99 * u.Ku, 0, 0], [1.01 * u.Ku, 0, 0]], t)
    assert batch.stable.tolist() == [True, False]


def test_identified_model_brings_its_dead_time():
    t = np.arange(0, 1.0, 1e-3)
    b, a = zoh_filter([33.0], [0.02, 1.0], 1e-3, 0.004)
    y = lfilter(b, a, np.ones_like(t))
    model = fit_fopdt((t, y))
    assert model.L == pytest.approx(0.004, rel=1e-3)
    by_model = ultimate_gain(model)
    by_hand = ultimate_gain(ct.tf([model.K], [model.tau, 1.0]), delay=model.L)
    assert by_model.Ku == pytest.approx(by_hand.Ku, rel=1e-9)


def test_sampled_controller_gives_an_ultimate_gain_that_the_simulator_confirms():
    u = ultimate_gain(MOTOR, Ts=0.01)
    same = ultimate_gain(ct.c2d(MOTOR.speed_tf(), 0.01, "zoh"))
    assert u.Ku == pytest.approx(same.Ku, rel=1e-9)
    assert u.wu == pytest.approx(same.wu, rel=1e-9)
    t = np.arange(0, 2, 1e-3)
    batch = closed_loop_batch(MOTOR, PID(0.0, Ts=0.01), [[0.98 * u.Ku, 0, 0],
                                                         [1.02 * u.Ku, 0, 0]], t)
    assert batch.stable.tolist() == [True, False]


def test_bare_second_order_motor_has_no_ultimate_gain():
    with pytest.raises(NoUltimateGain) as info:
        ultimate_gain(MOTOR)
    msg = str(info.value)
    assert isinstance(info.value, ValueError)
    assert "−180°" in msg
    assert "stable for every proportional gain" in msg
    assert "delay" in msg and "sampled" in msg and "filter" in msg


def test_first_order_message_names_its_phase():
    with pytest.raises(NoUltimateGain, match="lowest is −90.0°"):
        ultimate_gain(ct.tf([1.0], [1.0, 1.0]))


def test_unstable_plant_is_refused():
    with pytest.raises(NoUltimateGain, match="unstable already"):
        ultimate_gain(ct.tf([1.0], [1.0, -1.0]))


def test_bad_arguments():
    with pytest.raises(TypeError, match="plant must be"):
        ultimate_gain("motor")
    with pytest.raises(ValueError, match="delay"):
        ultimate_gain(MOTOR, delay=-1)
    with pytest.raises(ValueError, match="whole number of samples"):
        ultimate_gain(ct.c2d(MOTOR.speed_tf(), 0.01), delay=0.015)


# ------------------------------------------------------------------ the rules
# Ku = 10, Tu = 2 s, computed by hand from the tables (Ki = Kp/Ti, Kd = Kp·Td).
ZN_CASES = [
    ("classic", "P", (5.0, 0.0, 0.0)),
    ("classic", "PI", (4.5, 4.5 / (2 / 1.2), 0.0)),            # Ti = 1.6667 s: ki = 2.7
    ("classic", "PID", (6.0, 6.0, 1.5)),                       # Ti = 1 s, Td = 0.25 s
    ("paper", "P", (5.0, 0.0, 0.0)),
    ("paper", "PI", (10 / 2.2, (10 / 2.2) / (2 / 1.2), 0.0)),  # 4.5455, 2.7273
    ("paper", "PID", (10 / 1.7, 10 / 1.7, (10 / 1.7) * 0.25)),  # 5.8824, 5.8824, 1.4706
    ("tyreus-luyben", "PI", (3.125, 3.125 / 4.4, 0.0)),        # Ti = 4.4 s
    ("tyreus-luyben", "PID", (10 / 2.2, (10 / 2.2) / 4.4, (10 / 2.2) * (2 / 6.3))),
]


@pytest.mark.parametrize("rule, kind, expected", ZN_CASES)
def test_closed_loop_rules(rule, kind, expected):
    g = ziegler_nichols(10.0, 2.0, kind, rule)
    assert isinstance(g, PIDGains)
    assert tuple(g) == pytest.approx(expected, rel=1e-12)


def test_rule_errors_and_gains_helpers():
    with pytest.raises(ValueError, match="no P setting"):
        ziegler_nichols(10, 2, "P", "tyreus-luyben")
    with pytest.raises(ValueError, match="rule must be"):
        ziegler_nichols(10, 2, "PID", "cohen-coon")
    with pytest.raises(ValueError, match="kind must be"):
        ziegler_nichols(10, 2, "PDD")
    with pytest.raises(ValueError, match="Ku must be > 0"):
        ziegler_nichols(0, 2)
    g = ziegler_nichols(10, 2, "PID")
    assert g.Ti == pytest.approx(1.0) and g.Td == pytest.approx(0.25)
    pid = g.pid(N=100.0, Ts=0.001)
    assert isinstance(pid, PID) and pid.gains == tuple(g) and pid.N == 100.0
    kp, ki, kd = g
    assert (kp, ki, kd) == (g.kp, g.ki, g.kd)
    assert ziegler_nichols(10, 2, "P").Ti == math.inf


def test_open_loop_rules():
    # K = 2, L = 0.5 s, T = 3 s: T/(K L) = 3.
    assert tuple(ziegler_nichols_open_loop(2, 0.5, 3, "P")) == pytest.approx((3.0, 0, 0))
    assert tuple(ziegler_nichols_open_loop(2, 0.5, 3, "PI")) == pytest.approx(
        (2.7, 2.7 / (0.5 / 0.3), 0))                                # Ti = 1.667 s: ki = 1.62
    assert tuple(ziegler_nichols_open_loop(2, 0.5, 3, "PID")) == pytest.approx((3.6, 3.6, 0.9))
    with pytest.raises(ValueError, match="L must be > 0"):
        ziegler_nichols_open_loop(2, 0, 3)


def test_simc():
    # K = 2, τ = 3 s, θ = 0.5 s, τc = θ: kc = 3/(2·1) = 1.5, τI = min(3, 4) = 3 s.
    assert tuple(simc(2, 3, 0.5)) == pytest.approx((1.5, 0.5, 0.0))
    # τc = 0.1 s: kc = 3/(2·0.6) = 2.5, τI = min(3, 2.4) = 2.4 s.
    assert tuple(simc(2, 3, 0.5, tau_c=0.1)) == pytest.approx((2.5, 2.5 / 2.4, 0.0))
    # Second-order: series τD = τ2 = 0.2 s → parallel kp = 1.5(1 + 0.2/3), kd = 1.5·0.2.
    assert tuple(simc(2, 3, 0.5, kind="PID", tau2=0.2)) == pytest.approx((1.6, 0.5, 0.3))
    with pytest.raises(ValueError, match="tau_c > 0"):
        simc(2, 3, 0.0)
    with pytest.raises(ValueError, match="needs tau2"):
        simc(2, 3, 0.5, kind="PID")


# -------------------------------------------------------------- reaction curve
def _response(num, den, delay=0.0, dt=1e-3, t_end=15.0):
    t = np.arange(0, t_end, dt)
    b, a = zoh_filter(num, den, dt, delay)
    return t, lfilter(b, a, np.ones_like(t))


def test_reaction_curve_of_a_true_fopdt_gives_l_and_t():
    t, y = _response([2.0], [1.5, 1.0], delay=0.3)
    rc = reaction_curve(t, y)
    assert rc.K == pytest.approx(2.0, rel=1e-3)
    assert rc.L == pytest.approx(0.3, rel=0.01)
    assert rc.T == pytest.approx(1.5, rel=0.01)
    assert rc.window == 5                                    # clean data: shortest window


def test_reaction_curve_of_an_overdamped_second_order_is_the_analytic_tangent():
    T1, T2 = 1.0, 0.2
    t, y = _response([1.0], np.polymul([T1, 1.0], [T2, 1.0]))
    rc = reaction_curve(t, y)
    ti = T1 * T2 / (T1 - T2) * math.log(T1 / T2)             # inflection time
    yi = 1 - (T1 * math.exp(-ti / T1) - T2 * math.exp(-ti / T2)) / (T1 - T2)
    slope = (math.exp(-ti / T1) - math.exp(-ti / T2)) / (T1 - T2)
    assert rc.t_inflection == pytest.approx(ti, abs=2e-3)
    assert rc.L == pytest.approx(ti - yi / slope, rel=0.01)  # 0.1070 s
    assert rc.T == pytest.approx(1.0 / slope, rel=0.01)      # 1.4953 s
    # The tangent touches the curve at the inflection and is clipped to [y0, y_final].
    assert rc.tangent([ti])[0] == pytest.approx(yi, abs=1e-3)
    assert rc.tangent([0.0, 100.0]).tolist() == pytest.approx([0.0, rc.y_final])
    # With noise the derivative is smoothed over a longer window and stays close.
    noisy = y + np.random.default_rng(0).normal(0.0, 0.01, y.size)
    rn = reaction_curve(t, noisy)
    assert rn.window > 5
    assert rn.L == pytest.approx(rc.L, abs=0.01)
    assert rn.T == pytest.approx(rc.T, rel=0.03)


def test_reaction_curve_on_the_recorded_motor_step():
    ds = data.load("pmdc_step")
    rc = reaction_curve(ds)
    fit = fit_fopdt(ds)
    assert rc.t_step == pytest.approx(0.1)
    assert rc.du == pytest.approx(6.0)
    assert rc.K == pytest.approx(fit.K, rel=0.02)            # ≈ 33 (rad/s)/V
    assert 0.0 < rc.L < 0.01                                 # a few ms
    assert 0.01 < rc.T < 0.05                                # tens of ms
    assert rc.T == pytest.approx(fit.tau, rel=0.5)
    gains = rc.ziegler_nichols("PI")
    assert gains.kp > 0 and gains.ki > 0


def test_reaction_curve_errors():
    t = np.linspace(0, 1, 101)
    with pytest.raises(ValueError, match="does not respond"):
        reaction_curve(t, np.zeros_like(t))
    with pytest.raises(ValueError, match="odd"):
        reaction_curve(t, 1 - np.exp(-5 * t), window=6)


def test_reaction_curve_without_dead_time():
    t, y = _response([1.0], [0.5, 1.0], t_end=5.0)          # first order: steepest at t = 0
    rc = reaction_curve(t, y, u_step=2.0)
    assert rc.L == 0.0
    assert rc.K == pytest.approx(0.5, rel=1e-3)
    assert rc.T == pytest.approx(0.5, rel=0.01)
    with pytest.raises(ValueError, match="no apparent dead time"):
        rc.ziegler_nichols()
    assert rc.simc(tau_c=0.1).kp == pytest.approx(0.5 / (0.5 * 0.1), rel=0.01)
