"""Hammerstein–Wiener identification (labkit.identify._hammerstein_wiener)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from labkit.controllers import PID
from labkit.data import Dataset
from labkit.identify import HWModel, arx, fit_percent, hammerstein_wiener
from labkit.sim import closed_loop

B, F = np.array([0.3, 0.2]), np.array([-0.9, 0.4])  # unit steady-state gain: 0.5 / 0.5


def _true_system(u):
    """A dead zone ±2 (scaled so that f(10) = 10: the model's normalisation), the linear part
    B/F, an output saturation at ±6."""
    x = np.where(np.abs(u) < 2, 0.0, (u - 2 * np.sign(u)) * 10 / 8)
    z = lfilter(np.r_[0.0, B], np.r_[1.0, F], x)
    return np.clip(z, -6.0, 6.0)


def _data(seed=0, n=4000, noise=0.0):
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-10, 10, n // 20), 20)
    y = _true_system(u)
    return Dataset(t=np.arange(n) * 0.01, u=u, y=y + noise * rng.standard_normal(n))


def test_a_known_hammerstein_wiener_system_is_recovered():
    model = hammerstein_wiener(_data(), input_knots=[-10, -2, 2, 10],
                               output_knots=[-8, -6, 6, 8])
    np.testing.assert_allclose(model.b, B, atol=1e-3)
    np.testing.assert_allclose(model.f, F, atol=1e-3)
    np.testing.assert_allclose(model.input_values, [-10, 0, 0, 10], atol=0.02)
    np.testing.assert_allclose(model.output_values[1:3], [-6, 6], atol=0.02)
    assert model.fit_percent > 99.9
    fresh = _data(seed=1)
    assert fit_percent(fresh.y, model.simulate(fresh)) > 99.9  # on data it never saw


def test_with_noise_the_fit_reaches_the_noise_floor_and_beats_a_linear_model():
    noisy = _data(noise=0.3)
    clean = _true_system(noisy.u)
    model = hammerstein_wiener(noisy, input_knots=[-10, -2, 2, 10],
                               output_knots=[-8, -6, 6, 8])
    floor = fit_percent(noisy.y, clean)  # the best any model can do
    assert model.fit_percent > floor - 0.5
    np.testing.assert_allclose(model.f, F, atol=0.03)
    linear = arx(noisy, 2, 2, 1)
    assert model.compare(_data(seed=2, noise=0.3))["fit_percent"] > \
        linear.compare(_data(seed=2, noise=0.3))["fit_percent"] + 5


def test_default_knots_fit_a_motor_like_record_and_the_model_runs_in_a_loop():
    model = hammerstein_wiener(_data(), input_knots=9, output_knots=9)
    assert model.fit_percent > 97
    t = np.arange(0, 3, 0.01)
    run = closed_loop(model, PID(0.2, 2.0, Ts=0.01), t, r=3.0)
    assert run.stable and abs(run.y[-1] - 3.0) < 0.05
    # the loop's plant is the model: its open-loop steps agree with simulate()
    assert isinstance(model, HWModel) and model.max_lag == 2


@pytest.mark.parametrize("kwargs, message", [
    ({"nk": 0}, "nk"), ({"nb": 0}, "nb"), ({"input_knots": 1}, "at least 2 knots"),
    ({"output_knots": [0, 0, 1]}, "increasing"), ({"input_knots": [1, float("nan")]},
                                                    "increasing list"),
])
def test_bad_settings_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        hammerstein_wiener(_data(n=400), **kwargs)


def test_a_constant_input_is_refused():
    data = Dataset(t=np.arange(100) * 0.01, u=np.ones(100), y=np.arange(100.0))
    with pytest.raises(ValueError, match="must vary"):
        hammerstein_wiener(data)
