"""labkit.tuning.harmony_search, the hand-written harmony search: its draws, counts, the
classic one-at-a-time method and search quality (the problems are tests/tuning/problems.py's;
what both optimisers share is test_result.py's)."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.tuning import harmony_search
from tests.tuning.problems import SHIFT, Recorder, rosenbrock, run_de, shifted_sphere

OPTIMISERS = {"hs": lambda f, b, **kw: harmony_search(f, b, **kw)}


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


def test_harmony_search_batches_and_counts():
    rec = Recorder(shifted_sphere)
    res = harmony_search(rec, [(-5, 5)] * 2, memory_size=8, improvisations=45, seed=1)
    assert [c.shape[0] for c in rec.calls] == [8] + [8] * 5 + [5]   # last batch shortened
    assert res.evaluations == 8 + 45
    assert len(res.history["best"]) == 1 + 6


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


# -------------------------------------------------------------------- validation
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
