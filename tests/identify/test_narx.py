"""Polynomial NARX identification (labkit.identify._narx): term selection, fit, conventions."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from labkit.data import Dataset
from labkit.identify import NARXModel, narx

TRUE = {"y(k-1)": 0.5, "u(k-1)": 0.3, "u(k-1)*y(k-1)": 0.2, "u(k-2)^2": -0.1}
TS = 0.01


def _dataset(u, y, ts: float = TS) -> Dataset:
    return Dataset(t=np.arange(len(u)) * ts, u=u, y=y, units={"t": "s", "u": "V", "y": "rad/s"})


def polynomial_system(seed: int = 7, n: int = 2000, noise: float = 0.01) -> Dataset:
    """y(k) = 0.5 y(k-1) + 0.3 u(k-1) + 0.2 u(k-1)·y(k-1) − 0.1 u(k-2)² + e(k)."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1.0, 1.0, n)
    e = noise * rng.standard_normal(n)
    y = np.zeros(n)
    for k in range(2, n):
        y[k] = (0.5 * y[k - 1] + 0.3 * u[k - 1] + 0.2 * u[k - 1] * y[k - 1]
                - 0.1 * u[k - 2] ** 2 + e[k])
    return _dataset(u, y)


def arx_system(seed: int = 3, n: int = 1500) -> Dataset:
    """y(k) = 1.2 y(k-1) − 0.5 y(k-2) + 0.4 u(k-1) + 0.2 u(k-2) + e(k)."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    e = 0.05 * rng.standard_normal(n)
    y = np.zeros(n)
    for k in range(2, n):
        y[k] = 1.2 * y[k - 1] - 0.5 * y[k - 2] + 0.4 * u[k - 1] + 0.2 * u[k - 2] + e[k]
    return _dataset(u, y)


@pytest.fixture(scope="module")
def data() -> Dataset:
    return polynomial_system()


@pytest.fixture(scope="module")
def model(data) -> NARXModel:
    return narx(data, ny=2, nu=2, degree=2, criterion="bic")


def _columns(data: Dataset, max_lag: int = 2) -> dict[str, np.ndarray]:
    """The 15 candidate columns of ny = nu = 2, degree 2, by hand."""
    y, u, n = data.y, data.u, len(data)
    base = {"y(k-1)": y[max_lag - 1:n - 1], "y(k-2)": y[max_lag - 2:n - 2],
            "u(k-1)": u[max_lag - 1:n - 1], "u(k-2)": u[max_lag - 2:n - 2]}
    cols = {"1": np.ones(n - max_lag), **base}
    names = ["u(k-1)", "u(k-2)", "y(k-1)", "y(k-2)"]
    for i, a in enumerate(names):
        for b in names[i:]:
            cols[f"{a}^2" if a == b else f"{a}*{b}"] = base[a] * base[b]
    return cols


# ------------------------------------------------------------------- selection
def test_selects_exactly_the_true_terms_with_accurate_parameters(model):
    assert set(model.terms) == set(TRUE)
    assert model.n_params == 4 and model.max_lag == 2
    for name, value in zip(model.terms, model.theta, strict=True):
        assert value == pytest.approx(TRUE[name], abs=0.02), name
    assert len(model.candidates) == 15
    assert model.err.shape == (4,) and np.all(model.err > 0)
    assert 0 < 1 - model.err.sum() < 0.01


def test_err_is_the_fraction_of_output_energy_each_term_removes(data, model):
    """ERR of the m-th chosen term = drop in residual energy when it is added, over yᵀy."""
    cols, target = _columns(data), data.y[2:]

    def rss(names):
        if not names:
            return float(target @ target)
        A = np.column_stack([cols[n] for n in names])
        r = target - A @ np.linalg.lstsq(A, target, rcond=None)[0]
        return float(r @ r)

    drops = [(rss(model.terms[:m]) - rss(model.terms[:m + 1])) / (target @ target)
             for m in range(model.n_params)]
    np.testing.assert_allclose(model.err, drops, rtol=1e-8, atol=1e-12)


def test_parameters_are_least_squares_on_the_chosen_terms(data, model):
    cols = _columns(data)
    A = np.column_stack([cols[n] for n in model.terms])
    theta = np.linalg.lstsq(A, data.y[2:], rcond=None)[0]
    np.testing.assert_allclose(model.theta, theta, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(model.residuals, data.y[2:] - A @ theta, atol=1e-12)


def test_degree_1_is_least_squares_arx(data):
    m = narx(data, ny=2, nu=2, degree=1, criterion=None)
    assert set(m.terms) == {"1", "y(k-1)", "y(k-2)", "u(k-1)", "u(k-2)"}
    cols = _columns(data)
    A = np.column_stack([cols[n] for n in m.terms])
    theta = np.linalg.lstsq(A, data.y[2:], rcond=None)[0]
    np.testing.assert_allclose(m.theta, theta, rtol=1e-10, atol=1e-12)


def test_degree_1_matches_labkit_arx():
    arx_module = pytest.importorskip("labkit.identify._arx")
    data = arx_system()
    m = narx(data, ny=2, nu=2, degree=1, criterion="bic")
    assert set(m.terms) == {"y(k-1)", "y(k-2)", "u(k-1)", "u(k-2)"}
    ref = arx_module.arx(data, na=2, nb=2, nk=1)
    coef = dict(zip(m.terms, m.theta, strict=True))
    np.testing.assert_allclose([coef["y(k-1)"], coef["y(k-2)"]], -ref.a[1:], rtol=1e-9)
    np.testing.assert_allclose([coef["u(k-1)"], coef["u(k-2)"]], ref.b, rtol=1e-9)
    np.testing.assert_allclose(m.simulate(data), ref.simulate(data), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(m.predict(data, 3), ref.predict(data, 3), rtol=1e-7, atol=1e-9)
    assert m.is_linear()
    np.testing.assert_allclose(m.tf().den[0][0], ref.tf().den[0][0], rtol=1e-9)


def test_criterion_choice_changes_the_term_count_sensibly(data):
    counts = {c: narx(data, criterion=c).n_params for c in ("aic", "bic", "fpe")}
    assert counts["bic"] <= counts["aic"]            # BIC penalises a term more for N = 2000
    assert counts["fpe"] == counts["aic"]            # asymptotically the same penalty
    loose = narx(data, criterion="err", err_tol=0.05)
    tight = narx(data, criterion="err", err_tol=0.005)
    assert loose.n_params < tight.n_params
    assert 1 - loose.err.sum() < 0.05 <= 1 - loose.err[:-1].sum()
    assert narx(data, criterion=None, max_terms=3).n_params == 3
    everything = narx(data, criterion=None)
    assert everything.n_params == 15 and set(everything.terms) == set(everything.candidates)
    assert narx(data, criterion="err", err_tol=0.0).n_params == 15   # never reached: all
    capped = narx(data, criterion="aic", max_terms=2)
    assert capped.n_params <= 2 and capped.criterion_values.size == 2


def test_criterion_values_follow_the_selection_path(data):
    m = narx(data, criterion="aic")
    assert m.criterion_values.size == 15
    assert m.n_params == int(np.argmin(m.criterion_values)) + 1


def test_dependent_candidates_are_never_chosen():
    """With a 0/5 V binary input u² = 5u: the squares add nothing and must be dropped."""
    rng = np.random.default_rng(11)
    n = 800
    u = 5.0 * (rng.uniform(size=n) > 0.5)
    y = np.zeros(n)
    for k in range(2, n):
        y[k] = 0.6 * y[k - 1] + 0.1 * u[k - 1] + 0.05 * u[k - 1] * u[k - 2] \
            + 0.01 * rng.standard_normal()
    data = _dataset(u, y)
    m = narx(data, criterion=None)
    assert m.n_params == 13
    assert not {"u(k-1)", "u(k-1)^2"} <= set(m.terms)
    assert not {"u(k-2)", "u(k-2)^2"} <= set(m.terms)
    assert np.all(np.isfinite(m.theta))
    assert set(narx(data, criterion="bic").terms) in (
        {"y(k-1)", "u(k-1)", "u(k-1)*u(k-2)"}, {"y(k-1)", "u(k-1)^2", "u(k-1)*u(k-2)"})


# ----------------------------------------------------------- simulate / predict
def test_simulate_is_a_free_run_from_the_first_max_lag_outputs(data, model):
    y_sim = model.simulate(data)
    assert y_sim.shape == data.y.shape
    np.testing.assert_array_equal(y_sim[:2], data.y[:2])
    coef = dict(zip(model.terms, model.theta, strict=True))
    u, ref = data.u, data.y[:2].tolist()
    for k in range(2, len(data)):
        ref.append(coef["y(k-1)"] * ref[k - 1] + coef["u(k-1)"] * u[k - 1]
                   + coef["u(k-1)*y(k-1)"] * u[k - 1] * ref[k - 1]
                   + coef["u(k-2)^2"] * u[k - 2] ** 2)
    np.testing.assert_allclose(y_sim, ref, rtol=1e-12, atol=1e-14)
    other = _dataset(data.u, np.concatenate([data.y[:2], np.zeros(len(data) - 2)]))
    np.testing.assert_array_equal(model.simulate(other), y_sim)    # never reads y after max_lag
    assert model.compare(data)["fit_percent"] > 90


def test_predict_one_step_is_the_regression(data, model):
    cols = _columns(data)
    by_hand = np.column_stack([cols[n] for n in model.terms]) @ model.theta
    y1 = model.predict(data, steps=1)
    np.testing.assert_array_equal(y1[:2], data.y[:2])
    np.testing.assert_allclose(y1[2:], by_hand, rtol=1e-12, atol=1e-14)


def test_predict_k_steps_equals_a_free_run_from_each_start(data, model):
    part = data[:120]
    steps = 4
    y_hat = model.predict(part, steps)
    for k in range(2, len(part)):
        start = max(2, k - steps + 1)            # measured outputs up to start − 1
        seg = part[start - 2:k + 1]
        assert y_hat[k] == pytest.approx(model.simulate(seg)[-1], rel=1e-12, abs=1e-14), k
    np.testing.assert_array_equal(y_hat[:2], part.y[:2])


def test_predict_with_a_long_horizon_is_the_free_run(data, model):
    y_sim = model.simulate(data)
    np.testing.assert_array_equal(model.predict(data, steps=len(data)), y_sim)
    np.testing.assert_array_equal(model.predict(data, steps=len(data) - 2), y_sim)
    np.testing.assert_allclose(model.predict(data, steps=len(data) - 3), y_sim, atol=1e-12)


def test_nk_zero_and_nfir_and_nar_structures():
    rng = np.random.default_rng(5)
    n = 600
    u = rng.uniform(-1, 1, n)
    y = np.zeros(n)
    for k in range(1, n):
        y[k] = 0.7 * y[k - 1] + u[k] + 0.3 * u[k] ** 2 + 0.01 * rng.standard_normal()
    data = _dataset(u, y)
    m = narx(data, ny=1, nu=1, nk=0, criterion="bic")
    assert set(m.terms) == {"y(k-1)", "u(k)", "u(k)^2"} and m.max_lag == 1
    fir = narx(data, ny=0, nu=3, nk=0, criterion="bic")
    assert all(t.count("y") == 0 for t in fir.terms)
    np.testing.assert_array_equal(fir.predict(data, 1), fir.simulate(data))
    nar = narx(data, ny=2, nu=0, criterion="bic")
    assert all("u" not in t for t in nar.terms)


# ----------------------------------------------------------------- the model
def test_hand_written_model_names_and_display():
    m = NARXModel(["y(k-2) * u(k-1)", "y(k-1)", "u(k-1)*u(k-1)", "1"], [0.2, 0.5, -0.1, 0.05])
    assert m.terms == ["u(k-1)*y(k-2)", "y(k-1)", "u(k-1)^2", "1"]
    assert m.max_lag == 2 and m.n_params == 4
    text = str(m)
    assert "y(k) = 0.2 u(k-1)*y(k-2) + 0.5 y(k-1) - 0.1 u(k-1)^2 + 0.05 + e(k)" in text
    for bad in (["y(k)"], ["x(k-1)"], ["y(k-1)+u(k-1)"], "y(k-1)", ["y(k-1)", "y(k-1)"], []):
        with pytest.raises(ValueError):
            NARXModel(bad, np.zeros(len(bad) if isinstance(bad, list) else 1))
    with pytest.raises(ValueError, match="theta"):
        NARXModel(["y(k-1)"], [1.0, 2.0])


def test_str_of_a_fitted_model_shows_equation_and_err(model):
    text = str(model)
    assert "4 of 15 candidate terms" in text and "BIC" in text
    assert text.splitlines()[1].strip().startswith("y(k) = ")
    for name in TRUE:
        assert name in text


def test_changing_theta_changes_the_simulation(data, model):
    twin = pickle.loads(pickle.dumps(model))
    np.testing.assert_array_equal(twin.simulate(data), model.simulate(data))
    with pytest.raises(ValueError):
        twin.theta[0] = 1.0                      # read-only: assign a new array instead
    twin.theta = model.theta * 0.5
    assert not np.allclose(twin.simulate(data)[2:], model.simulate(data)[2:])


def test_tf_of_a_linear_model_and_refusal_otherwise(model):
    lin = NARXModel(["y(k-1)", "u(k-1)"], [0.8, 0.5], Ts=0.1)
    g = lin.tf()
    assert g.dt == 0.1
    np.testing.assert_allclose(np.trim_zeros(g.num[0][0], "f"), [0.5])
    np.testing.assert_allclose(g.den[0][0], [1.0, -0.8])
    with pytest.raises(ValueError, match="not linear"):
        model.tf()
    with pytest.raises(ValueError, match="constant"):
        NARXModel(["y(k-1)", "1"], [0.5, 1.0]).tf()


def test_data_sampled_differently_from_the_model_is_refused(data, model):
    other = _dataset(data.u, data.y, ts=2 * TS)
    with pytest.raises(ValueError, match="sampled"):
        model.simulate(other)


# ---------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(("kwargs", "name"), [
    ({"ny": -1}, "ny"), ({"nu": -2}, "nu"), ({"nk": -1}, "nk"), ({"degree": 0}, "degree"),
    ({"ny": 1.5}, "ny"), ({"max_terms": 0}, "max_terms"), ({"criterion": "aicc"}, "criterion"),
    ({"criterion": "err"}, "err_tol"), ({"err_tol": 0.1}, "err_tol"),
    ({"criterion": "err", "err_tol": 1.5}, "err_tol"), ({"ny": 0, "nu": 0}, "ny and nu"),
])
def test_bad_arguments_raise_naming_the_argument(data, kwargs, name):
    with pytest.raises(ValueError, match=name):
        narx(data, **kwargs)


def test_too_few_samples_raise(data):
    with pytest.raises(ValueError, match="too few"):
        narx(data[:12])
    narx(data[:12], max_terms=3)                 # fine with fewer terms to consider
    with pytest.raises(ValueError, match="data"):
        narx(np.zeros(10))


def test_fit_is_deterministic(data):
    a, b = narx(data), narx(data)
    assert a.terms == b.terms
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_array_equal(a.err, b.err)
    np.testing.assert_array_equal(a.predict(data, 5), b.predict(data, 5))
