"""Tests of the hand-written optimisers: labkit.tuning._ga and labkit.tuning._harmony.

The control problem is the data-driven paper's: the ITAE of a unit-step PID loop
(derivative filter N = 100 rad/s) on 1000/(s²+11s+1010), 10 s at 10 ms, gains
kp ∈ [0, 100], ki ∈ [0, 120], kd ∈ [0, 10]. Its landscape is multimodal: a narrow
best basin near kp ≈ 0.107, kd ≈ 0.1177 (ki on its upper bound, ITAE 2.74e-4: the
PID zeros nearly cancel the plant's lightly damped poles) and broad local ones near
kp ≈ 3.9, kd ≈ 0.132 (7.32e-4) and kp ≈ 6.75, kd ≈ 0.216 (7.86e-4). Whether 1250
evaluations find the narrow basin is luck for every method, scipy's DE included,
so the comparison with DE is made on the median of five seeds, not on one run.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy.optimize import differential_evolution

from labkit.controllers import PID
from labkit.models import DCMotor
from labkit.sim import closed_loop_batch
from labkit.tuning import OptimResult, ga, harmony_search

PLANT = DCMotor.preset("datadriven_pmdc").speed_tf()  # 1000/(s²+11s+1010)
T = np.arange(1000) * 0.01
PID_BOUNDS = np.array([[0.0, 100.0], [0.0, 120.0], [0.0, 10.0]])
TEMPLATE = PID(0, 0, 0, N=100.0)


def itae(X: np.ndarray) -> np.ndarray:
    """ITAE of each gain row; unstable loops come back as inf."""
    return closed_loop_batch(PLANT, TEMPLATE, X, T, r=1.0).integral_errors()["itae"]


SHIFT = np.array([0.7, -1.3, 2.1, -0.4])


def shifted_sphere(X: np.ndarray) -> np.ndarray:
    return np.sum((X - SHIFT[: X.shape[1]]) ** 2, axis=1)


def rosenbrock(X: np.ndarray) -> np.ndarray:
    return np.sum(100.0 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (1.0 - X[:, :-1]) ** 2, axis=1)


def run_de(objective, bounds, budget: int, seed: int):
    """scipy's DE, vectorised, with popsize/maxiter giving at most ``budget`` evaluations."""
    bounds = np.asarray(bounds, float)
    d = len(bounds)
    popsize = math.ceil(50 / d)                      # about 50 per generation, like the GA
    maxiter = budget // (popsize * d) - 1            # generation 0 is the initial population
    with warnings.catch_warnings():                  # 'vectorized' overrides updating='immediate'
        warnings.simplefilter("ignore", UserWarning)
        res = differential_evolution(lambda x: objective(x.T), bounds, vectorized=True,
                                     popsize=popsize, maxiter=maxiter, polish=False, seed=seed,
                                     tol=0.0)
    assert res.nfev <= budget
    return res


class Recorder:
    """Wraps an objective and keeps every X it was called with."""

    def __init__(self, objective):
        self.objective, self.calls = objective, []

    def __call__(self, X):
        self.calls.append(np.array(X, copy=True))
        return self.objective(X)

    @property
    def rows(self) -> np.ndarray:
        return np.concatenate(self.calls)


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


def test_objective_gets_one_batched_call_per_generation():
    rec = Recorder(shifted_sphere)
    res = ga(rec, [(-5, 5)] * 2, population=20, generations=6, elitism=3, seed=1)
    assert [c.shape[0] for c in rec.calls] == [20] + [17] * 6
    assert res.evaluations == 20 + 6 * 17 == res.history["evaluations"][-1]


def test_harmony_search_batches_and_counts():
    rec = Recorder(shifted_sphere)
    res = harmony_search(rec, [(-5, 5)] * 2, memory_size=8, improvisations=45, seed=1)
    assert [c.shape[0] for c in rec.calls] == [8] + [8] * 5 + [5]   # last batch shortened
    assert res.evaluations == 8 + 45
    assert len(res.history["best"]) == 1 + 6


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


def test_evaluation_counts_match_the_documented_budgets():
    g = ga(shifted_sphere, [(-5, 5)] * 3)                   # defaults: 50, 25 generations, 2 elites
    assert g.evaluations == 50 + 25 * 48 == 50 * 25
    assert len(g.history["best"]) == 26 and g.generations == 25
    g0 = ga(shifted_sphere, [(-5, 5)] * 3, population=30, generations=10, elitism=0)
    assert g0.evaluations == 30 * 11
    h = harmony_search(shifted_sphere, [(-5, 5)] * 3)
    assert h.evaluations == 10 + 1250
    h1 = harmony_search(shifted_sphere, [(-5, 5)] * 3, improvisations=200, batch=1)
    assert h1.evaluations == 10 + 200 and len(h1.history["best"]) == 201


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


@pytest.fixture(scope="module")
def pid_runs():
    """GA, HS and DE on the PID ITAE problem, 1250 evaluations, seeds 0–4."""
    runs = {"ga": [], "hs": [], "de": []}
    for seed in range(5):
        rec = Recorder(itae)
        g = ga(rec, PID_BOUNDS, seed=seed)
        runs["ga"].append((g, rec.rows))
        h = harmony_search(itae, PID_BOUNDS, seed=seed, improvisations=1240)
        runs["hs"].append((h, None))
        runs["de"].append((run_de(itae, PID_BOUNDS, 1250, seed=seed), None))
    return runs


def test_pid_itae_ga_and_hs_match_de_on_the_same_budget(pid_runs):
    # Measured (median best ITAE, seeds 0–4): GA 4.73e-4 (3 of 5 runs in the narrow basin),
    # HS 7.51e-4, DE 7.37e-4 (1224 evaluations). Over 20 seeds: GA 4.75e-4, HS 7.38e-4,
    # DE 7.37e-4. HS's margin here is small (1.9 %): a change to its random draws can move it.
    med = {k: float(np.median([r.cost if k != "de" else r.fun for r, _ in v]))
           for k, v in pid_runs.items()}
    assert all(r.evaluations == 1250 for r, _ in pid_runs["ga"] + pid_runs["hs"])
    assert all(r.nfev <= 1250 for r, _ in pid_runs["de"])
    assert med["ga"] <= 1.05 * med["de"], med
    assert med["hs"] <= 1.05 * med["de"], med
    # And each run is a reasonable tuning: better than the broad basin's 8e-4 plus a margin.
    for k in ("ga", "hs"):
        assert max(r.cost for r, _ in pid_runs[k]) < 1e-3, k


def test_pid_itae_copes_with_unstable_candidates(pid_runs):
    res, rows = pid_runs["ga"][0]
    costs = itae(rows)
    assert np.isinf(costs).any(), "the box should contain unstable gain sets"
    assert np.isfinite(res.cost) and np.all(np.isfinite(res.history["mean"]))
    assert res.cost == pytest.approx(float(itae(res.x[None])[0]), rel=1e-12)
    assert np.all(res.x >= PID_BOUNDS[:, 0]) and np.all(res.x <= PID_BOUNDS[:, 1])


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


# ------------------------------------------------------------------ classic HS
def test_classic_harmony_search_batch_1():
    rec = Recorder(shifted_sphere)
    res = harmony_search(rec, [(-5, 5)] * 3, batch=1, improvisations=1000, seed=4)
    assert [c.shape[0] for c in rec.calls] == [10] + [1] * 1000
    assert res.evaluations == 1010 and len(res.history["best"]) == 1001
    np.testing.assert_allclose(res.x, SHIFT[:3], atol=0.05)
    assert "1000 iterations of up to 1" in res.message


def test_classic_harmony_search_replaces_only_the_worst():
    # hmcr = 1, par = 0: every new harmony is a mix of remembered notes. The memory's
    # cost set after one improvisation is the old one with (at most) its worst replaced.
    snapshots = []

    def cb(it, res):
        snapshots.append(res.history["mean"][-1])

    rec = Recorder(shifted_sphere)
    harmony_search(rec, [(-5, 5)] * 2, memory_size=5, hmcr=1.0, par=0.0, batch=1,
                   improvisations=30, seed=0, callback=cb)
    first = shifted_sphere(rec.calls[0])
    new = float(shifted_sphere(rec.calls[1])[0])
    expected = np.sort(first)
    if new < expected[-1]:
        expected[-1] = new
    assert snapshots[1] == pytest.approx(expected.mean())
    # Every note of every improvised harmony came from the memory: no new values appear.
    notes = set(rec.calls[0][:, 0])
    assert set(np.concatenate(rec.calls[1:])[:, 0]) <= notes


def test_pitch_adjustment_stays_within_the_bandwidth():
    # hmcr = 1, par = 1: each note is a remembered one moved by at most ± bandwidth × range;
    # the bandwidth is a fraction of each range (here 0.1 in both units).
    rec = Recorder(shifted_sphere)
    bounds = np.array([[-5.0, 5.0], [0.0, 100.0]])
    harmony_search(rec, bounds, memory_size=4, hmcr=1.0, par=1.0, bandwidth=[0.01, 0.001],
                   improvisations=200, batch=200, seed=0)
    memory, new = rec.calls[0], rec.calls[1]        # all 200 improvised from the first memory
    gap = np.abs(new[:, None, :] - memory[None, :, :]).min(axis=1)   # to the nearest note
    assert np.all(gap <= 0.1 + 1e-12)
    assert np.all(gap.max(axis=0) > 0.08)           # and the adjustment does use the band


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


@pytest.mark.parametrize("kwargs, match", [
    ({"population": 1}, "population must be >= 2"),
    ({"population": 10.5}, "population must be a whole number"),
    ({"generations": 0}, "generations must be >= 1"),
    ({"elitism": 50}, "elitism must be >= 0 and <= 49"),
    ({"elitism": -1}, "elitism"),
    ({"tournament": 0}, "tournament"),
    ({"tournament": 51}, "tournament"),
    ({"crossover": 1.5}, r"crossover must be in \[0, 1\]"),
    ({"mutation": -0.1}, r"mutation must be in \[0, 1\]"),
    ({"sigma": -1}, "ga: sigma must be >= 0"),
    ({"sigma": np.nan}, "sigma"),
    ({"seed": -1}, "seed"),
    ({"seed": 1.5}, "seed must be a whole number"),
    ({"seed": True}, "seed must be a whole number"),
    ({"callback": 3}, "callback must be callable"),
])
def test_bad_ga_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ga(shifted_sphere, [(-1, 1)] * 2, **kwargs)


@pytest.mark.parametrize("kwargs, match", [
    ({"memory_size": 0}, "memory_size must be >= 1"),
    ({"hmcr": 2}, r"hmcr must be in \[0, 1\]"),
    ({"par": -0.5}, r"par must be in \[0, 1\]"),
    ({"bandwidth": -0.1}, "bandwidth must be finite and >= 0"),
    ({"bandwidth": [0.1, 0.1, 0.1]}, "bandwidth must be one number or 2"),
    ({"bandwidth": "wide"}, "bandwidth must be"),
    ({"improvisations": 0}, "improvisations must be >= 1"),
    ({"batch": 0}, "batch must be >= 1"),
])
def test_bad_harmony_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        harmony_search(shifted_sphere, [(-1, 1)] * 2, **kwargs)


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
