"""Tests of labkit.analysis.locus: Evans' rules computed (asymptotes, break-away points, axis
crossings), the closed-loop poles under a gain and the gain for a damping ratio, against
python-control, Routh and first principles."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.analysis.frequency import ultimate_point
from labkit.analysis.locus import closed_loop_poles, locus_geometry
from labkit.controllers import PID
from labkit.models import DCMotor

LAB = DCMotor.preset("lab_pmdc_12v").linear()
PAPER = DCMotor.preset("datadriven_pmdc")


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


def test_closed_loop_poles_are_python_controls_for_one_gain_and_for_many():
    g = PAPER.position_tf()
    gains = np.array([0.0, 1.0, 5.0, 20.0])
    many = closed_loop_poles(g, gains)
    assert many.shape == (4, 3) and closed_loop_poles(g, 5.0).shape == (3,)
    np.testing.assert_allclose(closed_loop_poles(g, 5.0), many[2])
    ref = ct.root_locus_map(g, gains).loci
    for row, poles in zip(many, ref, strict=True):
        np.testing.assert_allclose(row, np.sort_complex(poles), rtol=1e-9, atol=1e-9)
        assert np.all(np.diff(row.real) >= 0)                     # sorted by real part
    np.testing.assert_allclose(many[0], np.sort_complex(g.poles()), atol=1e-9)   # K = 0
    with pytest.raises(ValueError, match="closed_loop_poles: gain must be a number"):
        closed_loop_poles(g, "10")
    with pytest.raises(ValueError, match=r"closed_loop_poles: gain must be finite, got nan "
                                         r"\(element 1\)"):
        closed_loop_poles(g, [1.0, math.nan])


def test_a_loop_with_as_many_zeros_as_poles_has_no_asymptotes_and_a_zero_loop_no_locus():
    geo = locus_geometry(ct.tf([1.0, 3.0], [1.0, 1.0]))          # (s + 3)/(s + 1)
    assert math.isnan(geo.centroid) and geo.asymptote_angles == ()
    assert geo.poles.tolist() == [-1.0] and geo.zeros.tolist() == [-3.0]
    assert str(geo) == "1 poles, 1 finite zeros"
    with pytest.raises(ValueError, match="the loop's numerator is zero: no locus"):
        locus_geometry(ct.tf([0.0], [1.0, 1.0]))
    with pytest.raises(ValueError, match="locus_geometry: tolerance must be > 0"):
        locus_geometry(LAB.position_tf(), tolerance=0.0)


def test_the_geometry_reads_as_evans_rules():
    text = str(locus_geometry(PAPER.position_tf())).splitlines()
    assert text[0] == "3 poles, 0 finite zeros"
    assert text[1] == "asymptotes from σ = -3.667 at 60°, 180°, 300°"
    assert text[-1] == "crosses the imaginary axis at ±31.78j rad/s (K = 11.11)"   # Routh


def test_gain_for_damping_names_a_bad_search_range():
    from labkit.analysis.locus import gain_for_damping

    for bad in ((1.0,), "1e-3,1e3", (0.0, 10.0), (1.0, math.inf)):
        with pytest.raises(ValueError, match="gain_for_damping: gain_range"):
            gain_for_damping(LAB.position_tf(), 0.7, gain_range=bad)
    with pytest.raises(ValueError, match="gain_for_damping: zeta must be a number"):
        gain_for_damping(LAB.position_tf(), "0.7")
