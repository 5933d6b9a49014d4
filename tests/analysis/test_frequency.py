"""Margins, sensitivity, the ultimate point, lead design, the root locus and the sampled loop,
checked against python-control and against first principles."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.analysis.digital import (
    alias_frequency,
    delay_phase_lag,
    discretize_pid,
    hold_phase_lag,
    sample_time_for_phase_loss,
    sampled_loop,
)
from labkit.analysis.frequency import evaluate, lead_for_phase_margin, loop_margins, ultimate_point
from labkit.analysis.locus import closed_loop_poles, locus_geometry
from labkit.controllers import PID
from labkit.models import DCMotor

LAB = DCMotor.preset("lab_pmdc_12v").linear()
PAPER = DCMotor.preset("datadriven_pmdc")


def test_margins_are_python_controls_and_ms_is_the_distance_to_minus_one():
    loop = PID(0.05, 2.0).tf() * LAB.speed_tf() * ct.tf(*ct.pade(2e-3, 4))
    m = loop_margins(loop)
    gm, pm, wpc, wgc = ct.margin(loop)
    assert m.gain_margin == pytest.approx(gm) and m.phase_margin == pytest.approx(pm)
    assert m.phase_crossover == pytest.approx(wpc) and m.gain_crossover == pytest.approx(wgc)
    # Ms = 1 / min |1 + L| on a dense grid (independent of the golden refinement)
    w = np.logspace(-1, 5, 200_000)
    assert m.sensitivity_peak == pytest.approx(1 / np.min(np.abs(1 + evaluate(loop, w))),
                                               rel=1e-4)
    assert m.stable and 1 < m.sensitivity_peak < 3


def test_an_unstable_loop_says_so():
    # kp above the ultimate gain of the position loop of the paper's motor
    u = ultimate_point(PAPER.position_tf())
    m = loop_margins(1.2 * u.Ku * PAPER.position_tf())
    assert not m.stable and m.gain_margin < 1
    assert "UNSTABLE" in str(m)
    assert loop_margins(0.8 * u.Ku * PAPER.position_tf()).stable


def test_ultimate_point_is_where_the_closed_loop_poles_reach_the_axis():
    g = PAPER.position_tf()                       # 1000 / (s³ + 11 s² + 1010 s)
    u = ultimate_point(g)
    # Routh: s³ + 11 s² + 1010 s + 1000 K: K = 11·1010/1000, ω = √1010
    assert u.Ku == pytest.approx(11 * 1010 / 1000, rel=1e-9)
    assert u.omega == pytest.approx(math.sqrt(1010), rel=1e-9)
    assert u.Tu == pytest.approx(2 * math.pi / math.sqrt(1010), rel=1e-9)
    poles = closed_loop_poles(g, u.Ku)
    assert np.min(np.abs(poles.real)) < 1e-6
    assert math.isinf(ultimate_point(PAPER.speed_tf()).Ku)  # phase never reaches −180°


def test_lead_meets_its_phase_margin_at_its_crossover():
    g = LAB.position_tf()
    for pm, wc in [(45, 150), (50, 200), (60, 300)]:
        c = lead_for_phase_margin(g, pm, wc)
        m = loop_margins(c * g)
        assert m.phase_margin == pytest.approx(pm, abs=1e-6)
        assert m.gain_crossover == pytest.approx(wc, rel=1e-6)
        zero, pole = -c.zeros()[0].real, -c.poles()[0].real
        assert pole > zero > 0                      # a lead: zero below the pole


def test_lead_refuses_what_one_lead_cannot_do():
    with pytest.raises(ValueError, match="no lead is needed"):
        lead_for_phase_margin(LAB.position_tf(), 30, 5.0)
    with pytest.raises(ValueError, match="less than 90°"):
        lead_for_phase_margin(PAPER.position_tf(), 50, 60.0)
    with pytest.raises(ValueError, match="phase_margin"):
        lead_for_phase_margin(LAB.position_tf(), float("nan"), 100.0)


def test_locus_geometry_of_a_third_order_loop():
    g = PAPER.position_tf()
    geo = locus_geometry(g)
    assert geo.centroid == pytest.approx(-11 / 3)
    assert geo.asymptote_angles == (60.0, 180.0, 300.0)
    # the imaginary-axis crossing is the ultimate point
    assert geo.crossing_gains[0] == pytest.approx(ultimate_point(g).Ku, rel=1e-9)
    assert geo.crossing_frequencies[0] == pytest.approx(math.sqrt(1010), rel=1e-9)


def test_breakaway_is_a_double_pole_on_the_real_axis():
    g = LAB.position_tf()                          # poles 0, −47, −2453: one break-away
    geo = locus_geometry(g)
    assert geo.breakaway.size == 1
    s, k = geo.breakaway[0], geo.breakaway_gains[0]
    assert -47.2 < s.real < 0 and k > 0
    poles = closed_loop_poles(g, k)
    near = poles[np.argsort(np.abs(poles - s))[:2]]
    assert np.allclose(near, s, atol=1e-3 * abs(s))
    # python-control's locus passes through the same double pole
    pz = ct.root_locus_map(g, [k])
    assert np.min(np.abs(pz.loci[0] - s)) < 1e-3 * abs(s)


def test_locus_with_a_zero_breaks_in():
    loop = PID(1.0, 60.0).tf() * LAB.speed_tf()    # zero at −60 between the poles 0 and −47
    geo = locus_geometry(loop)
    assert np.all(geo.breakaway_gains > 0)
    for s, k in zip(geo.breakaway, geo.breakaway_gains, strict=True):
        poles = closed_loop_poles(loop, k)
        assert np.sort(np.abs(poles - s))[1] < 1e-3 * max(1.0, abs(s))


def test_locus_refuses_a_discrete_loop():
    with pytest.raises(ValueError, match="continuous"):
        locus_geometry(ct.tf([1], [1, -0.5], 0.01))


@pytest.mark.parametrize("method, scipy_name", [("zoh", "zoh"), ("tustin", "bilinear"),
                                                ("backward_euler", "backward_diff"),
                                                ("forward_euler", "euler")])
def test_discretisations_are_scipys(method, scipy_name):
    from scipy.signal import cont2discrete

    pid = PID(0.05, 2.0, 1e-4, N=2000.0)
    cz = discretize_pid(pid, 1e-3, method)
    num, den = pid.tf().num[0][0], pid.tf().den[0][0]
    bz, az, _ = cont2discrete((num, den), 1e-3, method=scipy_name)
    w = np.logspace(0, math.log10(math.pi / 1e-3) - 0.01, 50)
    z = np.exp(1j * w * 1e-3)
    assert np.allclose(cz(z), np.polyval(bz[0], z) / np.polyval(az, z), rtol=1e-9)


def test_the_rig_law_as_a_transfer_function_is_the_sampled_law():
    pid = PID(0.05, 2.0, 1e-4, N=2000.0)
    law = pid.law(1e-3)
    e = np.random.default_rng(0).normal(size=200)
    u = np.array([float(law.update(x)) for x in e])
    _, u_tf = ct.forced_response(discretize_pid(pid, 1e-3, "labkit"), U=e)
    assert np.max(np.abs(u - u_tf)) < 1e-12


def test_discretize_refuses_an_unfiltered_derivative_and_bad_input():
    with pytest.raises(ValueError, match="filter"):
        discretize_pid(PID(1.0, 1.0, 0.1), 1e-3, "tustin")
    with pytest.raises(ValueError, match="method"):
        discretize_pid(PID(1.0, 1.0), 1e-3, "magic")
    with pytest.raises(ValueError, match="Ts"):
        discretize_pid(PID(1.0, 1.0), 0.0)


def test_one_sample_of_delay_costs_what_the_formula_says():
    pid, ts = PID(0.02, 1.0), 2e-3
    g = LAB.speed_tf()
    ideal = loop_margins(sampled_loop(g, discretize_pid(pid, ts, "forward_euler"),
                                      delay_samples=0))
    delayed = loop_margins(sampled_loop(g, discretize_pid(pid, ts, "forward_euler"),
                                        delay_samples=1))
    # same gain crossover (a delay does not change |L|), phase lower by ω·Ts
    assert delayed.gain_crossover == pytest.approx(ideal.gain_crossover, rel=1e-6)
    lost = ideal.phase_margin - delayed.phase_margin
    assert lost == pytest.approx(delay_phase_lag(ideal.gain_crossover, ts), rel=1e-4)
    assert hold_phase_lag(100.0, 1e-3) == pytest.approx(math.degrees(0.05))


def test_a_sample_time_chosen_for_a_phase_loss_loses_about_that():
    pid, g = PID(0.02, 1.0), LAB.speed_tf()
    continuous = loop_margins(pid.tf() * g)
    ts = sample_time_for_phase_loss(continuous.gain_crossover, 10.0)
    sampled = loop_margins(sampled_loop(g, discretize_pid(pid, ts, "tustin")))
    assert continuous.phase_margin - sampled.phase_margin == pytest.approx(10.0, abs=1.5)


def test_sampled_loop_checks_its_arguments():
    g = LAB.speed_tf()
    with pytest.raises(ValueError, match="discrete"):
        sampled_loop(g, PID(1.0).tf())
    with pytest.raises(ValueError, match="delay_samples"):
        sampled_loop(g, discretize_pid(PID(1.0), 1e-3), delay_samples=-1)
    with pytest.raises(ValueError, match="samples at"):
        sampled_loop(g, discretize_pid(PID(1.0), 1e-3), 2e-3)
    assert sampled_loop(g, PID(1.0, Ts=1e-3)).dt == 1e-3


def test_alias_folds_into_the_first_nyquist_band():
    fs = 1000.0
    assert alias_frequency(10.0, fs) == 10.0
    assert alias_frequency(990.0, fs) == pytest.approx(10.0)
    assert alias_frequency(1010.0, fs) == pytest.approx(10.0)
    assert alias_frequency(600.0, fs) == pytest.approx(400.0)
    # a sampled sine of 990 Hz is the same samples as one of −10 Hz
    k = np.arange(50)
    assert np.allclose(np.cos(2 * np.pi * 990 * k / fs), np.cos(2 * np.pi * 10 * k / fs))
    with pytest.raises(ValueError):
        alias_frequency(1.0, 0.0)


def test_frequency_at_phase_is_the_phase_crossover_and_other_phases():
    from labkit.analysis.frequency import frequency_at_phase
    from labkit.rig.virtual import VirtualRig

    board = VirtualRig().linear_model()
    assert frequency_at_phase(board, -180.0) == pytest.approx(ultimate_point(board).omega,
                                                            rel=1e-9)
    w = frequency_at_phase(board, -150.0)
    assert np.degrees(np.angle(evaluate(board, [w])[0])) == pytest.approx(-150.0, abs=1e-6)
    assert math.isnan(frequency_at_phase(PAPER.speed_tf(), -180.0))   # never gets there


def test_gain_for_damping_puts_the_dominant_pair_on_the_damping_line():
    from labkit.analysis.locus import dominant_pair, gain_for_damping

    for zeta in (0.5, 0.7, 0.9):
        k = gain_for_damping(LAB.position_tf(), zeta)
        pair = dominant_pair(closed_loop_poles(LAB.position_tf(), k))
        assert -pair.real / abs(pair) == pytest.approx(zeta, abs=1e-9)
    assert math.isnan(gain_for_damping(ct.tf([1], [1, 1]), 0.5))   # one pole: never complex
    with pytest.raises(ValueError, match="zeta"):
        gain_for_damping(LAB.position_tf(), 1.2)
    assert dominant_pair(np.array([-1.0, -2.0])) is None
