"""Tests of labkit.identify._arx (linear ARX by least squares), the records the identification
tests share (imported by tests/identify/test_*.py), and the package's exports."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.signal import lfilter

from labkit.data import Dataset
from labkit.identify import (
    ARXModel,
    arx,
    fpe,
    mse,
    tfest,
)
from labkit.sim import open_loop

UNITS = {"t": "s", "u": "V", "y": "rad/s"}
A_TRUE = np.array([1.0, -1.5, 0.7])     # poles 0.75 ± 0.37j
B_TRUE = np.array([0.5, 0.3])
EQ8 = ct.tf([1000.0], [1.0, 11.0, 1010.0])   # the data-driven paper's eq. 8 (V → rad/s)
EQ8_POLES = np.array([-5.5 + np.sqrt(1010 - 5.5 ** 2) * 1j, -5.5 - np.sqrt(1010 - 5.5 ** 2) * 1j])


def _data(t, u, y) -> Dataset:
    return Dataset(t=np.asarray(t, float), u=np.asarray(u, float), y=np.asarray(y, float),
                   units=UNITS)


def step_levels(seed: int, n: int, hold: int, amplitude: float = 1.0) -> np.ndarray:
    """Random ±amplitude levels, each held for ``hold`` samples (seeded)."""
    rng = np.random.default_rng(seed)
    return np.repeat(rng.choice([-amplitude, amplitude], -(-n // hold)), hold)[:n]


def _arx_data(seed: int, n: int = 1000, noise: float = 0.0, nk: int = 1,
              a=A_TRUE, b=B_TRUE) -> Dataset:
    """Data of A(q)y = B(q)u + e with white e of std ``noise`` (seeded)."""
    rng = np.random.default_rng(seed)
    u = step_levels(seed + 100, n, 3)
    e = noise * rng.standard_normal(n)
    y = lfilter(np.r_[np.zeros(nk), b], a, u) + lfilter([1.0], a, e)
    return _data(np.arange(n) * 0.01, u, y)


def _eq8_data(seed: int, noise: float = 0.02) -> Dataset:
    """Eq. 8 plant under ±1 V levels held 0.2 s, 10 s at 0.01 s, output noise (seeded)."""
    t = np.arange(1000) * 0.01
    u = step_levels(seed, t.size, 20)
    y = open_loop(EQ8, t, u).y
    rng = np.random.default_rng(seed + 1)
    return _data(t, u, y + noise * np.std(y) * rng.standard_normal(t.size))


# ----------------------------------------------------------------------------- ARX
@pytest.mark.parametrize("a, b, nk", [(A_TRUE, B_TRUE, 1),
                                      ([1.0, -0.9], [0.2, -0.1, 0.4], 2),
                                      ([1.0, -2.2, 1.77, -0.49], [1.0], 0)])
def test_arx_recovers_noise_free_coefficients_exactly(a, b, nk):
    data = _arx_data(1, n=400, nk=nk, a=np.asarray(a), b=np.asarray(b))
    model = arx(data, na=len(a) - 1, nb=len(b), nk=nk)
    np.testing.assert_allclose(model.a, a, atol=1e-9)
    np.testing.assert_allclose(model.b, b, atol=1e-9)
    assert model.n_params == len(a) - 1 + len(b)
    assert model.max_lag == max(len(a) - 1, nk + len(b) - 1)
    # Noise-free: simulate and predict reproduce the data.
    np.testing.assert_allclose(model.simulate(data), data.y, atol=1e-8)


def test_arx_noisy_estimate_within_tolerance():
    # White equation error: ARX is consistent; with N = 3000 and σ = 0.1 each
    # coefficient's standard error is below 0.005, so 0.02 is 4 standard errors.
    data = _arx_data(7, n=3000, noise=0.1)
    model = arx(data, 2, 2, 1)
    np.testing.assert_allclose(model.a, A_TRUE, atol=0.02)
    np.testing.assert_allclose(model.b, B_TRUE, atol=0.02)
    assert model.residuals.size == 3000 - model.max_lag
    assert np.std(model.residuals) == pytest.approx(0.1, rel=0.05)
    assert model.fpe == pytest.approx(fpe(model.residuals, 4))
    assert model.fpe > model.mse


def test_arx_tf_and_text():
    data = _arx_data(2, n=300)
    model = arx(data, 2, 2, 1)
    g = model.tf()
    assert isinstance(g, ct.TransferFunction) and g.dt == pytest.approx(0.01)
    np.testing.assert_allclose(np.sort_complex(g.poles()), np.sort_complex(np.roots(A_TRUE)),
                               atol=1e-8)
    # From rest the discrete transfer function reproduces the data (which started at rest).
    y_tf = ct.forced_response(g, data.t, data.u).outputs
    np.testing.assert_allclose(y_tf, data.y, atol=1e-8)
    text = str(model)
    assert "y(k) = 1.5 y(k-1) - 0.7 y(k-2) + 0.5 u(k-1) + 0.3 u(k-2) + e(k)" in text
    assert "Ts = 0.01 s" in text


def _k_step_by_loop(model: ARXModel, u, y, steps):
    """ŷ(k | k − steps) by an explicit loop (reference for the vectorised predictor)."""
    n0, out = model.max_lag, y.copy()
    for k in range(n0, y.size):
        start = max(k - steps, n0 - 1)
        z = list(y[:start + 1])
        for j in range(start + 1, k + 1):
            z.append(-sum(model.a[i] * z[j - i] for i in range(1, model.na + 1)) +
                     sum(model.b[m] * u[j - model.nk - m] for m in range(model.nb)))
        out[k] = z[k]
    return out


def test_arx_k_step_prediction():
    data = _arx_data(3, n=300, noise=0.2)
    model = arx(data, 2, 2, 1)
    u, y = data.u, data.y
    a, b = model.a, model.b
    one = np.r_[y[:2], -a[1] * y[1:-1] - a[2] * y[:-2] + b[0] * u[1:-1] + b[1] * u[:-2]]
    np.testing.assert_allclose(model.predict(data, 1), one, atol=1e-12)
    for steps in (2, 5, 40):
        np.testing.assert_allclose(model.predict(data, steps),
                                   _k_step_by_loop(model, u, y, steps), atol=1e-9)
    free = model.simulate(data)
    np.testing.assert_allclose(free[:2], y[:2])                  # initial conditions copied
    np.testing.assert_allclose(model.predict(data, len(data)), free, atol=1e-12)
    np.testing.assert_allclose(model.predict(data, len(data) - model.max_lag), free,
                               atol=1e-9)
    # Further ahead is worse (noisy data): one-step < two-step < free run (in theory
    # σ², 3.25σ² and ≈ 8σ² for this A).
    errors = [mse(y[2:], p[2:]) for p in (model.predict(data, 1), model.predict(data, 2),
                                          free)]
    assert errors[0] < errors[1] < errors[2]


def test_arx_bad_inputs():
    data = _arx_data(4, n=50)
    with pytest.raises(ValueError, match="na must be >= 0"):
        arx(data, -1, 2)
    with pytest.raises(ValueError, match="nk must be >= 0"):
        arx(data, 2, 2, nk=-1)
    with pytest.raises(ValueError, match="nb must be an integer"):
        arx(data, 2, 1.5)
    with pytest.raises(ValueError, match="both 0"):
        arx(data, 0, 0)
    with pytest.raises(ValueError, match="too few for na=20, nb=20"):
        arx(data, 20, 20)
    bad = _arx_data(4, n=50)
    bad.y[7] = np.nan
    with pytest.raises(ValueError,
                       match=r"data\.y has 1 missing sample \(NaN, row 7:.*fill_missing"):
        arx(bad, 2, 2)
    with pytest.raises(ValueError, match="steps must be >= 1"):
        arx(data, 2, 2).predict(data, 0)
    with pytest.raises(ValueError, match="must be a labkit Dataset"):
        arx((data.t, data.y), 2, 2)


# -------------------------------------------------------------------------- package
def test_package_exports():
    import labkit.identify as identify

    for name in ("fit_percent", "mse", "fpe", "Model", "arx", "ARXModel", "tfest", "TFModel",
                 "fit_fopdt", "fit_second_order", "StepModel", "gauss_newton",
                 "residual_test", "narx", "NARXModel"):
        assert hasattr(identify, name), name
    assert identify.arx is arx and identify.tfest is tfest
