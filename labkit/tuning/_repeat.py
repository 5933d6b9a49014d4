"""Run a recorded search again: what a grader does to count a search's evaluations itself.

An :class:`~labkit.tuning.OptimResult` records its run's arguments (:attr:`~labkit.tuning.
OptimResult.settings`); the same arguments and seed give the same run, so repeating it on the
grader's own objective checks the claimed search and counts its cost where the student
cannot reach.
"""

from __future__ import annotations

from ._ga import ga
from ._harmony import harmony_search
from ._result import OptimResult

__all__ = ["repeat", "planned_evaluations"]

_METHODS = {"ga": ga, "harmony_search": harmony_search}


def planned_evaluations(result: OptimResult) -> int:
    """Objective evaluations the run of ``result``'s settings makes (without a callback that
    stops it early), computed from the settings alone, before running anything.

    Parameters
    ----------
    result : OptimResult
        A result of :func:`~labkit.tuning._ga` or :func:`~labkit.tuning.harmony_search`.

    Returns
    -------
    int
        ``population + generations·(population − elitism)`` for the GA,
        ``memory_size + improvisations`` for harmony search.

    Raises
    ------
    ValueError
        For a method other than ``"ga"``/``"harmony_search"`` or settings missing a count.
    """
    s = result.settings
    try:
        if result.method == "ga":
            population = int(s["population"])
            return population + int(s["generations"]) * (population - int(s["elitism"]))
        if result.method == "harmony_search":
            return int(s["memory_size"]) + int(s["improvisations"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"the {result.method} settings lack a count: {exc}") from None
    raise ValueError(f"unknown search method {result.method!r}: expected one of "
                     f"{sorted(_METHODS)}")


def repeat(result: OptimResult, objective) -> OptimResult:
    """Run the search ``result`` records again, on ``objective``.

    Parameters
    ----------
    result : OptimResult
        A result of :func:`~labkit.tuning._ga` or :func:`~labkit.tuning.harmony_search`.
    objective : callable
        The batched objective to search (the grader's own).

    Returns
    -------
    OptimResult
        The new run: equal to ``result`` when ``objective`` is the one it searched.
    """
    if result.method not in _METHODS:
        raise ValueError(f"unknown search method {result.method!r}: expected one of "
                         f"{sorted(_METHODS)}")
    settings = dict(result.settings)
    bounds = settings.pop("bounds")
    return _METHODS[result.method](objective, bounds, **settings)
