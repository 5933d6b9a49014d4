"""Tests of the linear part of labkit.identify: ARX, tfest, step fits, Gauss–Newton, residuals."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy.optimize import least_squares
from scipy.signal import lfilter

from labkit.data import Dataset
from labkit.identify import (
    ARXModel,
    StepModel,
    TFModel,
    arx,
    fit_fopdt,
    fit_percent,
    fit_second_order,
    fit_second_order_gn,
    fpe,
    gauss_newton,
    mse,
    residual_test,
    tfest,
)
from labkit.identify._gauss_newton import _second_order_start, second_order_residual
from labkit.identify._tfest import zoh_filter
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


# ------------------------------------------------------------------ quality measures
def test_fit_percent_on_hand_examples():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    assert fit_percent(y, y) == 100.0
    assert fit_percent(y, np.full(4, y.mean())) == pytest.approx(0.0, abs=1e-12)
    # ‖y − ŷ‖ = 1, ‖y − mean‖ = √5.
    assert fit_percent(y, [1.0, 2.0, 3.0, 5.0]) == pytest.approx(100 * (1 - 1 / np.sqrt(5)))
    assert fit_percent(y, 3 * y - 2 * y.mean()) == pytest.approx(-100.0)  # worse than the mean


def test_mse_and_fpe_formulas():
    assert mse([1.0, 2.0, 3.0], [1.0, 2.0, 5.0]) == pytest.approx(4 / 3)
    e = np.array([1.0, -1.0, 2.0, -2.0])          # V = 2.5, N = 4, d = 1
    assert fpe(e, 1) == pytest.approx(2.5 * (1 + 1 / 4) / (1 - 1 / 4))
    with pytest.raises(ValueError, match="more samples"):
        fpe(e, 4)
    with pytest.raises(ValueError, match="constant"):
        fit_percent([2.0, 2.0], [1.0, 2.0])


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


# --------------------------------------------------------------------------- tfest
def test_tfest_recovers_eq8_from_noisy_data():
    data = _eq8_data(seed=11)
    model = tfest(data, poles=2, zeros=0)
    poles = model.poles()
    poles = poles[np.argsort(poles.imag)]
    err = np.abs(poles - EQ8_POLES[::-1]) / np.abs(EQ8_POLES)
    assert np.all(err < 0.05), f"pole errors {err}"
    assert model.dcgain() == pytest.approx(1000 / 1010, rel=0.05)
    g = model.tf()
    assert isinstance(g, ct.TransferFunction) and g.isctime()
    assert g.den[0][0][0] == pytest.approx(1.0)                     # monic
    assert model.n_params == 3
    # Noise is 2 % of the output's spread, so the best possible fit is about 98 %.
    assert 96.0 < model.fit_percent < 99.0
    # On fresh validation data (another input realisation) the model still fits.
    val = _eq8_data(seed=12)
    assert model.compare(val)["fit_percent"] > 96.0
    np.testing.assert_array_equal(model.predict(val, 5), model.simulate(val))


def test_tfest_with_zero_and_estimated_initial_state():
    data = _eq8_data(seed=13)
    model = tfest(data[300:], poles=2, zeros=1, initial="estimate")   # starts mid-motion
    poles = np.sort_complex(model.poles())
    np.testing.assert_allclose(poles, np.sort_complex(EQ8_POLES), rtol=0.05)
    assert model.fit_percent > 96.0
    with_x0 = model.simulate(data[300:], initial="estimate")
    at_rest = model.simulate(data[300:])
    assert fit_percent(data[300:].y, with_x0) > fit_percent(data[300:].y, at_rest)


def test_zoh_filter_is_exact_for_fractional_delays():
    # Reference: the same held input on a 10× finer grid, delayed by a whole number of
    # fine samples, simulated by labkit.sim.open_loop and sampled back.
    rng = np.random.default_rng(5)
    ts, fine = 0.01, 10
    u = np.repeat(rng.choice([-1.0, 1.0], 30), 10)
    t_fine = np.arange(u.size * fine) * ts / fine
    for delay_fine in (0, 20, 37):
        u_fine = np.r_[np.zeros(delay_fine), np.repeat(u, fine)][:t_fine.size]
        ref = open_loop(EQ8, t_fine, u_fine).y[::fine]
        b, a = zoh_filter([1000.0], [1.0, 11.0, 1010.0], ts, delay=delay_fine * ts / fine)
        np.testing.assert_allclose(lfilter(b, a, u), ref, atol=1e-9)


def test_tfest_with_known_delay():
    rng = np.random.default_rng(21)
    t = np.arange(1000) * 0.01
    u = step_levels(21, t.size, 20)
    b, a = zoh_filter([1000.0], [1.0, 11.0, 1010.0], 0.01, delay=0.037)
    y = lfilter(b, a, u)
    data = _data(t, u, y + 0.02 * np.std(y) * rng.standard_normal(t.size))
    model = tfest(data, 2, delay=0.037)
    np.testing.assert_allclose(np.sort_complex(model.poles()), np.sort_complex(EQ8_POLES),
                               rtol=0.05)
    assert model.delay == 0.037
    # The delay is in tf() as a Padé approximation, or left out with pade_order=0.
    assert len(model.tf().poles()) == 2 + 5
    assert len(model.tf(pade_order=0).poles()) == 2


def test_tfest_bad_inputs():
    data = _eq8_data(seed=1)
    with pytest.raises(ValueError, match="poles must be >= 1"):
        tfest(data, 0)
    with pytest.raises(ValueError, match="zeros must be >= 0"):
        tfest(data, 2, -1)
    with pytest.raises(ValueError, match=r"zeros \(3\) must not exceed poles \(2\)"):
        tfest(data, 2, 3)
    with pytest.raises(ValueError, match="delay must be finite and >= 0"):
        tfest(data, 2, delay=-0.1)
    with pytest.raises(ValueError, match="initial must be one of"):
        tfest(data, 2, initial="guess")
    with pytest.raises(ValueError, match="too few for poles=4"):
        tfest(data[:15], 4, 2)
    with pytest.raises(ValueError, match="zero throughout"):
        tfest(_data(data.t, np.zeros(len(data)), data.y), 2)
    bad = _eq8_data(seed=1)
    bad.u[3] = np.inf
    with pytest.raises(ValueError, match=r"data\.u\[3\] is inf"):
        tfest(bad, 2)


# ---------------------------------------------------------------------- step fits
def _fopdt_step(K=2.5, tau=0.4, L=0.137, u0=1.0, du=2.0, y0=0.3, t_step=0.5, n=300):
    t = np.arange(n) * 0.01
    u = np.where(t >= t_step - 1e-12, u0 + du, u0)
    x = t - t_step - L
    y = y0 + K * du * np.where(x > 0, 1 - np.exp(-np.maximum(x, 0) / tau), 0.0)
    return t, u, y


def test_fit_fopdt_noise_free_within_2_percent():
    t, u, y = _fopdt_step()
    model = fit_fopdt(_data(t, u, y))
    assert isinstance(model, StepModel) and model.kind == "fopdt"
    assert model.K == pytest.approx(2.5, rel=0.02)
    assert model.tau == pytest.approx(0.4, rel=0.02)
    assert model.L == pytest.approx(0.137, rel=0.02)
    assert (model.u0, model.du, model.t_step) == (1.0, 2.0, 0.5)
    # simulate() (exact ZOH with the delay) reproduces the record.
    np.testing.assert_allclose(model.simulate(_data(t, u, y)), y, atol=1e-6)
    g = model.tf()
    assert ct.dcgain(g) == pytest.approx(model.K)
    assert len(g.poles()) == 1 + 5                      # the dead time as a 5th-order Padé
    assert ct.dcgain(model.tf(pade_order=0)) == pytest.approx(model.K)


def test_fit_fopdt_noisy_and_from_t_y_pair():
    t, u, y = _fopdt_step()
    rng = np.random.default_rng(8)
    noisy = fit_fopdt(_data(t, u, y + 0.05 * rng.standard_normal(t.size)))
    assert noisy.K == pytest.approx(2.5, rel=0.03)
    assert noisy.tau == pytest.approx(0.4, rel=0.05)
    assert noisy.L == pytest.approx(0.137, rel=0.1)
    # (t, y) from the step instant, with the step size given.
    k = int(np.argmax(t >= 0.5))
    pair = fit_fopdt((t[k:] - 0.5, y[k:]), u_step=2.0)
    assert (pair.K, pair.tau, pair.L) == pytest.approx((2.5, 0.4, 0.137), rel=0.02)


@pytest.mark.parametrize("wn, zeta", [(8.0, 0.3), (8.0, 1.6)])
def test_fit_second_order_recovers_wn_zeta(wn, zeta):
    t = np.arange(400) * 0.01
    u = np.where(t >= 0.2, 2.0, 0.0)
    g = ct.tf([1.5 * wn ** 2], [1.0, 2 * zeta * wn, wn ** 2])
    y = open_loop(g, t, u).y
    model = fit_second_order(_data(t, u, y))
    assert model.kind == "second_order"
    assert model.K == pytest.approx(1.5, rel=0.02)
    assert model.wn == pytest.approx(wn, rel=0.02)
    assert model.zeta == pytest.approx(zeta, rel=0.02)
    assert model.L == 0.0
    np.testing.assert_allclose(model.simulate(_data(t, u, y)), y, atol=1e-6)


def test_fit_second_order_with_delay():
    t = np.arange(400) * 0.01
    u = np.where(t >= 0.2, 1.0, 0.0)
    b, a = zoh_filter([2.0 * 144], [1.0, 2 * 0.4 * 12, 144.0], 0.01, delay=0.155)
    y = lfilter(b, a, u)
    model = fit_second_order(_data(t, u, y), delay=True)
    assert (model.K, model.wn, model.zeta, model.L) == pytest.approx((2.0, 12.0, 0.4, 0.155),
                                                                     rel=0.02)


def test_step_fit_bad_inputs():
    t, u, y = _fopdt_step()
    with pytest.raises(ValueError, match="no step"):
        fit_fopdt(_data(t, np.ones_like(t), y))
    twice = np.where((t >= 0.5) & (t < 2.0), 3.0, 1.0)
    with pytest.raises(ValueError, match="more than once"):
        fit_second_order(_data(t, twice, y))
    with pytest.raises(ValueError, match="does not respond"):
        fit_fopdt(_data(t, u, np.full_like(t, 0.3)))
    with pytest.raises(ValueError, match="u_step must be nonzero"):
        fit_fopdt((t, y), u_step=0.0)
    with pytest.raises(ValueError, match="two 1-D arrays"):
        fit_fopdt((t, y[:-1]))
    bad_y = y.copy()
    bad_y[10] = np.nan
    with pytest.raises(ValueError, match=r"y has 1 missing sample \(NaN, row 10:"):
        fit_fopdt((t, bad_y))


# ------------------------------------------------------------------- Gauss–Newton
X5 = np.array([0.25, 0.75, 1.25, 1.75, 2.25])
Y5 = np.array([0.28, 0.57, 0.68, 0.74, 0.79])


def _eq5_residual(a):
    return Y5 - a[0] * (1 - np.exp(-a[1] * X5))


def test_gauss_newton_on_the_papers_eq5_matches_least_squares():
    fit = gauss_newton(_eq5_residual, [1.0, 1.0])
    ref = least_squares(_eq5_residual, [1.0, 1.0], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert fit.converged
    np.testing.assert_allclose(fit.theta, ref.x, rtol=1e-6)
    np.testing.assert_allclose(fit.theta, [0.7919, 1.6751], atol=1e-4)  # textbook values
    assert np.all(np.diff(fit.cost_history) <= 0)
    assert fit.cost == pytest.approx(ref.cost, rel=1e-8)

    def jac(a):   # analytic ∂r/∂a
        e = np.exp(-a[1] * X5)
        return np.column_stack([-(1 - e), -a[0] * X5 * e])

    exact = gauss_newton(_eq5_residual, [1.0, 1.0], jacobian=jac)
    np.testing.assert_allclose(exact.theta, fit.theta, rtol=1e-7)


def test_gauss_newton_second_order_model_matches_least_squares_and_tfest():
    # The paper's identification input: random levels in ±5 V changing every 50 ms.
    rng = np.random.default_rng(3)
    t = np.arange(400) * 0.05
    u = rng.uniform(-5, 5, t.size)
    y0 = open_loop(EQ8, t, u).y
    data = _data(t, u, y0 + 0.05 * np.std(y0) * rng.standard_normal(t.size))
    residual, theta0 = second_order_residual(data), _second_order_start(data)
    gn = gauss_newton(residual, theta0, tol=1e-12)
    ref = least_squares(residual, theta0, method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    assert gn.converged
    np.testing.assert_allclose(gn.theta, ref.x, rtol=1e-6)
    assert gn.cost == pytest.approx(ref.cost, rel=1e-9)
    # fit_second_order_gn is the same fit, returned as a model; tfest finds the same optimum
    # through its own (rescaled, stable, separable) parametrisation.
    model = fit_second_order_gn(data)
    assert isinstance(model, TFModel)
    np.testing.assert_allclose(model.den, [1.0, gn.theta[1], gn.theta[2]], rtol=1e-6)
    tf_model = tfest(data, 2)
    np.testing.assert_allclose(tf_model.den, model.den, rtol=1e-4)
    np.testing.assert_allclose(tf_model.num, model.num, rtol=1e-4)
    # From a poor start the step halving still gets there.
    far = gauss_newton(residual, [500.0, 50.0, 300.0])
    assert far.converged and far.step_halvings > 0
    np.testing.assert_allclose(far.theta, ref.x, rtol=1e-5)


def test_gauss_newton_bad_inputs():
    with pytest.raises(ValueError, match="theta0 must be"):
        gauss_newton(_eq5_residual, [np.nan, 1.0])
    with pytest.raises(ValueError, match="max_iter must be"):
        gauss_newton(_eq5_residual, [1.0, 1.0], max_iter=0)
    with pytest.raises(ValueError, match=r"residual\(theta0\) is not finite"):
        gauss_newton(lambda a: np.full(5, np.inf), [1.0, 1.0])
    with pytest.raises(ValueError, match="underdetermined"):
        gauss_newton(lambda a: a[:1], [1.0, 1.0])


# --------------------------------------------------------------- residual analysis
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


# -------------------------------------------------------------------------- package
def test_package_exports():
    import labkit.identify as identify

    for name in ("fit_percent", "mse", "fpe", "Model", "arx", "ARXModel", "tfest", "TFModel",
                 "fit_fopdt", "fit_second_order", "StepModel", "gauss_newton",
                 "residual_test", "narx", "NARXModel"):
        assert hasattr(identify, name), name
    assert identify.arx is arx and identify.tfest is tfest


def test_compare_starts_every_model_from_the_state_the_data_shows():
    """A slice that starts mid-motion: a continuous model from rest is charged for a transient
    the data never had; from its estimated state (compare's default) it is not, and a
    discrete model always starts from its measured lags."""
    from labkit.data import load
    from labkit.identify import fit_fopdt, fit_second_order_gn

    screw = load("leadscrew_random")
    est, val = screw.split(0.7)
    assert abs(val.y[0]) > 1.0  # the table is moving when the slice begins
    second = fit_second_order_gn(est)
    rest, estimated = second.compare(val, initial="zero"), second.compare(val)
    assert estimated["mse"] < 0.8 * rest["mse"]
    np.testing.assert_array_equal(second.free_run(val, initial="zero"), second.simulate(val))
    linear = arx(est, 2, 2, 1)
    np.testing.assert_array_equal(linear.free_run(val), linear.simulate(val))
    assert linear.compare(val, initial="zero") == linear.compare(val)
    with pytest.raises(ValueError, match="initial must be 'estimate' or 'zero'"):
        linear.compare(val, initial="rest")
    step = load("pmdc_step")
    fopdt = fit_fopdt(step)
    late = step.window(0.2, 1.0)  # starts at speed
    assert fopdt.compare(late)["mse"] < fopdt.compare(late, initial="zero")["mse"]
    with pytest.raises(ValueError, match="initial must be 'zero' or 'estimate'"):
        fopdt.simulate(late, initial="rest")


def test_tf_model_dc_gain_cancels_a_common_s_and_keeps_an_integrator():
    assert TFModel([2.0, 0.0], [1.0, 3.0, 0.0]).dcgain() == pytest.approx(2 / 3)  # s·2/(s(s+3))
    assert TFModel([2.0], [1.0, 3.0, 0.0]).dcgain() == float("inf")
    assert TFModel([2.0], [1.0, 4.0]).dcgain() == pytest.approx(0.5)
