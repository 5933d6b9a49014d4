"""A real-coded genetic algorithm (GA), written out by hand to be read.

The GA is part of the lesson: notebook students read this file to see what
"tuning PID gains with a GA" does, step by step, so it is plain numpy rather
than a call into a library. (SciPy has ``differential_evolution``, a close
cousin used as the yardstick in the tests and benchmarks, but no GA and no
harmony search.)

It knows nothing of control. It minimises any *batched* objective
``f(X) -> costs``, where ``X`` has one candidate per row (shape (n, d)) and
``costs`` one number per row, inside box bounds. Evaluating a whole
generation in one call is what makes it fast: labkit's
:func:`~labkit.sim.closed_loop_batch` simulates 50 PID loops at once in a few
milliseconds.

The method, as in the GA-tuning papers of the course (population 50 and 25
generations with an ITAE cost in the data-driven PMDC paper; tournament
selection with elitism in the separately-excited DC motor paper):

1. *Initial population* — ``population`` candidates drawn uniformly in the box.
2. *Elitism* — the ``elitism`` best candidates pass unchanged to the next
   generation (their costs are known, so they are not evaluated again).
3. *Tournament selection* — each parent is the best of ``tournament``
   candidates drawn at random (Goldberg & Deb, 1991): better candidates
   have more children, but not only the best breed.
4. *Blend crossover (BLX-α)* — with probability ``crossover`` a pair of
   parents has two children, each gene drawn uniformly from the parents'
   interval widened by ``alpha`` times its length on both sides (Eshelman &
   Schaffer, 1993); otherwise the children are copies of the parents.
5. *Gaussian mutation* — each gene of a child, with probability ``mutation``
   (default 1/d: one gene per child on average), gets a normal step of
   standard deviation ``sigma`` × (high − low).
6. *Bounds* — a gene pushed outside its bounds is clipped back onto the bound
   (not reflected): it keeps the search able to sit exactly on a bound, which is
   where PID tuning optima often are (the integral gain runs to its upper limit
   unless an effort penalty stops it).
7. Repeat from 2 for ``generations`` generations.

References
----------
D. E. Goldberg, *Genetic Algorithms in Search, Optimization and Machine
Learning*, Addison-Wesley, 1989.
D. E. Goldberg and K. Deb, "A comparative analysis of selection schemes used in
genetic algorithms", *Foundations of Genetic Algorithms* 1, 69–93, 1991.
L. J. Eshelman and J. D. Schaffer, "Real-coded genetic algorithms and
interval-schemata", *Foundations of Genetic Algorithms* 2, 187–202, 1993.
T. Bäck, "Optimal mutation rates in genetic search", *Proc. 5th International
Conference on Genetic Algorithms*, 2–8, 1993 (the 1/d mutation rate).
"""

from __future__ import annotations

import numpy as np

from .._base import validate as check
from ._result import (
    Objective,
    OptimResult,
    Search,
    check_bounds,
    check_fraction,
)

__all__ = ["ga"]


def ga(objective: Objective, bounds, *, population: int = 50, generations: int = 25,
       seed: int = 0, elitism: int = 2, tournament: int = 3, crossover: float = 0.9,
       mutation: float | None = None, sigma: float = 0.1, alpha: float = 0.5, callback=None,
       progress: bool = False) -> OptimResult:
    """Minimise a batched objective in a box with a real-coded genetic algorithm.

    Parameters
    ----------
    objective : callable
        ``objective(X) -> costs``: ``X`` of shape (n, d), one candidate per row;
        returns ``n`` costs (lower is better). Called once per generation with
        the whole new population. NaN or infinite costs (an unstable loop, say)
        rank as the worst.
    bounds : array_like, shape (d, 2)
        ``(low, high)`` of each parameter, finite, ``low < high``.
    population : int
        Candidates per generation (>= 2). Default 50, as in the data-driven
        PMDC paper.
    generations : int
        Generations bred after the random initial population (>= 1). Default 25.
    seed : int
        Seed of :func:`numpy.random.default_rng`; the same seed gives the same run.
    elitism : int
        Best candidates copied unchanged into each new generation
        (0 <= elitism < population).
    tournament : int
        Tournament size: each parent is the best of this many random candidates
        (1 = no selection pressure; 1 <= tournament <= population).
    crossover : float
        Probability that a pair of parents is recombined (BLX-α) rather than copied.
    mutation : float, optional
        Probability that each gene of a child is mutated. Default ``1/d``
        (one mutated gene per child on average, the classic rule of Mühlenbein
        and of Bäck): 1/3 for PID gains. On the PID ITAE problem of the tests,
        1/3 found the narrow best basin in 12 of 20 seeds, 0.1 in 6.
    sigma : float
        Standard deviation of a mutation step, as a fraction of each
        parameter's range (high − low).
    alpha : float
        BLX-α widening of the parents' interval (0 = children between the
        parents; 0.5, the usual choice, keeps the spread of the population).
    callback : callable, optional
        ``callback(generation, result_so_far)`` after each generation
        (generation 0 is the initial population); ``result_so_far`` is an
        :class:`OptimResult`. Returning True stops the search.
    progress : bool
        Show a progress bar when running in Jupyter (nothing elsewhere).

    Returns
    -------
    OptimResult
        ``history`` has ``generations + 1`` entries (the initial population
        first). ``evaluations = population + generations × (population −
        elitism)``: the elites are not evaluated again. With the defaults that
        is 50 + 25 × 48 = 1250, the same as 50 × 25.

    Raises
    ------
    ValueError
        For bad bounds or arguments, an objective that does not return one cost
        per row, or one whose every cost in the initial population is
        non-finite.

    Examples
    --------
    >>> import numpy as np
    >>> sphere = lambda X: np.sum((X - 0.5) ** 2, axis=1)
    >>> res = ga(sphere, [(-2, 2), (-2, 2)], seed=1)
    >>> bool(res.cost < 1e-3)
    True
    """
    low, high = check_bounds(bounds)
    population = check.count("population", population, 2)
    generations = check.count("generations", generations, 1)
    seed = check.count("seed", seed, 0)
    elitism = check.count("elitism", elitism, 0, population - 1)
    tournament = check.count("tournament", tournament, 1, population)
    crossover = check_fraction("crossover", crossover)
    mutation = 1.0 / low.size if mutation is None else check_fraction("mutation", mutation)
    sigma = check.nonnegative("sigma", sigma, where="ga")
    alpha = check.nonnegative("alpha", alpha, where="ga")
    n_children = population - elitism
    total = population + generations * n_children
    settings = dict(population=population, generations=generations, seed=seed,
                    elitism=elitism, tournament=tournament, crossover=crossover,
                    mutation=mutation, sigma=sigma, alpha=alpha)
    search = Search(objective, low, high, seed=seed, method="ga", total=total,
                    settings=settings, callback=callback, progress=progress)

    rng = np.random.default_rng(seed)
    width = high - low
    d = low.size

    # 1. The initial population, uniform in the box, evaluated in one call.
    pop = low + rng.random((population, d)) * width
    cost = search.evaluate(pop)
    if search.record(cost):
        return search.result("stopped by the callback after the initial population")

    n_pairs = (n_children + 1) // 2
    for generation in range(1, generations + 1):
        # 2. Elitism: the best `elitism` candidates survive unchanged.
        order = np.argsort(cost, kind="stable")
        elites, elite_cost = pop[order[:elitism]], cost[order[:elitism]]

        # 3. Tournament selection: 2 parents per pair, each the best of `tournament` picks.
        entrants = rng.integers(0, population, size=(2 * n_pairs, tournament))
        winners = entrants[np.arange(2 * n_pairs), np.argmin(cost[entrants], axis=1)]
        mum, dad = pop[winners[0::2]], pop[winners[1::2]]

        # 4. BLX-α crossover: genes uniform in [min − α·I, max + α·I], I = |mum − dad|.
        lo, hi = np.minimum(mum, dad), np.maximum(mum, dad)
        spread = alpha * (hi - lo)
        lo, hi = lo - spread, hi + spread
        blend = rng.random((2, n_pairs, d))
        recombine = (rng.random(n_pairs) < crossover)[:, None]
        child_a = np.where(recombine, lo + blend[0] * (hi - lo), mum)
        child_b = np.where(recombine, lo + blend[1] * (hi - lo), dad)
        children = np.concatenate([child_a, child_b])[:n_children]

        # 5. Gaussian mutation, scaled by each parameter's range.
        mutate = rng.random(children.shape) < mutation
        children = children + mutate * rng.normal(0.0, 1.0, children.shape) * (sigma * width)

        # 6. Back into the box (clipped onto the bounds).
        children = np.clip(children, low, high)

        # The new generation: elites + children; only the children are evaluated.
        child_cost = search.evaluate(children)
        pop = np.concatenate([elites, children])
        cost = np.concatenate([elite_cost, child_cost])
        if search.record(cost):
            return search.result(f"stopped by the callback after generation {generation} "
                                 f"of {generations}")
    return search.result(f"finished {generations} generations of {population}")
