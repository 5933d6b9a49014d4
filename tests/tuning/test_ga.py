"""labkit.tuning.ga, the hand-written genetic algorithm: its batches, counts and the PID
problem against DE (the problems are tests/tuning/problems.py's; what both optimisers share is
test_result.py's)."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.tuning import ga, harmony_search
from tests.tuning.problems import (
    PID_BOUNDS,
    Recorder,
    itae,
    run_de,
    shifted_sphere,
)


def test_objective_gets_one_batched_call_per_generation():
    rec = Recorder(shifted_sphere)
    res = ga(rec, [(-5, 5)] * 2, population=20, generations=6, elitism=3, seed=1)
    assert [c.shape[0] for c in rec.calls] == [20] + [17] * 6
    assert res.evaluations == 20 + 6 * 17 == res.history["evaluations"][-1]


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


def test_without_crossover_and_mutation_the_ga_only_selects():
    """crossover = 0 and mutation = 0: every child is a copy of a tournament winner, so every
    candidate evaluated is one of the initial population's, and selection alone lowers the
    population's mean cost."""
    rec = Recorder(shifted_sphere)
    res = ga(rec, [(-5, 5)] * 2, population=12, generations=5, crossover=0.0, mutation=0.0,
             seed=2)
    initial = {tuple(row) for row in rec.calls[0]}
    assert all(tuple(row) in initial for call in rec.calls[1:] for row in call)
    assert tuple(res.x) in initial
    assert res.history["mean"][-1] < res.history["mean"][0]


def test_blend_crossover_without_widening_keeps_children_between_their_parents():
    """BLX-α with α = 0 and no mutation: each gene of a child lies between its parents', so
    no generation leaves the initial population's range, gene by gene."""
    rec = Recorder(shifted_sphere)
    ga(rec, [(-5, 5)] * 3, population=16, generations=6, crossover=1.0, mutation=0.0,
       alpha=0.0, seed=5)
    first, later = rec.calls[0], np.concatenate(rec.calls[1:])
    assert np.all(later >= first.min(axis=0)) and np.all(later <= first.max(axis=0))
    assert not {tuple(r) for r in later} <= {tuple(r) for r in first}   # new candidates


# The PID ITAE problem (tests/tuning/problems.py): the GA against DE, with harmony search
# beside it — one fixture, since its five DE runs are the costly part.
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


# -------------------------------------------------------------------- validation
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
