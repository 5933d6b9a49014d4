"""labkit.tuning._result: what both optimisers share — seeded draws, the bounds and the
objective's checks, non-finite costs, the history, the callback and the progress bar, the
result and its plot, search quality against DE and random search — checked through both (the
problems are tests/tuning/problems.py's)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from labkit.tuning import OptimResult, ga, harmony_search
from tests.tuning.problems import SHIFT, Recorder, rosenbrock, run_de, shifted_sphere

OPTIMISERS = {
    "ga": lambda f, b, **kw: ga(f, b, **kw),
    "hs": lambda f, b, **kw: harmony_search(f, b, **kw),
}


# ------------------------------------------------------------------- determinism
@pytest.mark.parametrize("name", OPTIMISERS)
def test_same_seed_same_result_and_other_seed_other_path(name):
    run = OPTIMISERS[name]
    bounds = [(-5, 5)] * 3
    a, b = run(shifted_sphere, bounds, seed=7), run(shifted_sphere, bounds, seed=7)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.cost == b.cost
    for key in a.history:
        np.testing.assert_array_equal(a.history[key], b.history[key])
    c = run(shifted_sphere, bounds, seed=8)
    assert not np.array_equal(a.history["x"], c.history["x"])
    assert a.seed == 7 and c.seed == 8


@pytest.mark.parametrize("name", OPTIMISERS)
def test_objective_sees_the_same_candidates_for_the_same_seed(name):
    first, second = Recorder(shifted_sphere), Recorder(shifted_sphere)
    OPTIMISERS[name](first, [(-5, 5)] * 2, seed=3)
    OPTIMISERS[name](second, [(-5, 5)] * 2, seed=3)
    np.testing.assert_array_equal(first.rows, second.rows)


# ------------------------------------------------------------------------ bounds
@pytest.mark.parametrize("name", OPTIMISERS)
def test_every_evaluated_candidate_is_inside_the_bounds(name):
    # Optimum outside the box in x0 and x1: the search presses against the bounds.
    bounds = np.array([[-1.0, 0.5], [2.0, 3.0], [-10.0, 10.0]])
    rec = Recorder(lambda X: np.sum((X - np.array([3.0, -4.0, 0.3])) ** 2, axis=1))
    res = OPTIMISERS[name](rec, bounds, seed=0)
    rows = rec.rows
    assert rows.shape == (res.evaluations, 3)
    assert np.all(rows >= bounds[:, 0]) and np.all(rows <= bounds[:, 1])
    # Clipping lets the best sit on the two active bounds, and the message says so.
    np.testing.assert_allclose(res.x[:2], [0.5, 2.0], rtol=0, atol=1e-6)
    assert "x[0] = 0.5 is at its upper bound" in res.message
    assert "x[1] = 2 is at its lower bound" in res.message
    assert "x[2]" not in res.message


# ------------------------------------------------------------------------ history
@pytest.mark.parametrize("name", OPTIMISERS)
def test_history_best_never_increases_and_ends_at_the_result(name):
    res = OPTIMISERS[name](rosenbrock, [(-2, 2)] * 3, seed=2)
    best = res.history["best"]
    assert np.all(np.diff(best) <= 0)
    assert best[-1] == res.cost
    assert best[0] > 10 * best[-1]                  # it did improve on the random start
    np.testing.assert_array_equal(res.history["x"][-1], res.x)
    assert res.cost == float(rosenbrock(res.x[None])[0])
    # The population/memory mean is never better than the best so far.
    assert np.all(res.history["mean"] >= best - 1e-12)
    assert np.all(res.history["median"] >= best - 1e-12)
    assert np.all(np.diff(res.history["evaluations"]) > 0)


# ---------------------------------------------------------------- non-finite costs
@pytest.mark.parametrize("name", OPTIMISERS)
def test_nan_and_inf_costs_rank_as_worst(name):
    def holes(X):
        c = shifted_sphere(X)
        c[X[:, 0] > 1.5] = np.nan          # undefined for part of the box…
        c[X[:, 1] > 2.0] = np.inf          # …and "unstable" for another
        c[X[:, 1] < -4.0] = -np.inf        # -inf is no free win either
        return c

    res = OPTIMISERS[name](holes, [(-5, 5)] * 2, seed=0)
    assert np.isfinite(res.cost)
    np.testing.assert_allclose(res.x, SHIFT[:2], atol=0.05)
    assert res.x[0] <= 1.5 and -4.0 <= res.x[1] <= 2.0
    assert np.all(np.isfinite(res.history["best"]))


@pytest.mark.parametrize("name", OPTIMISERS)
def test_all_nan_objective_raises(name):
    with pytest.raises(ValueError, match="no finite cost"):
        OPTIMISERS[name](lambda X: np.full(X.shape[0], np.nan), [(-1, 1)] * 2)
    with pytest.raises(ValueError, match="no finite cost"):
        OPTIMISERS[name](lambda X: np.full(X.shape[0], np.inf), [(-1, 1)] * 2)


def test_a_bad_first_batch_is_survivable_once_something_is_finite():
    calls = []

    def late(X):   # all NaN except the very first row of the first call
        calls.append(X.shape[0])
        c = np.full(X.shape[0], np.nan)
        if len(calls) == 1:
            c[0] = 1.0
        return c

    res = ga(late, [(-1, 1)] * 2, population=10, generations=3, seed=0)
    assert res.cost == 1.0 and len(calls) == 4


# ------------------------------------------------------------- callback, progress
@pytest.mark.parametrize("name", OPTIMISERS)
def test_callback_sees_progress_and_can_stop(name):
    seen = []

    def cb(generation, res):
        assert isinstance(res, OptimResult) and res.message == "running"
        seen.append((generation, res.evaluations, res.cost))
        return generation == 3

    res = OPTIMISERS[name](shifted_sphere, [(-5, 5)] * 2, seed=0, callback=cb)
    assert [g for g, _, _ in seen] == [0, 1, 2, 3]
    assert res.evaluations == seen[-1][1] and res.cost == seen[-1][2]
    assert "stopped by the callback" in res.message
    assert len(res.history["best"]) == 4


def test_progress_outside_ipython_is_silent(capsys):
    res = ga(shifted_sphere, [(-5, 5)] * 2, population=10, generations=2, progress=True)
    assert res.evaluations == 10 + 2 * 8
    assert capsys.readouterr().out == ""


def test_progress_in_ipython_shows_an_intprogress(monkeypatch):
    IPython = pytest.importorskip("IPython")
    ipywidgets = pytest.importorskip("ipywidgets")
    shown = []
    monkeypatch.setattr(IPython, "get_ipython", lambda: object())
    monkeypatch.setattr(IPython.display, "display", shown.append)
    values = []
    res = harmony_search(shifted_sphere, [(-5, 5)] * 2, improvisations=500, batch=1,
                         progress=True, callback=lambda i, r: values.append(shown[0].value))
    (bar,) = shown
    assert isinstance(bar, ipywidgets.IntProgress)
    assert bar.max == res.evaluations == 510 and bar.value == bar.max
    assert bar.bar_style == "success"
    # Cheap: redrawn at most about 100 times, not once per improvisation.
    assert 50 <= len(set(values)) <= 102


# ------------------------------------------------------------------------- plot
def test_plot_returns_a_figure_with_best_and_mean():
    res = ga(shifted_sphere, [(-5, 5)] * 2, seed=0)
    fig = res.plot()
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    best, mean = ax.get_lines()[:2]
    np.testing.assert_array_equal(best.get_ydata(), res.history["best"])
    np.testing.assert_array_equal(best.get_xdata(), np.arange(26))
    assert ax.get_xlabel() == "generation" and ax.get_yscale() == "log"
    # A second run on the same axes, against evaluations.
    hs = harmony_search(shifted_sphere, [(-5, 5)] * 2, seed=0)
    assert hs.plot(ax=ax, against="evaluations") is fig
    np.testing.assert_array_equal(ax.get_lines()[2].get_xdata(), hs.history["evaluations"])
    with pytest.raises(ValueError, match="against"):
        res.plot(against="time")


# -------------------------------------------------------------------- validation
@pytest.mark.parametrize("name", OPTIMISERS)
@pytest.mark.parametrize("bounds, match", [
    ([1.0, 2.0], r"shape \(d, 2\)"),
    ([[0, 1, 2]], r"shape \(d, 2\)"),
    (np.zeros((0, 2)), r"shape \(d, 2\)"),
    ([[0, 1], [2, 2]], r"bounds\[1\] must have low < high"),
    ([[0, 1], [3, 2]], r"bounds\[1\] must have low < high"),
    ([[0, np.inf]], r"bounds\[0\] has a non-finite high"),
    ([[np.nan, 1]], r"bounds\[0\] has a non-finite low"),
    ("abc", "bounds must"),
])
def test_bad_bounds_raise(name, bounds, match):
    with pytest.raises(ValueError, match=match):
        OPTIMISERS[name](shifted_sphere, bounds)


@pytest.mark.parametrize("name", OPTIMISERS)
def test_objective_must_return_one_cost_per_row(name):
    with pytest.raises(ValueError, match=r"one cost per row.*expected, got \(1,\)"):
        OPTIMISERS[name](lambda X: np.array([1.0]), [(-1, 1)] * 2)
    with pytest.raises(ValueError, match="objective must be callable"):
        OPTIMISERS[name]("sphere", [(-1, 1)] * 2)


@pytest.mark.parametrize("name", OPTIMISERS)
def test_objective_editing_x_in_place_does_not_corrupt_the_search(name):
    def vandal(X):
        c = shifted_sphere(X)
        X[:] = 1e9
        return c

    res = OPTIMISERS[name](vandal, [(-5, 5)] * 2, seed=0)
    np.testing.assert_allclose(res.x, SHIFT[:2], atol=0.05)


@pytest.mark.parametrize("name", OPTIMISERS)
def test_costs_that_are_not_numbers_are_refused(name):
    with pytest.raises(ValueError, match="the objective must return an array of costs "
                                         r"\(numbers\), got list"):
        OPTIMISERS[name](lambda X: ["cheap"] * len(X), [(-1, 1)] * 2)


@pytest.mark.parametrize("name, kwargs, says", [
    ("ga", {"crossover": True}, r"crossover must be a number in \[0, 1\], got True"),
    ("ga", {"mutation": "0.5"}, r"mutation must be a number in \[0, 1\], got '0.5'"),
    ("hs", {"hmcr": np.nan}, r"hmcr must be in \[0, 1\], got nan"),
])
def test_a_probability_must_be_a_number_in_0_1(name, kwargs, says):
    with pytest.raises(ValueError, match=says):
        OPTIMISERS[name](shifted_sphere, [(-1, 1)] * 2, **kwargs)


# ------------------------------------------------------------------ the result
def test_the_result_keeps_its_settings_and_says_which_parameters_sit_on_a_bound():
    res = ga(lambda X: X[:, 0] - X[:, 1], [(-2.0, 2.0), (0.0, 10.0)], population=20,
             generations=15, seed=3)
    assert res.generations == 15 and res.method == "ga"
    np.testing.assert_array_equal(res.settings["bounds"], [[-2.0, 2.0], [0.0, 10.0]])
    assert {k: res.settings[k] for k in ("population", "generations", "seed")} == \
        {"population": 20, "generations": 15, "seed": 3}
    assert "callback" not in res.settings and "progress" not in res.settings
    # The cost falls towards x0 → −2, x1 → 10: both pressed onto their bounds.
    assert res.message.startswith("finished 15 generations of 20; ")
    assert "x[0] = -2 is at its lower bound, x[1] = 10 is at its upper bound" in res.message
    assert res.message.endswith("(the optimum may lie beyond: widen the bounds if allowed)")


def test_a_plot_of_costs_that_are_not_all_positive_keeps_a_linear_axis():
    res = harmony_search(lambda X: shifted_sphere(X) - 1.0, [(-5, 5)] * 2, memory_size=4,
                         improvisations=20, seed=0)
    assert res.cost < 0
    ax = res.plot().axes[0]
    assert ax.get_yscale() == "linear" and ax.get_xlabel() == "iteration"
    assert ax.get_title() == (f"harmony_search: best cost {res.cost:.4g} after 24 "
                              "evaluations")
    assert [line.get_label() for line in ax.get_lines()] == [
        "harmony_search: best so far", "harmony_search: memory median"]
    np.testing.assert_array_equal(ax.get_lines()[1].get_ydata(), res.history["median"])


# --------------------------------------------------------------- search quality
@pytest.mark.parametrize("name", OPTIMISERS)
@pytest.mark.parametrize("d", [2, 4])
def test_shifted_sphere_reaches_the_optimum_like_de(name, d):
    bounds = [(-5, 5)] * d
    res = OPTIMISERS[name](shifted_sphere, bounds, seed=0)
    de = run_de(shifted_sphere, bounds, res.evaluations, seed=0)
    # The minimum is 0, so "within 5 % of DE" means little there: accept that, or a cost
    # of 1e-3 (every coordinate within about 0.03 of the optimum in a box 10 wide).
    assert res.cost <= max(1.05 * de.fun, 1e-3), (res.cost, de.fun)
    np.testing.assert_allclose(res.x, SHIFT[:d], atol=0.05)


@pytest.mark.parametrize("name", OPTIMISERS)
@pytest.mark.parametrize("d", [2, 4])
def test_rosenbrock_beats_random_search_on_the_same_budget(name, d):
    """Rosenbrock's curved valley is hard for a GA or HS with 1250 evaluations, and its minimum
    is 0, so "within 5 % of DE" is not a useful yardstick here. Measured at seed 0: in 2-D GA
    5.3e-3, HS 1.7e-5, DE (seeds 0–4) 4e-7…1.3e-5; in 4-D GA 1.68, HS 0.81, DE 0.33…1.20;
    the median best of 1250 uniform random points is 0.039 (2-D) and 8.4 (4-D). What a
    working GA/HS must do is beat random search on the same budget clearly."""
    bounds = np.array([(-2.0, 2.0)] * d)
    res = OPTIMISERS[name](rosenbrock, bounds, seed=0)
    random_best = np.median([
        rosenbrock(-2.0 + np.random.default_rng(s).random((res.evaluations, d)) * 4.0).min()
        for s in range(9)])
    assert res.cost < random_best / 3, (res.cost, random_best)
    assert res.history["best"][0] > 10 * res.cost          # from the random start
    assert res.cost < 2.5
