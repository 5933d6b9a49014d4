"""Tests of labkit.identify._gauss_newton: the hand-written Gauss–Newton solver (the NPID
paper's eqs. 5–15) and the paper's second-order model fitted with it, against scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from labkit.identify import TFModel, fit_second_order_gn, gauss_newton, tfest
from labkit.identify._gauss_newton import _second_order_start, second_order_residual
from labkit.sim import open_loop
from tests.identify.test_arx import EQ8, _data, _eq8_data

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


def test_on_a_linear_problem_one_step_is_least_squares_and_the_covariance_is_its_own():
    rng = np.random.default_rng(12)
    x = np.column_stack([np.ones(40), np.linspace(0, 2, 40), np.linspace(0, 2, 40) ** 2])
    y = x @ [0.5, -1.0, 2.0] + 0.1 * rng.standard_normal(40)
    fit = gauss_newton(lambda th: y - x @ th, [0.0, 0.0, 0.0], jacobian=lambda th: -x)
    ref, *_ = np.linalg.lstsq(x, y, rcond=None)
    np.testing.assert_allclose(fit.theta, ref, rtol=1e-10)
    assert fit.converged and fit.step_halvings == 0 and fit.iterations <= 2
    sigma2 = np.sum((y - x @ ref) ** 2) / (40 - 3)
    np.testing.assert_allclose(fit.covariance, sigma2 * np.linalg.inv(x.T @ x), rtol=1e-8)
    np.testing.assert_allclose(fit.std, np.sqrt(np.diag(fit.covariance)))
    assert np.all(np.diff(fit.cost_history) <= 0)


def test_an_exact_start_stops_at_once_and_a_short_budget_says_so():
    exact = gauss_newton(_eq5_residual_zero, [0.8, 1.7])
    assert exact.converged and exact.iterations == 0 and exact.cost == 0.0
    assert exact.message == "the residual is exactly zero"
    short = gauss_newton(_eq5_residual, [3.0, 0.2], max_iter=1)
    assert not short.converged and short.iterations == 1
    assert short.message == "stopped after max_iter = 1 iterations"
    assert short.cost < short.cost_history[0]
    with pytest.raises(ValueError, match="more residuals than parameters"):
        _ = gauss_newton(lambda a: a - 1.0, [0.0, 0.0]).covariance


def _eq5_residual_zero(a):
    """Eq. 5's model on data it fits exactly at a = (0.8, 1.7)."""
    return 0.8 * (1 - np.exp(-1.7 * X5)) - a[0] * (1 - np.exp(-a[1] * X5))


def _eq5_column(a):
    return _eq5_residual(a)[:, None]


@pytest.mark.parametrize("residual, kwargs, match", [
    (_eq5_residual, dict(tol=0.0), "gauss_newton: tol must be > 0"),
    (_eq5_residual, dict(tol=float("nan")), "gauss_newton: tol must be finite"),
    (_eq5_residual, dict(max_halvings=-1), "gauss_newton: max_halvings must be >= 0"),
    (_eq5_residual, dict(max_halvings=2.5), "gauss_newton: max_halvings must be a whole number"),
    (_eq5_residual, dict(max_iter=True), "max_iter must be an integer >= 1, got True"),
    (_eq5_residual, dict(jacobian=lambda a: np.zeros((2, 5))),
     r"jacobian must return shape \(5, 2\), got \(2, 5\)"),
    (_eq5_column, {}, r"residual must return a 1-D array, got shape \(5, 1\)"),
])
def test_gauss_newton_names_a_bad_setting(residual, kwargs, match):
    with pytest.raises(ValueError, match=match):
        gauss_newton(residual, [1.0, 1.0], **kwargs)


def test_fit_second_order_gn_refuses_what_it_cannot_fit():
    data = _eq8_data(seed=3)
    with pytest.raises(ValueError, match=r"theta0 must hold 3 values \(k, a1, a0\), got shape "
                                         r"\(2,\)"):
        fit_second_order_gn(data, theta0=[1.0, 2.0])
    still = _data(data.t, np.zeros(len(data)), data.y)
    with pytest.raises(ValueError, match="zero throughout"):
        fit_second_order_gn(still)
    model = fit_second_order_gn(data)
    assert model.gn.converged and model.n_params == 3 and model.units == {"u": "V", "y": "rad/s"}
