"""Harmony search (HS), written out by hand to be read.

Harmony search is part of the lesson: students read this file to see how the
NPID gains of the lead-screw servomechanism paper were found, so it is plain
numpy rather than a call into a library. (SciPy has
``differential_evolution``, the yardstick in the tests and benchmarks, but no
harmony search and no GA; pyharmonysearch is pure Python, one candidate at a
time, and its pitch adjustment is a fraction of the distance to a bound, not
Geem's fixed bandwidth.)

It knows nothing of control. It minimises any *batched* objective
``f(X) -> costs`` (``X`` of shape (n, d), one candidate per row) inside box
bounds.

The method (Geem, Kim & Loganathan, 2001), in the words of its musical
metaphor — a *harmony* is a candidate, a *note* one of its parameters:

1. *Harmony memory* — ``memory_size`` random harmonies, uniform in the box.
2. *Improvise* a new harmony, note by note:

   - with probability ``hmcr`` (harmony memory considering rate) take the
     note from a randomly chosen harmony in memory, and then, with
     probability ``par`` (pitch adjusting rate), move it by
     ``bw · u``, ``u`` uniform in [−1, 1];
   - otherwise (probability 1 − ``hmcr``) play a random note, uniform
     between its bounds.

   A note pushed out of its bounds is clipped back onto the bound.
3. *Update the memory* — if the new harmony is better than the worst in
   memory, it replaces it.
4. Repeat from 2 for ``improvisations`` harmonies.

The bandwidth ``bw`` is fixed for the whole run, one value per parameter, as
in Geem's method. Here it is given as a *fraction of each parameter's range*:
``bw_j = bandwidth_j · (high_j − low_j)``; to use an absolute bandwidth ``b_j``
in the parameter's own unit, pass ``bandwidth = b_j / (high_j − low_j)``.

**Improved harmony search** (Mahdavi, Fesanghary & Damangir, 2007), on request:
a fixed PAR and bandwidth make Geem's method either explore well early or
refine well late, not both. Give ``par_final`` and ``bandwidth_final`` and the
g-th of the ``NI = improvisations`` harmonies (g = 0, 1, …) is improvised with

    PAR(g) = par + (par_final − par) · g / NI              (linear)
    bw(g)  = bandwidth · (bandwidth_final / bandwidth) ** (g / NI)   (exponential)

— wide, rare pitch steps first, then small, frequent ones: the same memory
consideration, pitch adjustment and update, only the two rates move. Without
``par_final`` and ``bandwidth_final`` (the default) the run is Geem's, with
fixed rates, draw for draw as before (the notebooks reproduce Geem's method).
Mahdavi et al. rise PAR from a small to a large value and shrink bw over
decades; on the benchmark's PID ITAE problem (memory 10, 1240 improvisations)
``par=0.3, par_final=0.9, bandwidth=0.2, bandwidth_final=1e-3`` took the median
best ITAE over seeds 0–19 from 1.002× scipy DE's median (Geem's rates) to
0.994×, and the worst seed from 1.068× to 1.043×; a final bandwidth of 3e-4 or
less, or a start of 0.1 or less, converged too early (worst seeds 1.15–2.8×).

**One deviation, for speed** (``batch``): classic HS improvises and evaluates
*one* harmony per iteration, so each improvisation sees the memory updated by
the one before. Here each iteration improvises ``batch`` harmonies from the
*same* memory, evaluates them in one objective call (labkit simulates many PID
loops at once), and then keeps the ``memory_size`` best of the old memory and
the new harmonies together — which is exactly step 3 applied to each new
harmony in turn. The only difference from classic HS is that harmonies of the
same batch do not learn from each other. ``batch=1`` *is* classic HS.

The batch sets how many objective calls the budget takes, and with a batched
simulator each call has a fixed cost: 1250 PID loops take 125 calls at the
default batch of 10 (the memory size), 50 at a batch of 25, and the second is
some 40 % faster (60 ms against 99 ms on the 2-core machine,
``benchmarks/bench_tuners.py``). A batch larger than the memory improvises more
harmonies from one memory than it holds, so the memory learns in fewer, larger
steps. On that benchmark's PID ITAE problem, over seeds
0–19 with the improved rates above, the median best ITAE is the same at both
batches (0.994× and 0.995× scipy DE's median, worst seeds 1.043× and 1.042×);
the smaller batch finds the narrow best basin more often (5 seeds of 20, 1).

References
----------
Z. W. Geem, J. H. Kim and G. V. Loganathan, "A new heuristic optimization
algorithm: harmony search", *Simulation* 76(2), 60–68, 2001.
M. Mahdavi, M. Fesanghary and E. Damangir, "An improved harmony search
algorithm for solving optimization problems", *Applied Mathematics and
Computation* 188, 1567–1579, 2007.
K. S. Lee and Z. W. Geem, "A new meta-heuristic algorithm for continuous
engineering optimization: harmony search theory and practice", *Computer
Methods in Applied Mechanics and Engineering* 194, 3902–3933, 2005.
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

__all__ = ["harmony_search"]


def harmony_search(objective: Objective, bounds, *, memory_size: int = 10, hmcr: float = 0.9,
                   par: float = 0.3, bandwidth=0.05, improvisations: int = 1250,
                   batch: int | None = None, seed: int = 0, par_final: float | None = None,
                   bandwidth_final=None, callback=None, progress: bool = False) -> OptimResult:
    """Minimise a batched objective in a box with Geem's harmony search.

    Parameters
    ----------
    objective : callable
        ``objective(X) -> costs``: ``X`` of shape (n, d), one harmony per row;
        returns ``n`` costs (lower is better). Called once for the initial
        memory and once per iteration with ``batch`` new harmonies. NaN or
        infinite costs (an unstable loop, say) rank as the worst.
    bounds : array_like, shape (d, 2)
        ``(low, high)`` of each parameter, finite, ``low < high``.
    memory_size : int
        Harmonies kept in memory (HMS, >= 1).
    hmcr : float
        Harmony memory considering rate, in [0, 1].
    par : float
        Pitch adjusting rate, in [0, 1] (applied to notes taken from memory); with
        ``par_final``, its value for the first improvisation.
    bandwidth : float or array_like, shape (d,)
        Pitch-adjustment bandwidth as a fraction of each parameter's range
        (high − low): one value for all, or one per parameter; fixed over the
        run unless ``bandwidth_final`` is given (then its first value, > 0). A pitch
        adjustment moves a note by up to ± bandwidth × range.
    improvisations : int
        New harmonies improvised and evaluated in all (>= 1), after the
        initial memory.
    batch : int, optional
        Harmonies improvised from the same memory and evaluated in one call
        per iteration (default ``memory_size``); ``batch=1`` is classic
        harmony search. The last batch is shortened so that exactly
        ``improvisations`` harmonies are evaluated.
    seed : int
        Seed of :func:`numpy.random.default_rng`; the same seed gives the same run.
    par_final : float, optional
        Improved harmony search: PAR grows linearly from ``par`` towards this value
        (in [0, 1]) over the improvisations. Default: PAR fixed (Geem's method).
    bandwidth_final : float or array_like, shape (d,), optional
        Improved harmony search: the bandwidth shrinks exponentially from
        ``bandwidth`` towards this value (> 0, a fraction of each range, one value or
        one per parameter) over the improvisations. Default: bandwidth fixed.
    callback : callable, optional
        ``callback(iteration, result_so_far)`` after each iteration
        (iteration 0 is the initial memory); returning True stops the search.
    progress : bool
        Show a progress bar when running in Jupyter (nothing elsewhere).

    Returns
    -------
    OptimResult
        ``evaluations = memory_size + improvisations``; ``history`` has one
        entry for the initial memory and one per iteration
        (``ceil(improvisations / batch)`` of them).

    Raises
    ------
    ValueError
        For bad bounds or arguments, an objective that does not return one cost
        per row, or one whose every cost in the initial memory is non-finite.

    Examples
    --------
    >>> import numpy as np
    >>> sphere = lambda X: np.sum((X - 0.5) ** 2, axis=1)
    >>> res = harmony_search(sphere, [(-2, 2), (-2, 2)], seed=1)
    >>> bool(res.cost < 1e-3)
    True
    """
    low, high = check_bounds(bounds)
    d = low.size
    memory_size = check.count("memory_size", memory_size, 1)
    hmcr = check_fraction("hmcr", hmcr)
    par = check_fraction("par", par)
    bandwidth = _check_bandwidth(bandwidth, d)
    improvisations = check.count("improvisations", improvisations, 1)
    batch = memory_size if batch is None else check.count("batch", batch, 1)
    seed = check.count("seed", seed, 0)
    if par_final is not None:
        par_final = check_fraction("par_final", par_final)
    if bandwidth_final is not None:
        bandwidth_final = _check_bandwidth(bandwidth_final, d, name="bandwidth_final")
        if not np.all((bandwidth > 0) & (bandwidth_final > 0)):
            raise ValueError("bandwidth and bandwidth_final must be > 0 for the exponential "
                             f"schedule, got {bandwidth} and {bandwidth_final}")
    settings = dict(memory_size=memory_size, hmcr=hmcr, par=par, bandwidth=bandwidth,
                    improvisations=improvisations, batch=batch, seed=seed)
    if par_final is not None:              # only when asked: Geem's runs record what they did
        settings["par_final"] = par_final
    if bandwidth_final is not None:
        settings["bandwidth_final"] = bandwidth_final
    search = Search(objective, low, high, seed=seed, method="harmony_search",
                    total=memory_size + improvisations, settings=settings, callback=callback,
                    progress=progress)

    rng = np.random.default_rng(seed)
    width = high - low
    bw = bandwidth * width

    # The improved method's rates for every harmony g = 0 … NI − 1 (None: Geem's, fixed).
    g = np.arange(improvisations)[:, None] / improvisations                # g / NI, (NI, 1)
    par_schedule = None if par_final is None else par + (par_final - par) * g
    bw_schedule = (None if bandwidth_final is None
                   else bw * (bandwidth_final / bandwidth) ** g)            # (NI, d)

    # 1. The harmony memory: random harmonies, evaluated in one call.
    memory = low + rng.random((memory_size, d)) * width
    cost = search.evaluate(memory)
    if search.record(cost):
        return search.result("stopped by the callback after the initial memory")

    done, iteration = 0, 0
    while done < improvisations:
        n = min(batch, improvisations - done)
        iteration += 1

        # 2. Improvise n harmonies from the current memory, note by note (with the
        #    improved method's schedules, each harmony g has its own PAR and bandwidth).
        par_g = par if par_schedule is None else par_schedule[done:done + n]
        bw_g = bw if bw_schedule is None else bw_schedule[done:done + n]
        from_memory = rng.random((n, d)) < hmcr
        which = rng.integers(0, memory_size, size=(n, d))      # a memory row for each note
        notes = memory[which, np.arange(d)]
        adjust = from_memory & (rng.random((n, d)) < par_g)
        notes = notes + adjust * rng.uniform(-1.0, 1.0, (n, d)) * bw_g
        random_notes = low + rng.random((n, d)) * width
        new = np.where(from_memory, notes, random_notes)
        new = np.clip(new, low, high)

        # 3. Update the memory: keep the memory_size best of old and new together
        #    (a stable sort keeps an old harmony over a new one of equal cost).
        new_cost = search.evaluate(new)
        pool, pool_cost = np.concatenate([memory, new]), np.concatenate([cost, new_cost])
        keep = np.argsort(pool_cost, kind="stable")[:memory_size]
        memory, cost = pool[keep], pool_cost[keep]
        done += n
        if search.record(cost):
            return search.result(f"stopped by the callback after {done} of {improvisations} "
                                 "improvisations")
    return search.result(f"finished {improvisations} improvisations "
                         f"({iteration} iterations of up to {batch})")


def _check_bandwidth(bandwidth, d: int, name: str = "bandwidth") -> np.ndarray:
    """The bandwidth as a (d,) array of fractions of the range, or raise ``ValueError``."""
    try:
        if (isinstance(bandwidth, str | bytes | bool)
                or np.asarray(bandwidth).dtype.kind not in "iuf"):
            raise TypeError  # "0.1" or True: not a number, though float() takes them
        bw = np.asarray(bandwidth, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or one number per parameter, got "
                         f"{bandwidth!r}") from None
    if bw.ndim == 0:
        bw = np.full(d, float(bw))
    if bw.shape != (d,):
        raise ValueError(f"{name} must be one number or {d} (one per parameter), got shape "
                         f"{bw.shape}")
    if not np.all(np.isfinite(bw) & (bw >= 0)):
        raise ValueError(f"{name} must be finite and >= 0 (a fraction of each parameter's "
                         f"range), got {bandwidth!r}")
    return bw
