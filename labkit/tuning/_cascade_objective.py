"""The batched cost of the lead-screw cascade's parameters, for the optimisers.

The same costs and tiers as :func:`labkit.tuning.pid_objective` (module notes of
:mod:`labkit.tuning._objectives`), on :func:`labkit.sim.simulate_cascade_batch`: one row per
candidate, columns :data:`labkit.controllers.COLUMNS` ``[kind]``.
"""

from __future__ import annotations

import numpy as np

from ..controllers import DEFAULT_BOUNDS, Cascade, default_template
from ..models import LeadScrewServo
from ..sim import CascadeResponse, simulate_cascade, simulate_cascade_batch
from ._objectives import BatchObjective, Evaluation, step_cost

__all__ = ["CascadeObjective", "cascade_objective"]


class CascadeObjective(BatchObjective):
    """A batched cost of cascade parameter rows: ``objective(X) -> costs`` (finite for all rows).

    Build it with :func:`cascade_objective`. Costs are tiered exactly as for
    :func:`labkit.tuning.pid_objective` (ok < ``UNSETTLED_COST`` < ``UNSTABLE_COST``, each
    ranked within its tier).

    Parameters
    ----------
    servo, t, r, cost, beta, kind, template, backlash, settle_fraction, bounds
        As for :func:`cascade_objective`.

    Attributes
    ----------
    names : tuple of str
        The columns of X (:data:`~labkit.controllers.COLUMNS` ``[kind]``).
    bounds : numpy.ndarray, shape (k, 2)
        Search bounds (:data:`~labkit.controllers.DEFAULT_BOUNDS` unless given).
    evaluations, calls : int
        Rows simulated and batched calls so far.
    servo, template, kind, backlash
        The settings.
    """

    def __init__(self, servo, t, r, *, cost, beta, kind, template, backlash, settle_fraction,
                 bounds):
        super().__init__(t, r, cost=cost, beta=beta, settle_fraction=settle_fraction,
                         where="cascade_objective")
        self.servo = servo
        if template is None:
            template = default_template("PID" if kind is None else kind)
        if not isinstance(template, Cascade):
            raise TypeError(f"template must be a labkit Cascade, got {type(template).__name__}")
        self.template = template if kind is None else template.as_kind(kind)
        self.kind = self.template.kind
        self.names = self.template.columns
        self.backlash = bool(backlash)
        self.bounds = self._check_bounds([DEFAULT_BOUNDS[c] for c in self.names]
                                         if bounds is None else bounds)

    def cascade(self, x) -> Cascade:
        """The template cascade with the parameters of one row ``x``.

        Parameters
        ----------
        x : array_like, shape (k,)
            One parameter row, columns :attr:`names`.

        Returns
        -------
        Cascade
        """
        return self.template.with_params(x)

    def evaluate(self, X) -> Evaluation:
        """Costs, status per row and the :class:`~labkit.sim.CascadeBatch` (in ``batch``).

        Counts the rows in :attr:`evaluations` and the call in :attr:`calls`.

        Parameters
        ----------
        X : array_like, shape (n, k)
            Parameter rows, columns :attr:`names`.

        Returns
        -------
        Evaluation
            ``effort`` and ``saturation`` are NaN (not computed); ``gains`` holds the
            parameter rows and ``batch`` the :class:`~labkit.sim.CascadeBatch`.
        """
        batch = simulate_cascade_batch(self.servo, self.template, X, self.t, self.r,
                                       backlash=self.backlash)
        self.calls += 1
        self.evaluations += len(batch)
        unstable = ~batch.stable | ~np.all(np.isfinite(batch.y), axis=1)
        Yc = np.where(unstable[:, None], 0.0, batch.y)
        base = np.atleast_1d(step_cost(self.t, Yc, self.r, self.cost, beta=self.beta))
        cost, status = self.tiers(batch.y, base, unstable)
        nothing = np.full(len(batch), np.nan)
        return Evaluation(cost, base, nothing, nothing, status, batch.params, batch)

    def response(self, x, label: str = "") -> CascadeResponse:
        """Simulate one row ``x`` for plotting (not counted in evaluations).

        Parameters
        ----------
        x : array_like, shape (k,)
            One parameter row, columns :attr:`names`.
        label : str
            Name for plots and tables; default the cascade's ``str``.

        Returns
        -------
        CascadeResponse
            Table position (in), drive command (V), speed and speed reference (in/s).
        """
        c = self.cascade(x)
        return simulate_cascade(self.servo, c, self.t, self.r, backlash=self.backlash,
                                label=label or str(c))

    def __repr__(self) -> str:
        return (f"CascadeObjective({self.cost!r}, kind={self.kind!r}, {self.evaluations} "
                "evaluations)")


def cascade_objective(servo: LeadScrewServo, t, r=7.0, *, cost: str = "eq20",
                      beta: float = 0.7, kind: str | None = None,
                      template: Cascade | None = None, backlash: bool = True,
                      settle_fraction: float = 0.9, bounds=None) -> CascadeObjective:
    """A batched objective over all cascade parameters, for :func:`labkit.tuning.harmony_search`.

    Parameters
    ----------
    servo : LeadScrewServo
    t : array_like
        Uniform time grid (s); long enough for good candidates to settle.
    r : float or array_like
        Position reference (inches); default the paper's 7-inch step.
    cost : {"eq20", "iae", "ise", "itae"}
        Step cost (see :mod:`labkit.tuning._objectives`); eq20 is the paper's.
    beta : float
        β of eq. 20.
    kind : {"PID", "NPID"}, optional
        Which parameters are searched (:data:`~labkit.controllers.COLUMNS`); default the
        template's kind, or "PID" without a template.
    template : Cascade, optional
        Structure (N, Ts, e_max, limits); default :func:`~labkit.controllers.default_template`.
    backlash, settle_fraction
        As for :func:`labkit.sim.simulate_cascade` and :func:`labkit.tuning.pid_objective`.
    bounds : array_like, shape (k, 2), optional
        Stored as ``objective.bounds``; default :data:`~labkit.controllers.DEFAULT_BOUNDS`.

    Returns
    -------
    CascadeObjective

    Examples
    --------
    >>> import numpy as np
    >>> from labkit.models import LeadScrewServo
    >>> f = cascade_objective(LeadScrewServo(), np.arange(0, 4, 1e-3), kind="PID")
    >>> f(f.bounds.mean(axis=1)[None]).shape
    (1,)
    """
    return CascadeObjective(servo, t, r, cost=cost, beta=beta, kind=kind, template=template,
                            backlash=backlash, settle_fraction=settle_fraction, bounds=bounds)
