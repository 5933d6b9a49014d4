"""What the optimisers return, and the bookkeeping both share.

:class:`OptimResult` is the answer of :func:`labkit.tuning.ga` and
:func:`labkit.tuning.harmony_search`: the best parameters, their cost,
the convergence history and how many evaluations it took, with a convergence
plot.

The rest is plumbing the two optimisers share so that each of them reads as
the method alone: checking the box bounds and the arguments, calling the
batched objective and counting its evaluations (a non-finite cost ranks as
the worst, ``+inf``), recording the history, and an optional progress bar.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = ["OptimResult"]

Objective = Callable[[np.ndarray], np.ndarray]


@dataclass
class OptimResult:
    """The outcome of a run of :func:`~labkit.tuning.ga` or
    :func:`~labkit.tuning.harmony_search`.

    Attributes
    ----------
    x : numpy.ndarray, shape (d,)
        The best parameters found (one value per row of ``bounds``).
    cost : float
        The objective's cost at ``x``: the lowest finite cost seen.
    history : dict of str → numpy.ndarray
        One entry per generation (GA) or iteration (harmony search), the
        first being the random initial population or memory:

        ``"evaluations"``, shape (k,)
            Objective evaluations used up to and including that entry.
        ``"best"``, shape (k,)
            Best cost so far (never increases).
        ``"mean"``, shape (k,)
            Mean of the finite costs in the population (GA) or harmony memory
            (HS) at that point; NaN where none is finite.
        ``"median"``, shape (k,)
            Their median: unlike the mean, not swamped by the large finite
            penalty an objective gives unstable candidates, so it is what
            :meth:`plot` draws.
        ``"x"``, shape (k, d)
            Best parameters so far.
    evaluations : int
        Objective evaluations in all (rows passed to the objective).
    seed : int
        The seed of :func:`numpy.random.default_rng`: the same seed and
        arguments give the same result.
    message : str
        How the run ended, and a warning when a parameter of ``x`` sits on one
        of its bounds (the optimum may lie beyond it).
    method : str
        ``"ga"`` or ``"harmony_search"``.
    settings : dict
        The run's arguments (``bounds`` and every keyword but the callback and the progress
        bar), so that :func:`labkit.tuning._repeat` can run it again: a grader counts the
        evaluations itself rather than trusting :attr:`evaluations`.
    """

    x: np.ndarray
    cost: float
    history: dict[str, np.ndarray] = field(repr=False)
    evaluations: int
    seed: int
    message: str
    method: str
    settings: dict = field(default_factory=dict, repr=False)

    @property
    def generations(self) -> int:
        """Number of history entries after the initial one (generations or iterations)."""
        return len(self.history["best"]) - 1

    def plot(self, ax=None, *, against: str = "generation"):
        """Convergence plot: best-so-far and median cost per generation (or iteration).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (to compare several runs on one axes); a new figure
            by default.
        against : {"generation", "evaluations"}
            The horizontal axis: generation (iteration for harmony search)
            number, or objective evaluations used — the fair axis when
            comparing a GA with a harmony search.

        Returns
        -------
        matplotlib.figure.Figure

        The cost axis is logarithmic when every plotted cost is positive; a
        new figure is titled with the best cost and the evaluations used.
        """
        from ..plots import figure

        if against not in ("generation", "evaluations"):
            raise ValueError(f"against must be 'generation' or 'evaluations', got {against!r}")
        new = ax is None
        if new:
            fig, axes = figure(figsize=(7, 4))
            ax = axes[0, 0]
        else:
            fig = ax.figure
        best, mean = self.history["best"], self.history["median"]
        if against == "evaluations":
            xs, xlabel = self.history["evaluations"], "objective evaluations"
        else:
            xs = np.arange(best.size)
            xlabel = "generation" if self.method == "ga" else "iteration"
        (line,) = ax.plot(xs, best, lw=2, label=f"{self.method}: best so far")
        ax.plot(xs, mean, "--", color=line.get_color(), lw=1.2,
                label=f"{self.method}: {'population' if self.method == 'ga' else 'memory'} median")
        shown = np.concatenate([best, mean[np.isfinite(mean)]])
        if shown.size and np.all(shown > 0):
            ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("cost")
        if new:  # on shared axes the title would describe one run only
            ax.set_title(f"{self.method}: best cost {self.cost:.4g} after {self.evaluations} "
                         "evaluations")
        ax.legend(loc="best")
        return fig


# ------------------------------------------------------------------ argument checks
def check_bounds(bounds) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(low, high)`` from box bounds of shape (d, 2), or raise ``ValueError``."""
    try:
        b = np.asarray(bounds, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("bounds must be a (d, 2) array of (low, high) pairs, one per "
                         f"parameter, got {bounds!r}") from None
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise ValueError("bounds must have shape (d, 2): one (low, high) pair per parameter, "
                         f"got shape {b.shape}")
    bad = np.argwhere(~np.isfinite(b))
    if bad.size:
        i, j = bad[0]
        raise ValueError(f"bounds[{i}] has a non-finite {('low', 'high')[j]}: {b[i, j]} "
                         "(the search needs a finite box)")
    bad = np.flatnonzero(b[:, 0] >= b[:, 1])
    if bad.size:
        i = bad[0]
        raise ValueError(f"bounds[{i}] must have low < high, got ({b[i, 0]:g}, {b[i, 1]:g})")
    return b[:, 0].copy(), b[:, 1].copy()


def check_fraction(name: str, value) -> float:
    """Return ``value`` as a float in [0, 1] (a probability), or raise ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number in [0, 1], got {value!r}")
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {value}")
    return value


def check_callable(name: str, value) -> None:
    if value is not None and not callable(value):
        raise ValueError(f"{name} must be callable or None, got {type(value).__name__}")


def on_bound_note(x: np.ndarray, low: np.ndarray, high: np.ndarray) -> str:
    """A sentence naming the parameters of ``x`` that sit on a bound, or ''."""
    tol = 1e-6 * (high - low)  # within a millionth of the range counts as on the bound
    notes = [f"x[{j}] = {x[j]:.6g} is at its {'lower' if x[j] - low[j] <= tol[j] else 'upper'} "
             "bound" for j in range(x.size)
             if x[j] - low[j] <= tol[j] or high[j] - x[j] <= tol[j]]
    if not notes:
        return ""
    return "; " + ", ".join(notes) + " (the optimum may lie beyond: widen the bounds if allowed)"


# ----------------------------------------------------------------- the search record
class Search:
    """Counted evaluation of the batched objective and the record of one run.

    Each optimiser creates one, calls :meth:`evaluate` with a whole
    population (one objective call), :meth:`record` once per generation, and
    :meth:`result` at the end.
    """

    def __init__(self, objective: Objective, low: np.ndarray, high: np.ndarray, *, seed: int,
                 method: str, total: int, settings: dict, callback=None,
                 progress: bool = False):
        if not callable(objective):
            raise ValueError(f"objective must be callable, got {type(objective).__name__}")
        check_callable("callback", callback)
        self.objective, self.low, self.high = objective, low, high
        self.seed, self.method, self.callback = seed, method, callback
        self.settings = {"bounds": np.column_stack([low, high]), **settings}
        self.evaluations = 0
        self.best_x = np.full(low.size, np.nan)
        self.best_cost = np.inf
        self._hist: dict[str, list] = {"evaluations": [], "best": [], "mean": [], "median": [],
                                       "x": []}
        self._bar = _progress_bar(total, method) if progress else None

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        """Costs of the rows of ``X`` from one objective call; non-finite costs become +inf.

        Raises ``ValueError`` if the objective does not return one cost per row,
        or if no finite cost has been seen once this batch is evaluated.
        """
        n = X.shape[0]
        costs = self.objective(X.copy())  # a copy: an objective that edits X cannot hurt us
        try:
            costs = np.asarray(costs, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("the objective must return an array of costs (numbers), got "
                             f"{type(costs).__name__}") from None
        if costs.shape != (n,):
            raise ValueError(f"the objective must return one cost per row of X: X had shape "
                             f"{X.shape}, so costs of shape ({n},) were expected, got "
                             f"{costs.shape}")
        self.evaluations += n
        costs = np.where(np.isfinite(costs), costs, np.inf)  # NaN and ±inf rank as the worst
        i = int(np.argmin(costs))
        if costs[i] < self.best_cost:
            self.best_cost, self.best_x = float(costs[i]), X[i].copy()
        if not np.isfinite(self.best_cost):
            raise ValueError(f"the objective returned no finite cost for any of the {n} "
                             f"candidates ({self.method}, seed {self.seed}): every one was NaN "
                             "or infinite. Check the objective, or narrow the bounds to where "
                             "it is defined (for a controller: where the loop is stable).")
        return costs

    def record(self, pool_costs: np.ndarray) -> bool:
        """Append one history entry; call the callback. True if the callback asks to stop."""
        finite = pool_costs[np.isfinite(pool_costs)]
        self._hist["evaluations"].append(self.evaluations)
        self._hist["best"].append(self.best_cost)
        self._hist["mean"].append(float(finite.mean()) if finite.size else np.nan)
        self._hist["median"].append(float(np.median(finite)) if finite.size else np.nan)
        self._hist["x"].append(self.best_x.copy())
        if self._bar is not None:
            self._bar.update(self.evaluations)
        if self.callback is None:
            return False
        generation = len(self._hist["best"]) - 1
        return bool(self.callback(generation, self.result("running")))

    def result(self, message: str) -> OptimResult:
        if self._bar is not None and message != "running":
            self._bar.close()
        history = {k: np.array(v, dtype=float) for k, v in self._hist.items()}
        history["evaluations"] = history["evaluations"].astype(int)
        history["x"] = history["x"].reshape(-1, self.low.size)
        if message != "running":
            message += on_bound_note(self.best_x, self.low, self.high)
        return OptimResult(self.best_x.copy(), self.best_cost, history, self.evaluations,
                           self.seed, message, self.method, dict(self.settings))


def _progress_bar(total: int, method: str):
    """An ipywidgets progress bar when running under IPython/Jupyter, else None."""
    try:
        from IPython import get_ipython
        if get_ipython() is None:
            return None
        import ipywidgets
        from IPython.display import display
    except ImportError:
        return None
    return _Bar(ipywidgets, display, total, method)


class _Bar:
    """An ``IntProgress`` counting evaluations, redrawn at most ~100 times per run."""

    def __init__(self, ipywidgets, display, total: int, method: str):
        self.widget = ipywidgets.IntProgress(value=0, min=0, max=max(total, 1),
                                             description=method, bar_style="info")
        self.step = max(total // 100, 1)
        self.shown = 0
        display(self.widget)

    def update(self, evaluations: int) -> None:
        if evaluations - self.shown >= self.step:
            self.widget.value = self.shown = evaluations

    def close(self) -> None:
        self.widget.value = self.widget.max
        self.widget.bar_style = "success"
