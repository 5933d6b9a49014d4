"""Tests of labkit.analysis.frequency: margins, sensitivity, the ultimate point, lead design and
the frequency at a phase, checked against python-control and against first principles. (The
root locus is tested in tests/analysis/test_locus.py, the sampled loop in
tests/analysis/test_digital.py.)"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.analysis.frequency import evaluate, lead_for_phase_margin, loop_margins, ultimate_point
from labkit.analysis.locus import closed_loop_poles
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


def test_a_state_space_loop_has_the_margins_of_its_transfer_function():
    loop = PID(0.05, 2.0).tf() * LAB.speed_tf()
    as_ss, as_tf = loop_margins(ct.ss(loop)), loop_margins(loop)
    assert as_ss.phase_margin == pytest.approx(as_tf.phase_margin, rel=1e-6)
    assert as_ss.sensitivity_peak == pytest.approx(as_tf.sensitivity_peak, rel=1e-6)
    assert as_ss.stable


def test_what_is_not_a_loop_is_named():
    with pytest.raises(ValueError, match="loop_margins: loop must be a python-control system"):
        loop_margins("x")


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


def test_frequency_at_phase_is_the_phase_crossover_and_other_phases():
    from labkit.analysis.frequency import frequency_at_phase
    from labkit.rig.virtual import VirtualRig

    board = VirtualRig().linear_model()
    assert frequency_at_phase(board, -180.0) == pytest.approx(ultimate_point(board).omega,
                                                            rel=1e-9)
    w = frequency_at_phase(board, -150.0)
    assert np.degrees(np.angle(evaluate(board, [w])[0])) == pytest.approx(-150.0, abs=1e-6)
    assert math.isnan(frequency_at_phase(PAPER.speed_tf(), -180.0))   # never gets there
