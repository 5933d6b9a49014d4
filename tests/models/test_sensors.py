"""Tests of labkit.models._sensors: the tachometer/ADC chain and the incremental encoder."""

from __future__ import annotations

import math

import numpy as np
import pytest

from labkit.models import RPM, Encoder, Tachometer

DT = 1e-4
T = np.arange(2000) * DT  # 0.2 s: 100 RC time constants of the default 2 ms filter


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def _quiet(**kw) -> Tachometer:
    return Tachometer(noise_rms=0.0, **kw)


# ------------------------------------------------------------------- tachometer
def test_resolution_is_full_scale_over_codes():
    tach = Tachometer()
    assert tach.resolution == pytest.approx(4500 * RPM / 1023)
    assert Tachometer(bidirectional=True).resolution == pytest.approx(2 * tach.resolution)
    assert Tachometer(bits=12).resolution == pytest.approx(4500 * RPM / 4095)


@pytest.mark.parametrize("rpm", [0.0, 37.0, 1000.0, 1800.0, 2345.6, 4499.0])
@pytest.mark.parametrize("bidirectional", [False, True])
def test_constant_speed_reads_back_within_one_step(rpm, bidirectional):
    tach = _quiet(bidirectional=bidirectional)
    reading = tach.measure(T, np.full(T.size, rpm * RPM), rng=_rng())
    assert np.all(np.abs(reading - rpm * RPM) <= tach.resolution), "filter settled at start"
    assert np.ptp(reading) == 0.0, "no noise, constant speed: one code"


@pytest.mark.parametrize("bidirectional", [False, True])
def test_readings_sit_on_the_adc_grid(bidirectional):
    tach = Tachometer(bidirectional=bidirectional)  # with noise
    low = -4000 if bidirectional else 0
    omega = np.linspace(low, 4000, T.size) * RPM
    reading = tach.measure(T, omega, rng=_rng(3))
    offset = tach.full_scale_rpm * RPM if bidirectional else 0.0  # code 0 is -full scale
    codes = (reading + offset) / tach.resolution
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-9)
    assert np.unique(np.round(codes)).size > 100, "a ramp goes through many codes"


@pytest.mark.parametrize("bidirectional", [False, True])
def test_speed_beyond_full_scale_clips(bidirectional):
    tach = Tachometer(bidirectional=bidirectional)
    fs = tach.full_scale_rpm * RPM
    reading = tach.measure(T, np.full(T.size, 2 * fs), rng=_rng(1))
    np.testing.assert_array_equal(reading, fs)
    if bidirectional:
        reading = tach.measure(T, np.full(T.size, -2 * fs), rng=_rng(1))
        np.testing.assert_array_equal(reading, -fs)


def test_reverse_speed_reads_zero_on_the_papers_circuit():
    omega = np.full(T.size, -1500 * RPM)
    forward_only = _quiet(bidirectional=False).measure(T, omega, rng=_rng())
    np.testing.assert_array_equal(forward_only, 0.0)
    both = _quiet(bidirectional=True)
    reading = both.measure(T, omega, rng=_rng())
    assert np.all(reading < 0)
    np.testing.assert_allclose(reading, -1500 * RPM, atol=both.resolution)


def test_rc_filter_lags_a_step_by_its_time_constant():
    tau = 2.05e-3  # not a whole number of samples, so the crossing is not a tie
    tach = _quiet(rc_time_constant=tau, bits=16)
    k0, w = 500, 2000 * RPM
    omega = np.where(np.arange(T.size) >= k0, w, 0.0)
    reading = tach.measure(T, omega, rng=_rng())
    assert np.all(reading[:k0] == 0.0)
    assert reading[k0] < 0.1 * w, "a filtered step does not jump"
    crossing = np.flatnonzero(reading >= (1 - math.exp(-1)) * w)[0]
    assert abs((crossing - k0) * DT - tau) <= DT, "63 % at one time constant, within a sample"
    k3 = k0 + int(round(3 * tau / DT))
    assert reading[k3] == pytest.approx((1 - math.exp(-3)) * w, abs=w * DT / tau)
    assert reading[-1] == pytest.approx(w, abs=tach.resolution)
    assert np.all(np.diff(reading) >= 0), "first-order: no overshoot"


def test_no_filter_follows_a_step_at_once():
    tach = _quiet(rc_time_constant=0.0)
    omega = np.where(np.arange(T.size) >= 500, 2000 * RPM, 0.0)
    reading = tach.measure(T, omega, rng=_rng())
    np.testing.assert_allclose(reading, omega, atol=tach.resolution)


def test_noise_is_seeded_and_has_the_stated_size():
    tach = Tachometer(noise_rms=0.02, bits=16, rc_time_constant=0.0)
    omega = np.full(T.size, 2000 * RPM)
    a = tach.measure(T, omega, rng=_rng(7))
    b = tach.measure(T, omega, rng=_rng(7))
    c = tach.measure(T, omega, rng=_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    volts_to_speed = tach.full_scale_rpm * RPM / tach.v_ref
    sigma = 0.02 * volts_to_speed
    assert np.mean(a) == pytest.approx(2000 * RPM, abs=4 * sigma / math.sqrt(a.size))
    assert np.std(a) == pytest.approx(sigma, rel=0.1)


@pytest.mark.parametrize("kw, name", [
    ({"volts_per_krpm": 0.0}, "volts_per_krpm"), ({"full_scale_rpm": -1.0}, "full_scale_rpm"),
    ({"v_ref": 0.0}, "v_ref"), ({"rc_time_constant": -1e-3}, "rc_time_constant"),
    ({"noise_rms": -0.1}, "noise_rms"), ({"noise_rms": float("nan")}, "noise_rms"),
    ({"bits": 0}, "bits"), ({"bits": 10.5}, "bits"),
])
def test_tachometer_bad_parameters(kw, name):
    with pytest.raises(ValueError, match=name):
        Tachometer(**kw)


def test_measure_checks_its_arguments():
    tach = Tachometer()
    with pytest.raises(ValueError, match="omega"):
        tach.measure(T, np.zeros(T.size - 1), rng=_rng())
    with pytest.raises(ValueError, match="uniform"):
        tach.measure(np.array([0.0, 1e-3, 3e-3]), np.zeros(3), rng=_rng())
    with pytest.raises(TypeError):
        tach.measure(T, np.zeros(T.size))  # the generator is required, never implicit


# ---------------------------------------------------------------------- encoder
def test_encoder_counts_of_known_angles():
    enc = Encoder(400)
    step = 2 * math.pi / 400
    theta = np.array([0.0, 0.4 * step, step, 2.5 * step, math.pi, 2 * math.pi, 10 * math.pi,
                      -0.5 * step, -step, -2 * math.pi])
    np.testing.assert_array_equal(enc.counts(theta), [0, 0, 1, 2, 200, 400, 2000, -1, -1, -400])
    assert enc.counts(theta).dtype == np.int64


def test_encoder_angle_is_the_inverse_within_one_count():
    enc = Encoder(100)
    theta = np.random.default_rng(5).uniform(-50, 50, 1000)
    back = enc.angle(enc.counts(theta))
    step = 2 * math.pi / 100
    assert np.all(back <= theta + 1e-9) and np.all(theta - back < step)
    counts = np.arange(-300, 300)
    np.testing.assert_array_equal(enc.counts(enc.angle(counts)), counts)


def test_encoder_speed_of_a_constant_rotation():
    enc = Encoder(400)
    dt, omega = 1e-3, 150.0
    t = np.arange(500) * dt
    speed = enc.speed(enc.counts(omega * t), dt)
    assert speed[0] == 0.0
    one_count = 2 * math.pi / 400 / dt
    assert np.all(np.abs(speed[1:] - omega) <= one_count)
    assert np.mean(speed[1:]) == pytest.approx(omega, abs=one_count / speed[1:].size)


@pytest.mark.parametrize("bad", [0, -4, 2.5])
def test_encoder_bad_counts_per_rev(bad):
    with pytest.raises(ValueError, match="counts_per_rev"):
        Encoder(bad)


def test_encoder_speed_bad_dt():
    with pytest.raises(ValueError, match="dt"):
        Encoder(100).speed(np.arange(5), 0.0)
