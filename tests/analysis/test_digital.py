"""Tests of labkit.analysis.digital: discretised PIDs (scipy's methods and the rig's own law),
the sampled loop, and what sampling costs in phase, against scipy, python-control and the
formulas."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.analysis.digital import (
    METHODS,
    alias_frequency,
    delay_phase_lag,
    discretize_pid,
    hold_phase_lag,
    sample_time_for_phase_loss,
    sampled_loop,
)
from labkit.analysis.frequency import loop_margins
from labkit.controllers import PID
from labkit.models import DCMotor

LAB = DCMotor.preset("lab_pmdc_12v").linear()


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


def test_the_rig_law_without_a_derivative_filter_is_still_the_sampled_law():
    """The rig's backward difference needs no filter (the textbook methods do)."""
    pid = PID(0.05, 2.0, 1e-4)
    law = pid.law(1e-3)
    e = np.random.default_rng(1).normal(size=100)
    u = np.array([float(law.update(x)) for x in e])
    _, u_tf = ct.forced_response(discretize_pid(pid, 1e-3, "labkit"), U=e)
    assert np.max(np.abs(u - u_tf)) < 1e-12


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_gives_a_discrete_controller_with_the_pids_gain_at_low_frequency(method):
    pid = PID(0.5, 0.0, 1e-3, N=200.0)                 # PD: a finite DC gain kp
    cz = discretize_pid(pid, 1e-3, method)
    assert cz.isdtime(strict=True) and cz.dt == 1e-3
    assert ct.dcgain(cz) == pytest.approx(0.5, rel=1e-9)


def test_the_phase_lags_are_the_formulas_in_degrees():
    w = np.array([10.0, 100.0, 1000.0])
    np.testing.assert_allclose(hold_phase_lag(w, 1e-3), np.degrees(w * 1e-3 / 2))
    np.testing.assert_allclose(delay_phase_lag(w, 1e-3, 2.5), np.degrees(2.5 * w * 1e-3))
    assert delay_phase_lag(0.0, 1e-3) == 0.0
    # (d + ½)·ωc·Ts = the phase given away, in radians
    for d in (0, 1, 3):
        ts = sample_time_for_phase_loss(200.0, 15.0, delay_samples=d)
        assert (d + 0.5) * 200.0 * ts == pytest.approx(math.radians(15.0))
        assert hold_phase_lag(200.0, ts) + delay_phase_lag(200.0, ts, d) == pytest.approx(15.0)


@pytest.mark.parametrize("call, match", [
    (lambda: delay_phase_lag(10.0, 1e-3, -1.0), "delay_phase_lag: samples must be >= 0"),
    (lambda: delay_phase_lag([10.0, -1.0], 1e-3), r"delay_phase_lag: omega must be finite and "
                                                  r">= 0, got -1.0 \(element 1\)"),
    (lambda: alias_frequency(-5.0, 100.0), "alias_frequency: frequency_hz must be finite"),
    (lambda: sample_time_for_phase_loss(100.0, 10.0, delay_samples=0.5),
     "sample_time_for_phase_loss: delay_samples must be a whole number"),
    (lambda: sampled_loop(LAB.speed_tf(), PID(1.0)), "sampled_loop: Ts must be a number, got None"),
])
def test_bad_arguments_are_named_with_the_function(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_a_sampled_loop_with_no_delay_is_python_controls_zoh_product():
    g, ts = LAB.speed_tf(), 1e-3
    cz = discretize_pid(PID(0.02, 1.0), ts, "tustin")
    ref = cz * ct.sample_system(g, ts, "zoh")
    loop = sampled_loop(g, cz, delay_samples=0)
    z = np.exp(1j * np.logspace(0, 3, 20) * ts)
    np.testing.assert_allclose(loop(z), ref(z), rtol=1e-9)
    np.testing.assert_allclose(sampled_loop(g, cz, delay_samples=2)(z), ref(z) / z ** 2,
                               rtol=1e-9)
