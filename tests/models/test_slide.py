"""Tests of labkit.models._slide: the linear slide of Mekid & Olejniczak (2000) — its
parameters, checked by name, and its encoder reading (noise, then whole counts)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from labkit.models import LinearSlide


@pytest.mark.parametrize("kw, name", [
    ({"J": 0.0}, "J"), ({"Km": -1.0}, "Km"), ({"i_max": float("nan")}, "i_max"),
    ({"tau_c": -0.1}, "tau_c"), ({"sigma": 0.0}, "sigma"), ({"load": float("inf")}, "load"),
    ({"resolution": -1e-6}, "resolution"), ({"noise_std": -1.0}, "noise_std"),
])
def test_bad_slide_parameters_name_the_parameter(kw, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        LinearSlide(**kw)


def test_the_defaults_are_the_documented_slide():
    slide = LinearSlide()
    assert (slide.J, slide.Km, slide.i_max) == (0.01, 0.5, 6.0)
    assert slide.prerolling_distance == pytest.approx(0.02 / 50.0)   # 0.4 mrad
    assert slide.resolution == pytest.approx(16e-9 / 10e-3)         # 16 nm on a 10 mm roller
    assert type(LinearSlide(J=1).J) is float


@pytest.mark.parametrize("theta, counts", [(3.5, 3), (2.0, 2), (-0.5, -1), (0.0, 0),
                                           (-2.0, -2), (1.0 - 1e-12, 1)])
def test_the_encoder_counts_whole_steps_down(theta, counts):
    """floor(θ/resolution), as an incremental encoder counts edges; a hair below a count (within
    rounding of θ/resolution) is that count."""
    slide = LinearSlide()
    assert slide.measure(theta * slide.resolution, None) == pytest.approx(
        counts * slide.resolution, rel=1e-12, abs=0)


def test_a_perfect_sensor_reads_the_angle_and_a_noisy_one_needs_its_generator():
    assert LinearSlide(resolution=0.0).measure(1.2345e-5, None) == 1.2345e-5
    noisy = LinearSlide(noise_std=1e-6)
    reading = noisy.measure(1e-4, np.random.default_rng(7))
    z = np.random.default_rng(7).standard_normal()
    assert reading == pytest.approx(noisy.resolution * math.floor((1e-4 + 1e-6 * z)
                                                                  / noisy.resolution + 1e-9))
    with pytest.raises(ValueError, match="LinearSlide.measure: rng is needed when noise_std > 0"):
        noisy.measure(1e-4, None)


@pytest.mark.parametrize("kw, text", [
    ({"J": "0.01"}, "LinearSlide: J must be a number, got '0.01'"),
    ({"load": True}, "LinearSlide: load must be a number, got True"),
    ({"sigma": -50.0}, "LinearSlide: sigma must be > 0, got -50.0"),
])
def test_a_bad_parameter_is_refused_with_the_class_and_the_value(kw, text):
    with pytest.raises(ValueError) as info:
        LinearSlide(**kw)
    assert str(info.value) == text
