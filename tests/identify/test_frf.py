"""Tests of labkit.identify._frf: the Welch H1 estimate, its coherence and standard errors,
and the transfer function fitted to it — on the board's shipped sine sweep against the
board's model, and on records made to order against the plant that made them."""

from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np
import pytest
from scipy.signal import lfilter

import labkit.sources
from labkit.data import Dataset
from labkit.identify import (
    FrequencyResponseEstimate,
    estimate_frequency_response,
    fit_frequency_response,
)
from labkit.identify._tfest import zoh_filter
from labkit.rig.virtual import VirtualRig

#: The stated band: where γ² ≥ 0.9 the estimate is within this of the board's linear model.
BAND_DB, BAND_DEG = 1.0, 5.0
#: A continuous two-pole fit with a 1.5 ms delay stands for the sampled chain (hold, RC filter
#: one tick behind): within this of the estimate.
FIT_DB, FIT_DEG = 1.0, 8.0


@pytest.fixture(scope="module")
def shipped():
    return labkit.sources.source("recorded").sine_sweep()


def test_the_estimate_matches_the_boards_model_within_the_stated_band(shipped):
    est = estimate_frequency_response(shipped)
    trusted = est.trusted(0.9)
    f = est.omega[trusted] / (2 * math.pi)
    assert f.min() < 2.0 and f.max() > 80.0          # trusted over most of 1 … 100 Hz
    assert trusted.mean() > 0.9
    db, deg = est.compare(VirtualRig().linear_model(), 0.9)
    assert db < BAND_DB and deg < BAND_DEG
    # and it can fail: the motor alone (no tachometer filter, no hold) is far outside it
    db_motor, deg_motor = est.compare(VirtualRig().motor.linear().speed_tf(), 0.9)
    assert deg_motor > 5 * BAND_DEG


def test_the_magnitude_stays_within_its_own_standard_errors_of_the_boards_model(shipped):
    """The notebook's noise-aware band: every trusted frequency within 3 standard errors
    (Bendat–Piersol, from the coherence); the motor alone is several outside."""
    est = estimate_frequency_response(shipped)
    assert est.magnitude_deviation(VirtualRig().linear_model(), 0.9) < 3.0
    assert est.magnitude_deviation(VirtualRig().motor.linear().speed_tf(), 0.9) > 5.0
    # ε = √(1 − γ²)/(|γ|√(2n)): 0.2357 at γ² = 0.9 and one average, 0 at 1, ∝ 1/√n
    unit = dataclasses.replace(est, coherence=np.array([0.9, 1.0, 0.0]),
                               omega=est.omega[:3], response=est.response[:3])
    eps = unit.standard_error()
    assert eps[0] == pytest.approx(math.sqrt(0.1 / 1.8)) and 0 < eps[1] < 1e-6
    assert eps[2] == np.inf
    assert unit.standard_error(averages=4)[0] == pytest.approx(eps[0] / 2)
    # a noise-free record (γ² = 1) allows only rounding: the model itself passes, a
    # measurement a tenth of a dB off is thousands of standard errors away
    board = VirtualRig().linear_model()
    exact = dataclasses.replace(est, coherence=np.ones_like(est.coherence),
                                response=board(np.exp(1j * est.omega * board.dt)))
    assert exact.magnitude_deviation(board) < 1e-3
    assert dataclasses.replace(exact, response=exact.response * 10 ** (0.1 / 20)
                               ).magnitude_deviation(board) > 1e3
    # the phase: its largest error is compare()'s, its standard error the same ε in degrees
    error, se = est.phase_errors(VirtualRig().linear_model(), 0.9)
    assert error.max() == pytest.approx(est.compare(VirtualRig().linear_model(), 0.9)[1])
    np.testing.assert_allclose(se, np.degrees(est.standard_error()[est.trusted(0.9)]))
    assert np.all(error < 3 * se)                                     # notebook 01a's band
    motor_error, motor_se = est.phase_errors(VirtualRig().motor.linear().speed_tf(), 0.9)
    assert not np.all(motor_error < 3 * motor_se)                     # and it can fail


def test_a_sweeps_band_leaves_out_the_bin_at_f0_whose_neighbour_below_is_not_excited(shipped):
    """The Hann window mixes each bin with the ones beside it: at f0 the one below has no
    excitation, which biases its phase by several standard errors; f0 + one bin is clean."""
    board = VirtualRig().linear_model()
    est = estimate_frequency_response(shipped)
    f = est.omega / (2 * math.pi)
    assert f.min() == pytest.approx(1.5) and f.max() <= 100.0     # f0 = 1 Hz, 2 s segments
    error, se = est.phase_errors(board, 0.9)
    assert np.max(error / se) < 1.0
    with_f0 = estimate_frequency_response(shipped, band=(1.0, 100.0))
    error, se = with_f0.phase_errors(board, 0.9)
    assert with_f0.omega[0] / (2 * math.pi) == pytest.approx(1.0) and error[0] / se[0] > 3.0
    assert estimate_frequency_response(shipped, segment=4.0).omega[0] / (2 * math.pi) \
        == pytest.approx(1.25)
    with pytest.raises(ValueError, match="magnitude_deviation: no frequency has coherence"):
        dataclasses.replace(est, coherence=np.zeros_like(est.coherence)).magnitude_deviation(
            VirtualRig().linear_model())


def test_the_fitted_transfer_function_finds_the_physical_poles(shipped):
    est = estimate_frequency_response(shipped)
    fit = fit_frequency_response(est, poles=2, delay=1.5e-3)
    poles = np.sort(-ct.poles(fit).real)
    motor = VirtualRig().motor.linear()
    mechanical = np.min(-ct.poles(motor.speed_tf()).real)          # ≈ 47 rad/s
    assert poles[0] == pytest.approx(mechanical, rel=0.05)
    assert poles[1] == pytest.approx(1 / 2e-3, rel=0.10)            # the 2 ms RC filter
    assert ct.dcgain(fit) == pytest.approx(ct.dcgain(motor.speed_tf()), rel=0.02)
    delayed = fit * ct.tf(*ct.pade(1.5e-3, 5))
    db, deg = est.compare(delayed, 0.9)
    assert db < FIT_DB and deg < FIT_DEG


def test_estimate_and_fit_refuse_what_they_cannot_use(shipped):
    flat = Dataset(shipped.t, np.full_like(shipped.u, 6.0), shipped.y)
    with pytest.raises(ValueError, match="constant"):
        estimate_frequency_response(flat)
    with pytest.raises(ValueError, match="too short"):
        estimate_frequency_response(shipped.window(0.0, 2.0), segment=2.0)
    y = shipped.y.copy()
    y[5000] = np.nan
    with pytest.raises(ValueError, match="missing samples"):
        estimate_frequency_response(Dataset(shipped.t, shipped.u, y))
    with pytest.raises(ValueError, match="Dataset"):
        estimate_frequency_response((shipped.t, shipped.u, shipped.y))
    est = estimate_frequency_response(shipped)
    with pytest.raises(ValueError, match="zeros ≤ poles"):
        fit_frequency_response(est, poles=1, zeros=2)
    with pytest.raises(ValueError, match="fewer than"):
        fit_frequency_response(est, poles=2, min_coherence=1.01)


# ------------------------------------------------------------------ records made to order
TS = 0.01
FIRST = ct.tf([50.0], [1.0, 10.0])                       # 50/(s + 10), V → rad/s
FIRST_Z = ct.sample_system(FIRST, TS, "zoh")            # what the samples see


def _white_input_record(noise: float) -> Dataset:
    """60 s of FIRST under a white input (seeded), ``noise`` × the output's std added."""
    t = np.arange(6000) * TS
    u = np.random.default_rng(5).standard_normal(t.size)
    b, a = zoh_filter(FIRST.num[0][0], FIRST.den[0][0], TS)
    y = lfilter(b, a, u)
    y = y + noise * np.std(y) * np.random.default_rng(6).standard_normal(t.size)
    return Dataset(t, u, y, units={"t": "s", "u": "V", "y": "rad/s"})


def test_a_noise_free_record_is_coherent_and_its_estimate_is_the_plant():
    est = estimate_frequency_response(_white_input_record(0.0), band=(1.0, 50.0))
    f = est.omega / (2 * math.pi)
    assert f[0] == pytest.approx(1.0) and f[-1] == pytest.approx(50.0)   # 0.5 Hz bins
    np.testing.assert_allclose(np.diff(est.omega), 2 * math.pi / est.segment)
    assert est.segment == pytest.approx(2.0) and est.coherence.min() > 0.95
    db, deg = est.compare(FIRST_Z, 0.0)
    assert db < BAND_DB and deg < BAND_DEG
    db_wrong, _ = est.compare(2 * FIRST_Z, 0.0)                          # and it can fail
    assert db_wrong == pytest.approx(20 * math.log10(2), abs=BAND_DB)


def test_output_noise_lowers_the_coherence_where_the_plant_is_small_and_biases_nothing():
    est = estimate_frequency_response(_white_input_record(0.1), band=(1.0, 50.0))
    assert est.coherence[0] > 0.95 and est.coherence[-1] < 0.8          # |G| falls with f
    assert est.magnitude_deviation(FIRST_Z, 0.9) < 3.0                  # H1: unbiased
    error, se = est.phase_errors(FIRST_Z, 0.9)
    assert np.all(error < 3 * se)
    assert est.magnitude_deviation(1.5 * FIRST_Z, 0.9) > 5.0


def test_magnitude_and_phase_are_the_bode_conventions():
    est = FrequencyResponseEstimate(omega=np.array([1.0, 2.0, 3.0]),
                                    response=np.array([10j, -10.0, -10j]),
                                    coherence=np.array([1.0, 0.5, 0.0]), segment=2.0)
    np.testing.assert_allclose(est.magnitude_db, [20.0, 20.0, 20.0])
    np.testing.assert_allclose(est.phase_deg, [90.0, 180.0, 270.0])     # unwrapped, not −90
    assert est.trusted(0.5).tolist() == [True, True, False]
    with pytest.raises(ValueError, match=r"compare: no frequency has coherence ≥ 1.1 \(the "
                                         r"highest is 1.00\)"):
        est.compare(FIRST, 1.1)


@pytest.mark.parametrize("g, poles, zeros, delay", [
    (ct.tf([1000.0], [1.0, 11.0, 1010.0]), 2, 0, 0.0),                 # eq. 8, lightly damped
    (ct.tf([50.0, 1000.0], [1.0, 105.0, 500.0]), 2, 1, 0.004),         # a zero and a delay
])
def test_fit_of_an_exact_response_gives_the_transfer_function_back(g, poles, zeros, delay):
    w = np.logspace(0, 3, 60)
    exact = FrequencyResponseEstimate(omega=w, response=g(1j * w) * np.exp(-1j * w * delay),
                                      coherence=np.ones(w.size), segment=2.0)
    fit = fit_frequency_response(exact, poles, zeros, delay=delay)
    np.testing.assert_allclose(fit.den[0][0], g.den[0][0], rtol=1e-6)
    np.testing.assert_allclose(fit.num[0][0], g.num[0][0], rtol=1e-6)
    assert fit.isctime()


@pytest.mark.parametrize("poles, zeros", [(0, 0), (1.5, 0), (2, -1), (2, 0.5)])
def test_fit_names_orders_that_make_no_sense(poles, zeros):
    w = np.logspace(0, 2, 10)
    est = FrequencyResponseEstimate(omega=w, response=FIRST(1j * w), coherence=np.ones(10),
                                    segment=2.0)
    with pytest.raises(ValueError, match=rf"need whole orders 0 ≤ zeros ≤ poles, poles ≥ 1; "
                                         rf"got poles={poles!r}, zeros={zeros!r}"):
        fit_frequency_response(est, poles, zeros)
