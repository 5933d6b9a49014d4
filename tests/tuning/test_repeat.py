"""labkit.tuning.repeat and planned_evaluations: a recorded search run again, and its cost
counted from its settings alone — what a grader trusts instead of the claimed numbers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from labkit.tuning import ga, harmony_search, planned_evaluations, repeat
from tests.tuning.problems import Recorder, shifted_sphere

BOUNDS = [(-5.0, 5.0)] * 3


@pytest.fixture(scope="module")
def runs():
    """A tiny GA and a tiny harmony search (26 and 17 evaluations)."""
    return {"ga": ga(shifted_sphere, BOUNDS, population=8, generations=3, elitism=2, seed=4),
            "harmony_search": harmony_search(shifted_sphere, BOUNDS, memory_size=5,
                                             improvisations=12, batch=4, seed=4)}


def test_the_planned_count_is_the_documented_budget_and_the_runs(runs):
    assert planned_evaluations(runs["ga"]) == 8 + 3 * (8 - 2) == runs["ga"].evaluations
    assert planned_evaluations(runs["harmony_search"]) == 5 + 12 == \
        runs["harmony_search"].evaluations


@pytest.mark.parametrize("method", ["ga", "harmony_search"])
def test_a_search_repeated_on_its_objective_is_the_same_to_the_bit(runs, method):
    first = runs[method]
    again = repeat(first, shifted_sphere)
    assert again.method == first.method and again.seed == first.seed
    np.testing.assert_array_equal(again.x, first.x)
    assert again.cost == first.cost and again.evaluations == first.evaluations
    for key in first.history:
        np.testing.assert_array_equal(again.history[key], first.history[key])


@pytest.mark.parametrize("method", ["ga", "harmony_search"])
def test_the_graders_objective_counts_the_cost_whatever_the_result_claims(runs, method):
    """A result edited to claim one evaluation and other gains: the count comes from its
    settings, the gains from the repeated run on the grader's own objective."""
    forged = dataclasses.replace(runs[method], evaluations=1, x=np.zeros(3), cost=0.0)
    assert planned_evaluations(forged) == runs[method].evaluations
    counted = Recorder(shifted_sphere)
    again = repeat(forged, counted)
    assert counted.rows.shape == (runs[method].evaluations, 3)
    np.testing.assert_array_equal(again.x, runs[method].x)


def test_a_search_stopped_by_its_callback_is_repeated_in_full():
    stopped = ga(shifted_sphere, BOUNDS, population=8, generations=5, seed=1,
                 callback=lambda generation, _: generation == 1)
    assert stopped.evaluations == 8 + 6 and "stopped by the callback" in stopped.message
    assert planned_evaluations(stopped) == 8 + 5 * 6           # the plan, not the stop
    assert repeat(stopped, shifted_sphere).evaluations == planned_evaluations(stopped)


def test_an_unknown_method_is_refused(runs):
    odd = dataclasses.replace(runs["ga"], method="simulated_annealing")
    says = (r"unknown search method 'simulated_annealing': expected one of "
            r"\['ga', 'harmony_search'\]")
    with pytest.raises(ValueError, match=says):
        planned_evaluations(odd)
    with pytest.raises(ValueError, match=says):
        repeat(odd, shifted_sphere)


@pytest.mark.parametrize("method, settings, says", [
    ("ga", {"population": 8, "elitism": 2}, r"the ga settings lack a count: 'generations'"),
    ("ga", {"population": "many", "generations": 3, "elitism": 2},
     "the ga settings lack a count: invalid literal"),
    ("harmony_search", {"memory_size": 5, "improvisations": None},
     "the harmony_search settings lack a count"),
])
def test_settings_without_a_count_are_refused_before_anything_runs(runs, method, settings,
                                                                  says):
    tampered = dataclasses.replace(runs[method], settings=settings)
    with pytest.raises(ValueError, match=says):
        planned_evaluations(tampered)


def test_tampered_settings_reach_the_optimisers_own_checks():
    result = ga(shifted_sphere, BOUNDS, population=8, generations=1, seed=0)
    tampered = dataclasses.replace(result, settings={**result.settings, "elitism": 8})
    with pytest.raises(ValueError, match="elitism must be >= 0 and <= 7"):
        repeat(tampered, shifted_sphere)
