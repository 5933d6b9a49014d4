"""Tests of labkit.identify._base: the quality measures (System Identification Toolbox
definitions), the Model contract (compare, free_run) and the shared input checks."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from labkit.identify import Model, arx, fit_percent, fpe, mse
from labkit.identify._base import check_io, check_order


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


def test_fit_percent_and_mse_refuse_arrays_they_cannot_compare():
    with pytest.raises(ValueError, match=r"y and y_hat differ in shape: \(3,\) vs \(2,\)"):
        fit_percent([1.0, 2.0, 3.0], [1.0, 2.0])
    with pytest.raises(ValueError, match=r"y and y_hat differ in shape"):
        mse(np.zeros((2, 2)), np.zeros(4))
    with pytest.raises(ValueError, match="y is empty"):
        mse([], [])
    assert mse(np.ones((2, 2)), np.zeros((2, 2))) == 1.0        # any shape, elementwise


@pytest.mark.parametrize("n_params, rest", [(True, "a whole number, got True"),
                                            (1.5, "a whole number, got 1.5"),
                                            (-1, ">= 0, got -1"),
                                            ("2", "a whole number, got '2'")])
def test_fpe_names_a_bad_parameter_count(n_params, rest):
    with pytest.raises(ValueError) as info:
        fpe([1.0, -1.0, 0.5], n_params)
    assert str(info.value) == f"fpe: n_params must be {rest}"
    assert fpe([1.0, -1.0], 0) == pytest.approx(1.0)              # no parameters: FPE = V


class _Echo(Model):
    """A discrete model by hand: free run ŷ = u after its one measured lag; k-step ŷ = y + k."""

    max_lag = 1

    def simulate(self, data):
        return np.r_[data.y[:1], data.u[1:]]

    def predict(self, data, steps=1):
        return data.y + steps


def test_compare_scores_after_max_lag_and_takes_the_horizon_it_is_given():
    data = SimpleNamespace(t=np.arange(5) * 0.1, u=np.array([9.0, 1.0, 2.0, 3.0, 5.0]),
                           y=np.array([0.0, 1.0, 2.0, 3.0, 4.0]))
    free = _Echo().compare(data)
    # the first sample (max_lag) is left out: 9 vs 0 would dominate both numbers
    assert free["mse"] == pytest.approx(1 / 4)
    assert free["fit_percent"] == pytest.approx(100 * (1 - 1 / np.sqrt(5)))
    assert _Echo().compare(data, steps=2)["mse"] == pytest.approx(4.0)
    np.testing.assert_array_equal(_Echo().free_run(data), _Echo().simulate(data))
    with pytest.raises(ValueError, match="initial must be 'estimate' or 'zero', got 'rest'"):
        _Echo().free_run(data, initial="rest")
    with pytest.raises(TypeError):
        Model()                                   # the contract is abstract


def _record(**columns):
    base = dict(t=np.arange(6) * 0.01, u=np.ones(6), y=np.arange(6.0))
    base.update(columns)
    return SimpleNamespace(**base)


def test_check_io_returns_the_arrays_and_the_mean_sample_time():
    u, y, ts = check_io(_record())
    assert ts == pytest.approx(0.01) and u.dtype == float and y.tolist() == list(range(6))
    _, _, one = check_io(_record(t=[0.0], u=[1.0], y=[2.0]), min_samples=1)
    assert np.isnan(one)                          # a single sample has no sample time


@pytest.mark.parametrize("data, match", [
    (object(), r"val must be a labkit Dataset \(with t, u and y\), got object"),
    (_record(u=np.ones((6, 1))), r"val\.u must be 1-D, got shape \(6, 1\)"),
    (_record(y=np.arange(5.0)), r"val\.y has 5 samples but val\.t has 6"),
    (_record(y=np.array([0.0, np.nan, np.nan, 3.0, 4.0, 5.0])),
     r"val\.y has 2 missing samples \(NaN, rows 1, 2: .*fill_missing"),
    (_record(y=np.full(6, np.nan)), r"rows 0, 1, 2, 3, 4, …"),
    (_record(u=np.array([1.0, 1.0, -np.inf, 1.0, 1.0, 1.0])), r"val\.u\[2\] is -inf"),
    (_record(t=np.array([0.0, 0.01, 0.03, 0.04, 0.05, 0.06])),
     r"val\.t must be uniformly sampled and increasing"),
    (_record(t=np.arange(6)[::-1] * 0.01), r"uniformly sampled and increasing"),
    (_record(t=[0.0], u=[1.0], y=[2.0]), r"val has 1 samples; this needs at least 2"),
])
def test_check_io_names_the_record_the_column_and_the_row(data, match):
    with pytest.raises(ValueError, match=match):
        check_io(data, name="val")


def test_check_order_takes_whole_numbers_only():
    assert check_order("na", np.int64(3)) == 3 and type(check_order("na", np.int64(3))) is int
    assert check_order("nk", 0) == 0
    for bad in (True, 2.0, "2", None):
        with pytest.raises(ValueError, match=f"na must be an integer, got {bad!r}"):
            check_order("na", bad)
    with pytest.raises(ValueError, match="lags must be >= 1, got 0"):
        check_order("lags", 0, minimum=1)
