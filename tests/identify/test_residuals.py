"""Tests of labkit.identify._residuals: whiteness (Ljung–Box) and input independence of a
model's one-step residuals, on fitted models and on residuals made to order."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy.signal import lfilter

from labkit.identify import arx, residual_test, tfest
from tests.identify.test_arx import _arx_data, _data, _eq8_data


def test_residual_test_passes_true_model_and_fails_too_low_order():
    data = _arx_data(5, n=1500, noise=0.1)
    est, val = data.split(0.6)
    good = residual_test(arx(est, 2, 2, 1), val)
    assert good.passed and good.white and good.independent
    n = len(val) - 2
    assert good.bound == pytest.approx(2.58 / np.sqrt(n))
    assert good.autocorr[0] == pytest.approx(1.0)
    assert good.lags.size == 26 and good.cross_lags.size == 51
    low = residual_test(arx(est, 1, 1, 1), val)
    assert not low.white and not low.independent and not low.passed
    assert low.acf_outside.sum() > 5
    fig = low.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    assert "FAILED" in str(low) and "PASSED" in str(good)


def test_residual_test_on_output_error_model():
    est, val = _eq8_data(seed=31), _eq8_data(seed=32)
    result = residual_test(tfest(est, 2), val, lags=20)
    assert result.passed
    assert not residual_test(tfest(est, 1), val, lags=20).passed


def test_residual_test_bad_inputs():
    data = _arx_data(6, n=200, noise=0.1)
    model = arx(data, 2, 2)
    with pytest.raises(ValueError, match="lags must be >= 1"):
        residual_test(model, data, lags=0)
    with pytest.raises(ValueError, match="too few for lags=60"):
        residual_test(model, data, lags=60)
    with pytest.raises(ValueError, match="data.u is constant"):
        residual_test(model, _data(data.t, np.ones(len(data)), data.y))


class _Leaves:
    """A model whose one-step residuals are exactly ``e`` (predict returns y − e)."""

    max_lag = 0

    def __init__(self, e):
        self.e = np.asarray(e, float)

    def predict(self, data, steps=1):
        return data.y - self.e


N = 2000
RNG = np.random.default_rng(2028)
U = RNG.standard_normal(N)                      # a white input
W = RNG.standard_normal(N)                      # white noise, unrelated to it
DATA = _data(np.arange(N) * 0.01, U, np.zeros(N))


def test_white_residuals_unrelated_to_the_input_pass_both_tests():
    result = residual_test(_Leaves(W), DATA)
    assert result.white and result.independent and result.passed
    assert result.n == N and result.autocorr[0] == pytest.approx(1.0)
    assert np.all(np.abs(result.autocorr[1:]) < 4 / np.sqrt(N))


def test_residuals_that_echo_the_input_three_samples_late_fail_independence_at_lag_3():
    """e(k) = u(k − 3) + w: still white (u is), but the input leads by 3 samples, so the
    cross-correlation peaks at τ = +3 (``cross_lags`` > 0: the input leads)."""
    result = residual_test(_Leaves(np.r_[np.zeros(3), U[:-3]] + 0.5 * W), DATA, lags=10)
    assert result.white and not result.independent and not result.passed
    peak = result.cross_lags[np.argmax(np.abs(result.crosscorr))]
    assert peak == 3
    assert result.crosscorr[result.cross_lags == 3][0] == pytest.approx(1 / np.sqrt(1.25),
                                                                       abs=0.05)
    assert result.ccf_outside[result.cross_lags == 3][0]
    assert "correlated with u" in str(result)


def test_coloured_residuals_fail_whiteness_at_their_autocorrelation():
    """AR(1) residuals (a missing noise model): r_ee(τ) = 0.8^τ. (The independence test
    assumes white residuals, so its verdict on these is not checked.)"""
    coloured = lfilter([1.0], [1.0, -0.8], W)
    result = residual_test(_Leaves(coloured), DATA, lags=5)
    assert not result.white and not result.passed and result.p_white < 1e-6
    np.testing.assert_allclose(result.autocorr, 0.8 ** np.arange(6), atol=0.05)
    assert result.acf_outside.all() and "NOT white" in str(result)


def test_a_perfect_model_passes_without_dividing_by_zero_and_nan_predictions_are_refused():
    with np.errstate(all="raise"):
        perfect = residual_test(_Leaves(np.zeros(N)), DATA)
    assert perfect.passed and perfect.q_white == 0.0 and perfect.s_independent == 0.0
    broken = np.zeros(N)
    broken[100] = np.nan
    with pytest.raises(ValueError, match="the model's predictions on data are not finite"):
        residual_test(_Leaves(broken), DATA)
    with pytest.raises(ValueError, match="lags must be an integer, got 2.0"):
        residual_test(_Leaves(W), DATA, lags=2.0)
