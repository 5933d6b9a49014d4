"""PID tuning by GA and harmony search: labkit vs pygad, pyharmonysearch and scipy's DE.

Task: the PID gains (kp, ki, kd) of the data-driven paper's motor loop,
1000/(s²+11s+1010) with a derivative filter N = 100 rad/s, minimising the ITAE
of a unit step over 10 s at 10 ms, kp ∈ [0, 100], ki ∈ [0, 120], kd ∈ [0, 10],
on the paper's budget of 50 × 25 = 1250 cost evaluations. Every method gets the
same labkit evaluator (``closed_loop_batch(...).integral_errors()["itae"]``,
inf for an unstable loop); peers, side by side in one run:

* ``labkit.tuning.ga`` — population 50, 25 generations (50 + 25 × 48 = 1250);
* ``labkit.tuning.harmony_search`` — memory 10 + 1240 improvisations,
  10 per batch; and classic (``batch=1``, one harmony per call);
* ``pygad.GA`` 3.9 — 50 × 25, tournament 3, 2 elites, with labkit's batched
  evaluator (``fitness_batch_size=50``) and one candidate per call; its cache
  skips children identical to a parent, so it uses 1015–1103 evaluations;
* ``pyharmonysearch.HarmonySearch(objective).run()`` — memory 10, 1240
  improvisations; it is sequential, so the evaluator gets one candidate per
  call (its ``harmony_search()`` would start a multiprocessing pool);
* ``scipy.optimize.differential_evolution`` — vectorised, popsize 17 (51 per
  generation), 23 generations: 1224 evaluations, polish off.

Prints, per method: wall time (median and p95 of repeats, seed 0), the
evaluations it used, its best ITAE (seed 0, and the median over seeds 0–4:
the cost landscape has a narrow best basin, ITAE 2.74e-4 near kp ≈ 0.11, and
broad local ones near 7.3e-4 and 7.9e-4, so one seed is luck), the optimiser's
own time (the same run on a trivial cost), and ratios.
Aim: labkit's GA and HS each under 0.1 s for the 1250 evaluations, faster than
pygad and pyharmonysearch even when those get labkit's batched evaluator, and
within 5 % of DE's cost.
Run: ``make bench`` or ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_tuners.py``.
"""

from __future__ import annotations

import random
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from _timing import summary, timed
from scipy.optimize import differential_evolution

from labkit.controllers import PID
from labkit.models import DCMotor
from labkit.sim import closed_loop_batch
from labkit.tuning import ga, harmony_search

try:
    import pygad
except ImportError as exc:        # the peers are optional: say why a row is missing
    pygad, PYGAD_WHY = None, str(exc)
try:
    from pyharmonysearch import HarmonySearch, ObjectiveFunctionInterface
except ImportError as exc:
    HarmonySearch, ObjectiveFunctionInterface, PYHS_WHY = None, object, str(exc)

MOTOR = DCMotor.preset("datadriven_pmdc")      # speed_tf() = 1000/(s²+11s+1010)
T = np.arange(1000) * 0.01
TEMPLATE = PID(0, 0, 0, N=100.0)
BOUNDS = np.array([[0.0, 100.0], [0.0, 120.0], [0.0, 10.0]])
POPULATION, GENERATIONS, MEMORY = 50, 25, 10
BUDGET = POPULATION * GENERATIONS              # 1250
SEEDS = range(5)


def itae(X: np.ndarray) -> np.ndarray:
    """labkit's batched evaluator: ITAE per gain row, inf for an unstable loop."""
    return closed_loop_batch(MOTOR, TEMPLATE, X, T, r=1.0).integral_errors()["itae"]


def trivial(X: np.ndarray) -> np.ndarray:
    """A cost that costs nothing, to time the optimisers' own work."""
    return np.sum((X / BOUNDS[:, 1] - 0.3) ** 2, axis=1)


class Counted:
    """The evaluator with a count of the candidates it was given (and, optionally, the calls)."""

    def __init__(self, cost: Callable[[np.ndarray], np.ndarray], keep: bool = False):
        self.cost, self.n, self.calls = cost, 0, [] if keep else None

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        self.n += X.shape[0]
        if self.calls is not None:
            self.calls.append(X.copy())
        return self.cost(X)


def evaluator_alone(run) -> float:
    """Seconds the evaluator alone takes for the exact calls ``run`` makes (seed 0)."""
    rec = Counted(itae, keep=True)
    run(rec, 0)
    return float(np.median(timed(lambda: [itae(X) for X in rec.calls], repeats=7, warmup=1)))


@dataclass
class Outcome:
    cost: float
    x: np.ndarray
    evaluations: int


# ------------------------------------------------------------------------ the runs
def labkit_ga(cost, seed=0) -> Outcome:
    f = Counted(cost)
    res = ga(f, BOUNDS, population=POPULATION, generations=GENERATIONS, seed=seed)
    return Outcome(res.cost, res.x, f.n)


def labkit_hs(cost, seed=0, batch=None) -> Outcome:
    f = Counted(cost)
    res = harmony_search(f, BOUNDS, memory_size=MEMORY, improvisations=BUDGET - MEMORY,
                         batch=batch, seed=seed)
    return Outcome(res.cost, res.x, f.n)


def labkit_hs_classic(cost, seed=0) -> Outcome:
    return labkit_hs(cost, seed, batch=1)


def _pygad(cost, seed, batched: bool) -> Outcome:
    f = Counted(cost)
    if batched:
        def fitness(_ga, solutions, _idx):          # a (batch, 3) array → one fitness each
            return list(-f(solutions))              # pygad maximises
    else:
        def fitness(_ga, solution, _idx):
            return float(-f(solution)[0])
    run = pygad.GA(num_generations=GENERATIONS, sol_per_pop=POPULATION, num_genes=3,
                   num_parents_mating=POPULATION // 2, fitness_func=fitness,
                   fitness_batch_size=POPULATION if batched else None,
                   gene_space=[{"low": lo, "high": hi} for lo, hi in BOUNDS],
                   parent_selection_type="tournament", K_tournament=3, keep_elitism=2,
                   crossover_type="scattered", crossover_probability=0.9,
                   mutation_type="random", mutation_probability=1 / 3,
                   random_seed=seed, suppress_warnings=True)
    run.run()
    x, fit, _ = run.best_solution(run.last_generation_fitness)
    return Outcome(-float(fit), np.asarray(x, float), f.n)


def pygad_batched(cost, seed=0) -> Outcome:
    return _pygad(cost, seed, batched=True)


def pygad_per_candidate(cost, seed=0) -> Outcome:
    return _pygad(cost, seed, batched=False)


class _PyHSObjective(ObjectiveFunctionInterface):
    """pyharmonysearch's objective interface around the evaluator, one harmony per call."""

    def __init__(self, f, seed):
        self.f, self.seed = f, seed

    def get_fitness(self, vector):
        return float(self.f(np.asarray(vector, dtype=float)[None])[0])

    def get_value(self, i, j=None):
        return random.uniform(BOUNDS[i, 0], BOUNDS[i, 1])

    def get_lower_bound(self, i):
        return BOUNDS[i, 0]

    def get_upper_bound(self, i):
        return BOUNDS[i, 1]

    def is_variable(self, i):
        return True

    def is_discrete(self, i):
        return False

    def get_num_parameters(self):
        return 3

    def use_random_seed(self):
        return True

    def get_random_seed(self):
        return self.seed

    def get_max_imp(self):
        return BUDGET - MEMORY

    def get_hmcr(self):
        return 0.9

    def get_par(self):
        return 0.3

    def get_hms(self):
        return MEMORY

    def get_mpap(self):                 # its pitch step: a fraction of the distance to a bound
        return 0.05

    def maximize(self):
        return False


def pyharmonysearch(cost, seed=0) -> Outcome:
    f = Counted(cost)
    x, best, _memory, _history = HarmonySearch(_PyHSObjective(f, seed)).run()
    return Outcome(float(best), np.asarray(x, float), f.n)


def scipy_de(cost, seed=0) -> Outcome:
    f = Counted(cost)
    with warnings.catch_warnings():                 # 'vectorized' forces updating='deferred'
        warnings.simplefilter("ignore", UserWarning)
        res = differential_evolution(lambda x: f(x.T), BOUNDS, vectorized=True, popsize=17,
                                     maxiter=23, polish=False, seed=seed, tol=0.0)
    return Outcome(float(res.fun), res.x, f.n)


# --------------------------------------------------------------------------- main
def methods() -> dict[str, tuple[Callable, int]]:
    """name → (run, timing repeats); peers that are not installed are left out."""
    table = {
        "labkit ga (batched, 26 calls)": (labkit_ga, 15),
        "labkit harmony_search (batch 10)": (labkit_hs, 15),
        "labkit harmony_search classic (batch 1)": (labkit_hs_classic, 5),
    }
    if pygad is not None:
        table["pygad, labkit's batched evaluator"] = (pygad_batched, 7)
        table["pygad, one candidate per call"] = (pygad_per_candidate, 3)
    if HarmonySearch is not None:
        table["pyharmonysearch .run(), one per call"] = (pyharmonysearch, 3)
    table["scipy differential_evolution (vect.)"] = (scipy_de, 15)
    return table


def main() -> None:
    print(__doc__.splitlines()[0])
    if pygad is None:
        print(f"  pygad skipped: {PYGAD_WHY} (`make bench` installs benchmarks/peers.txt)")
    if HarmonySearch is None:
        print(f"  pyharmonysearch skipped: {PYHS_WHY} (`make bench` installs "
              "benchmarks/peers.txt)")
    X = np.tile(BOUNDS.mean(axis=1), (POPULATION, 1))
    sim_time = np.median(timed(lambda: itae(X), repeats=30))
    one_time = np.median(timed(lambda: itae(X[:1]), repeats=30))
    print(f"budget {BUDGET} evaluations; labkit's evaluator: {sim_time * 1e3:.2f} ms for "
          f"{POPULATION} candidates in one call, {one_time * 1e3:.2f} ms for one")

    times, overhead, first, medians = {}, {}, {}, {}
    for name, (run, repeats) in methods().items():
        try:
            first[name] = run(itae, 0)
            times[name] = timed(lambda run=run: run(itae, 0), repeats=repeats, warmup=1)
            overhead[name] = np.median(timed(lambda run=run: run(trivial, 0),
                                             repeats=repeats, warmup=1))
            medians[name] = (first[name].cost if name.endswith("one candidate per call")
                             else float(np.median([run(itae, s).cost for s in SEEDS])))
        except Exception as exc:  # a peer that breaks is reported, not fatal
            print(f"  {name}: skipped, it failed to run: {type(exc).__name__}: {exc}")
            for d in (times, overhead, first, medians):
                d.pop(name, None)

    de = "scipy differential_evolution (vect.)"
    print(f"\n  {'method':40s} {'wall time (seed 0)':>36s} {'evals':>6s} "
          f"{'ITAE seed 0':>12s} {'median 0–4':>11s} {'vs DE':>6s} {'own time':>9s}")
    for name in times:
        o = first[name]
        print(f"  {name:40s} {summary(times[name])} {o.evaluations:6d} {o.cost:12.4e} "
              f"{medians[name]:11.4e} {medians[name] / medians[de]:6.3f} "
              f"{overhead[name] * 1e3:6.1f} ms")
    print("  (median 0–4: best ITAE over seeds 0–4; per-candidate pygad follows the same "
          "path as batched pygad, so its seed-0 cost is shown)")

    print()
    print("  wall time of each peer as a multiple of labkit's (> 1: labkit is faster)")
    print(f"  {'':40s} {'÷ labkit ga':>12s} {'÷ labkit hs':>12s}")
    t_ga = np.median(times["labkit ga (batched, 26 calls)"])
    t_hs = np.median(times["labkit harmony_search (batch 10)"])
    for name in times:
        if not name.startswith("labkit"):
            t = np.median(times[name])
            print(f"  {name:40s} {t / t_ga:11.1f}× {t / t_hs:11.1f}×")
    sim_ga, sim_hs = evaluator_alone(labkit_ga), evaluator_alone(labkit_hs)
    print(f"\n  aim: GA and HS under 100 ms for {BUDGET} evaluations: measured GA "
          f"{t_ga * 1e3:.1f} ms, HS {t_hs * 1e3:.1f} ms, of which the evaluator alone (their "
          f"exact calls replayed) takes {sim_ga * 1e3:.1f} ms (26 calls) and {sim_hs * 1e3:.1f} "
          "ms (125 calls)")
    print(f"  aim: within 5 % of DE's cost (median over seeds: GA "
          f"{medians['labkit ga (batched, 26 calls)'] / medians[de]:.3f}×, HS "
          f"{medians['labkit harmony_search (batch 10)'] / medians[de]:.3f}× DE's)")


if __name__ == "__main__":
    main()
