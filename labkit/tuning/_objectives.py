"""Cost functions that turn PID gains into one number each, for the optimisers.

:func:`pid_objective` builds a batched objective: a callable taking a
population ``X`` (one candidate per row) and returning one cost per row from
*one* :func:`labkit.sim.closed_loop_batch` call. :func:`labkit.tuning._ga` and
:func:`labkit.tuning.harmony_search` minimise it.

Costs (:func:`step_cost`)
-------------------------
With e = r − y over the record (trapezoidal rule, t measured from ``t[0]``):

``"iae"``   ∫|e| dt          ``"ise"``   ∫e² dt          ``"itae"``  ∫t·|e| dt

``"eq20"``  the denominator of eq. 20 of the NPID servomechanism paper,

    D = (1 − e^{−β})(Mp + ess) + e^{−β}(ts − tr),

whose reciprocal f = 1/D the paper *maximises*; the objective *minimises* D.
Mp is the overshoot as a fraction of the output's step (overshoot % / 100),
ess = |r_final − y_final| as a fraction of the reference step |r_final| (the
loop starts at rest), ts the 2 % settling time and tr the 10–90 % rise time in
seconds — all by the conventions of :func:`labkit.metrics.step_metrics` with
y_final the last sample. β weighs overshoot and steady-state error against
speed: the two weights are equal at β = ln 2 ≈ 0.69; the paper sets β > 0.7
to reduce overshoot and steady-state error, β < 0.7 to shorten rise and
settling. :func:`eq20_score` gives f itself, for tables.

Penalties (added to the cost)
-----------------------------
``effort_weight·∫u² dt`` (control effort) and ``saturation_weight·(fraction of
the time the controller output is at a limit)``.

Candidates that fail
--------------------
An optimiser must be able to rank every candidate, so the objective never
raises or returns NaN/inf for a bad one. Costs are tiered:

* a loop that is stable and settles: its cost (capped at ``UNSETTLED_COST/2``);
* stable but not settled within the record (for a constant reference: it is
  not inside the 2 % band of its last value over the last
  ``1 − settle_fraction`` of the record, or never reaches 90 % of it, or does
  not move): ``UNSETTLED_COST + 1000·IAE/(IAE + T·|r|)``, so the one with less
  error still ranks better;
* unstable (the simulator's verdict): ``UNSTABLE_COST + 1000·q``, q in [0, 1]:
  q = ½ + ½(1 − t_div/T) when the output passed 100× the reference (or
  overflowed) at t_div, so a loop that diverges later ranks better; for one
  that has not got that far within the record, q = ½·max|y|/(100·|r|).

Here T is the record length.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from .._base import validate as check
from ..controllers import PID
from ..metrics import StepMetrics, integral_errors, step_metrics_batch
from ..models import DCMotor
from ..sim import BatchResponse, LoopPlant, Response, closed_loop, closed_loop_batch

__all__ = ["COSTS", "STRUCTURES", "UNSETTLED_COST", "UNSTABLE_COST", "step_cost",
           "eq20_score", "eq20_weights", "BatchObjective", "Objective", "Evaluation",
           "pid_objective"]

COSTS = ("iae", "ise", "itae", "eq20")
STRUCTURES: dict[str, tuple[str, ...]] = {
    "PID": ("kp", "ki", "kd"), "PI": ("kp", "ki"), "PD": ("kp", "kd"), "P": ("kp",)}
"""Controller structure → the decision variables (columns of X), in order."""

UNSETTLED_COST = 1e9
"""Base cost of a stable candidate that does not settle within the record."""
UNSTABLE_COST = 1e12
"""Base cost of an unstable candidate."""
_RANK_SPAN = 1e3      # ranking term added to the base cost spans [0, _RANK_SPAN]
_DIVERGED = 100.0     # |y| beyond this many reference scales counts as diverged


def eq20_weights(beta: float) -> tuple[float, float]:
    """Weights (on Mp + ess, on ts − tr) of eq. 20: (1 − e^{−β}, e^{−β}).

    Parameters
    ----------
    beta : float
        Weighting parameter β >= 0 (see the module notes).

    Returns
    -------
    (float, float)
        The weight on overshoot plus steady-state error, and the weight on ts − tr;
        they sum to 1.

    Raises
    ------
    ValueError
        If ``beta`` is not a finite number >= 0.
    """
    b = check.finite("beta", beta, where="eq20")
    if b < 0:
        raise ValueError(f"beta must be >= 0, got {b}")
    w = math.exp(-b)
    return 1.0 - w, w


def eq20_score(metrics: StepMetrics, beta: float = 0.7, *, step: float | None = None) -> float:
    """The paper's objective f = 1/((1 − e^{−β})(Mp + ess) + e^{−β}(ts − tr)), to maximise.

    Parameters
    ----------
    metrics : StepMetrics
        Step metrics computed with the reference (so the steady-state error is known).
    beta : float
        Weighting parameter β >= 0 (see the module notes).
    step : float, optional
        Reference step size, for ess as a fraction; default
        ``y_final + steady_state_error`` (= r_final, a loop starting from 0).

    Returns
    -------
    float
        f in 1/s-like units (the denominator mixes fractions and seconds, as in
        the paper); ``inf`` for a perfect response, 0 if it never rises or settles.
    """
    if not isinstance(metrics, StepMetrics):
        raise TypeError(f"metrics must be a labkit StepMetrics, got {type(metrics).__name__}")
    sse = metrics.steady_state_error
    if not math.isfinite(sse):
        raise ValueError("eq20 needs the steady-state error: compute the metrics with the "
                         "reference, step_metrics(t, y, r)")
    ref = metrics.y_final + sse if step is None else check.finite("step", step)
    if ref == 0:
        raise ValueError("eq20 needs a nonzero reference step")
    w1, w2 = eq20_weights(beta)
    den = (w1 * (metrics.overshoot / 100 + abs(sse / ref))
           + w2 * (metrics.settling_time - metrics.rise_time))
    if not math.isfinite(den):
        return 0.0
    return math.inf if den == 0 else 1.0 / den


def step_cost(t, y, r=1.0, kind: str = "itae", *, beta: float = 0.7) -> np.ndarray | float:
    """Cost of step responses: IAE, ISE, ITAE or the eq. 20 denominator (see module notes).

    Parameters
    ----------
    t : array_like, shape (n_t,)
        Uniform or not, increasing times (s); the step is at ``t[0]``.
    y : array_like, shape (n_t,) or (n, n_t)
        One response or one per row.
    r : float or array_like, shape (n_t,)
        Reference.
    kind : {"iae", "ise", "itae", "eq20"}
    beta : float
        β of eq. 20 (only for ``"eq20"``).

    Returns
    -------
    float or numpy.ndarray, shape (n,)
        The raw cost: ``inf`` for a row with non-finite samples, or (eq20) one
        that never rises, never settles or has no step. :func:`pid_objective`
        turns those into finite ranked penalties.

    Raises
    ------
    ValueError
        If the arrays are malformed, ``kind`` is unknown or ``beta`` is not a finite
        number >= 0 (checked whatever the kind), each named.
    """
    check.nonnegative("beta", beta, where="step_cost")
    t = check.time_vector(t)
    Y = np.asarray(y, dtype=float)
    single = Y.ndim == 1
    Y = np.atleast_2d(Y)
    if Y.ndim != 2 or Y.shape[1] != t.size:
        raise ValueError(f"y must have shape ({t.size},) or (n, {t.size}), got "
                         f"{np.shape(y)}")
    r = check.signal("r", r, t.size)
    kind = _cost_kind(kind)
    bad = ~np.all(np.isfinite(Y), axis=1)
    Yc = np.where(bad[:, None], 0.0, Y)
    if kind == "eq20":
        out = _eq20(t, Yc, r, beta)
    else:
        out = integral_errors(t, r - Yc)[kind]
    out = np.where(bad, np.inf, out)
    return float(out[0]) if single else out


def _eq20(t, Y, r, beta):
    w1, w2 = eq20_weights(beta)
    ref = float(r[-1])
    if ref == 0:
        raise ValueError("the eq20 cost needs a nonzero reference step (r[-1] = 0)")
    m = step_metrics_batch(t, Y)
    ess = np.abs(r[-1] - Y[:, -1]) / abs(ref)
    with np.errstate(invalid="ignore"):
        den = w1 * (m["overshoot"] / 100 + ess) + w2 * (m["settling_time"] - m["rise_time"])
    return np.where(np.isfinite(den), den, np.inf)


def _cost_kind(kind: str) -> str:
    k = str(kind).lower()
    if k not in COSTS:
        raise ValueError(f"cost must be one of {', '.join(repr(c) for c in COSTS)}, "
                         f"got {kind!r}")
    return k


# ------------------------------------------------------------------ objective
@dataclass
class Evaluation:
    """Everything one objective call computed, per candidate row.

    Attributes
    ----------
    cost : numpy.ndarray, shape (n,)
        The total (what the objective returns).
    base : numpy.ndarray
        The step cost alone (``inf`` where undefined).
    effort : numpy.ndarray
        ∫u² dt per row (plant-input unit² · s); NaN for unstable rows, and for every row of
        a cascade objective (which has no effort term).
    saturation : numpy.ndarray
        Fraction of the time (0–1) the controller output is at a limit; NaN for a cascade
        objective.
    status : numpy.ndarray of str
        ``"ok"``, ``"unsettled"`` or ``"unstable"``.
    gains : numpy.ndarray, shape (n, 3) or (n, k)
        What was simulated: the (kp, ki, kd) of a PID objective; a cascade objective's
        parameter rows, columns its ``names``.
    batch : BatchResponse or CascadeBatch
        The simulated responses.
    """

    cost: np.ndarray
    base: np.ndarray
    effort: np.ndarray
    saturation: np.ndarray
    status: np.ndarray
    gains: np.ndarray
    batch: BatchResponse


class BatchObjective(ABC):
    """What every batched objective shares: ``objective(X) -> costs``, tiered and finite.

    Subclasses (:class:`Objective` for a PID on a plant, :class:`~labkit.tuning.CascadeObjective`
    for the lead-screw cascade) simulate a batch in :meth:`evaluate`; this class checks the
    common settings and turns simulated responses into the tiered costs of the module notes
    (:meth:`tiers`).

    Parameters
    ----------
    t : array_like
        Uniform time grid (s) of the step test, at least 3 samples.
    r : float or array_like
        Reference, a constant or one value per sample of ``t``.
    cost : {"iae", "ise", "itae", "eq20"}
        The step cost (module notes).
    beta : float
        β of eq. 20.
    settle_fraction : float
        In (0, 1]: with a constant reference, a stable candidate not settled by this
        fraction of the record is "unsettled".
    where : str
        The name of the function that builds the objective, for the error messages.

    Attributes
    ----------
    names : tuple of str
        The decision variables, one per column of X.
    bounds : numpy.ndarray, shape (k, 2) or None
        Search bounds.
    evaluations, calls : int
        Rows simulated and batched calls so far.
    """

    names: tuple[str, ...] = ()

    def __init__(self, t, r, *, cost: str, beta: float, settle_fraction: float, where: str):
        self.t = check.time_vector(t, min_len=3)
        check.uniform_step(self.t)
        self.r = check.signal("r", r, self.t.size)
        self.cost = _cost_kind(cost)
        self.beta = check.finite("beta", beta, where=where)
        eq20_weights(self.beta)
        self.settle_fraction = check.positive("settle_fraction", settle_fraction, where=where)
        if self.settle_fraction > 1:
            raise ValueError(f"settle_fraction must be in (0, 1], got {settle_fraction}")
        if self.cost == "eq20" and self.r[-1] == 0:
            raise ValueError("the eq20 cost needs a nonzero reference step (r[-1] = 0)")
        self.bounds = None
        self.evaluations = 0
        self.calls = 0
        self._step = bool(np.all(self.r == self.r[0]))

    @property
    def dim(self) -> int:
        """Number of decision variables (columns of X)."""
        return len(self.names)

    def __call__(self, X) -> np.ndarray | float:
        """Costs: shape (n,) for X of shape (n, k); a float for one candidate of shape (k,).

        Parameters
        ----------
        X : array_like, shape (n, k) or (k,)
            Candidates, one per row, columns :attr:`names`.

        Returns
        -------
        numpy.ndarray, shape (n,), or float
            The cost of each candidate, finite (tiered as in the module notes); a float for
            one candidate given as a 1-D row.
        """
        single = np.ndim(X) == 1
        cost = self.evaluate(X).cost
        return float(cost[0]) if single else cost

    @abstractmethod
    def evaluate(self, X):
        """Simulate the candidates ``X`` and cost them (an :class:`Evaluation`-like result).

        Subclasses implement it; :meth:`__call__` returns its ``cost``.

        Parameters
        ----------
        X : array_like, shape (n, k) or (k,)
            Candidates, one per row, columns :attr:`names`.

        Returns
        -------
        Evaluation
            Costs, their parts and status per row, and the simulated batch.
        """

    def tiers(self, y: np.ndarray, total: np.ndarray, unstable: np.ndarray):
        """(cost, status) per row from the simulated outputs ``y``, the raw costs ``total``
        and the unstable rows: the tiers of the module notes.

        Parameters
        ----------
        y : numpy.ndarray, shape (n, n_t)
            Simulated outputs, one row per candidate (NaN allowed in unstable rows).
        total : numpy.ndarray, shape (n,)
            Raw cost per row (step cost plus penalties; ``inf`` where undefined).
        unstable : numpy.ndarray of bool, shape (n,)
            The rows the simulator found unstable (or with non-finite samples).

        Returns
        -------
        cost : numpy.ndarray, shape (n,)
            Finite tiered costs: ok < ``UNSETTLED_COST`` < ``UNSTABLE_COST``.
        status : numpy.ndarray of str, shape (n,)
            ``"ok"``, ``"unsettled"`` or ``"unstable"``.
        """
        t, r = self.t, self.r
        T = float(t[-1] - t[0])
        scale = max(float(np.max(np.abs(r))), 1e-12)
        Yc = np.where(unstable[:, None], 0.0, y)
        iae = integral_errors(t, r - Yc)["iae"]
        unsettled = ~unstable & (~np.isfinite(total) | self._not_settled(Yc))
        cost = np.minimum(total, 0.5 * UNSETTLED_COST)
        cost = np.where(unsettled, UNSETTLED_COST + _RANK_SPAN * iae / (iae + T * scale), cost)
        cost = np.where(unstable, UNSTABLE_COST + _RANK_SPAN * self._early(y, scale), cost)
        status = np.where(unstable, "unstable", np.where(unsettled, "unsettled", "ok"))
        return cost, status

    def _not_settled(self, Y: np.ndarray) -> np.ndarray:
        if not self._step:
            return np.zeros(Y.shape[0], bool)   # a tracking reference: no settling test
        m = step_metrics_batch(self.t, Y)
        rise, settle = m["rise_time"], m["settling_time"]
        limit = self.settle_fraction * (self.t[-1] - self.t[0])
        return ~np.isfinite(rise) | ~np.isfinite(settle) | (settle > limit)

    def _early(self, y: np.ndarray, scale: float) -> np.ndarray:
        """Ranking term in [0, 1] for unstable rows: larger = diverged earlier (see notes)."""
        t = self.t
        level = _DIVERGED * scale
        with np.errstate(invalid="ignore"):
            gone = ~(np.abs(y) <= level)
        passed = gone.any(axis=1)
        k = np.argmax(gone, axis=1)
        T = t[-1] - t[0]
        after = 0.5 + 0.5 * (1.0 - (t[k] - t[0]) / T)
        peak = np.nanmax(np.where(np.isfinite(y), np.abs(y), 0.0), axis=1)
        before = 0.5 * np.minimum(peak / level, 1.0)
        return np.where(passed, after, before)

    def _check_bounds(self, bounds) -> np.ndarray:
        b = np.asarray(bounds, dtype=float)
        if b.shape != (self.dim, 2):
            raise ValueError(f"bounds must have shape ({self.dim}, 2): (low, high) for each of "
                             f"{', '.join(self.names)}; got {b.shape}")
        if not np.all(np.isfinite(b)) or np.any(b[:, 0] >= b[:, 1]):
            raise ValueError(f"bounds must be finite with low < high, got {b.tolist()}")
        return b


class Objective(BatchObjective):
    """A batched PID cost: ``objective(X) -> costs``; build it with :func:`pid_objective`.

    Parameters
    ----------
    plant, t, r, cost, structure, template, beta, effort_weight, saturation_weight
        As for :func:`pid_objective`.
    method, output, settle_fraction, bounds
        As for :func:`pid_objective`.

    Attributes
    ----------
    names : tuple of str
        The decision variables, one per column of X (e.g. ``("kp", "ki", "kd")``).
    bounds : numpy.ndarray, shape (k, 2) or None
        Bounds given to :func:`pid_objective` (a suggestion for the optimiser).
    evaluations : int
        Number of candidates simulated so far (rows, over all calls).
    calls : int
        Number of batched calls so far.
    plant, t, r, cost, structure, template, beta, effort_weight, saturation_weight
        The settings.
    """

    def __init__(self, plant, t, r, *, cost, structure, template, beta, effort_weight,
                 saturation_weight, method, output, settle_fraction, bounds):
        super().__init__(t, r, cost=cost, beta=beta, settle_fraction=settle_fraction,
                         where="pid_objective")
        self._plant = plant
        # the plant's state-space adapter, made once, not at every evaluation (a search's
        # 1000 evaluations spent 6 % of their time converting the same plant)
        self._loop = LoopPlant.of(plant, output)
        key = str(structure).upper()
        if key not in STRUCTURES:
            raise ValueError(f"structure must be one of {', '.join(STRUCTURES)}, got "
                             f"{structure!r}")
        self.structure = key
        self.names = STRUCTURES[key]
        if template is None:
            template = PID(0.0, 0.0, 0.0, N=100.0)
        if not isinstance(template, PID):
            raise TypeError(f"template must be a labkit PID, got {type(template).__name__}")
        self.template = template
        self.effort_weight = check.nonnegative("effort_weight", effort_weight,
                                               where="pid_objective")
        self.saturation_weight = check.nonnegative("saturation_weight", saturation_weight,
                                                   where="pid_objective")
        self.method, self.output = method, output
        self._limits = self._find_limits()
        if self.saturation_weight > 0 and self._limits == (None, None):
            raise ValueError("saturation_weight needs a limit to be at: give the template "
                             "PID u_min/u_max, or a DCMotor with v_max")
        self.bounds = None if bounds is None else self._check_bounds(bounds)
        # Simulate one do-nothing candidate now, so a bad plant/method fails here, not
        # inside an optimiser.
        closed_loop_batch(self._loop, template, np.zeros((1, 3)), self.t, self.r,
                          output=output, method=method)

    @property
    def plant(self):
        """The plant the candidates are simulated on (fixed when the objective is made)."""
        return self._plant

    # -- mapping ---------------------------------------------------------------
    def gains(self, X) -> np.ndarray:
        """(kp, ki, kd) rows for the candidates ``X`` (shape (n, k) or (k,)).

        Parameters
        ----------
        X : array_like, shape (n, k) or (k,)
            Candidates, columns :attr:`names`.

        Returns
        -------
        numpy.ndarray, shape (n, 3)
            The gains; those not in the structure are 0.

        Raises
        ------
        ValueError
            If ``X`` has the wrong number of columns or a non-finite value.
        """
        X = check.rows("X", X, self.names, what=self.structure)
        G = np.zeros((X.shape[0], 3))
        for j, name in enumerate(self.names):
            G[:, ("kp", "ki", "kd").index(name)] = X[:, j]
        return G

    def pid(self, x) -> PID:
        """The template controller with the gains of one candidate ``x`` (shape (k,)).

        Parameters
        ----------
        x : array_like, shape (k,)
            One candidate, columns :attr:`names`.

        Returns
        -------
        PID
            The template (N, Ts, limits, anti-windup) with those gains.
        """
        kp, ki, kd = self.gains(np.asarray(x, float).reshape(1, -1))[0]
        return self.template.with_gains(kp, ki, kd)

    # -- evaluation ------------------------------------------------------------
    def evaluate(self, X) -> Evaluation:
        """Costs with their parts (step cost, effort, saturation, status) and the responses.

        Counts the rows in :attr:`evaluations` and the call in :attr:`calls`.

        Parameters
        ----------
        X : array_like, shape (n, k) or (k,)
            Candidates, one per row, columns :attr:`names`.

        Returns
        -------
        Evaluation
        """
        G = self.gains(X)
        batch = closed_loop_batch(self._loop, self.template, G, self.t, self.r,
                                  output=self.output, method=self.method)
        self.calls += 1
        self.evaluations += G.shape[0]
        t, r, y, u = batch.t, batch.r, batch.y, batch.u
        finite = np.all(np.isfinite(y), axis=1) & np.all(np.isfinite(u), axis=1)
        unstable = ~batch.stable | ~finite
        Yc = np.where(unstable[:, None], 0.0, y)
        Uc = np.where(unstable[:, None], 0.0, u)
        base = step_cost(t, Yc, r, self.cost, beta=self.beta)
        base = np.atleast_1d(base)
        tau = t - t[0]
        effort = np.trapezoid(Uc * Uc, tau, axis=1)
        saturation = self._saturation(Uc)
        total = base + self.effort_weight * effort + self.saturation_weight * saturation
        cost, status = self.tiers(y, total, unstable)
        effort = np.where(unstable, np.nan, effort)
        return Evaluation(cost, base, effort, saturation, status, G, batch)

    def response(self, x, label: str = "") -> Response:
        """Simulate one candidate ``x`` (shape (k,)) for plotting (not counted in evaluations).

        Parameters
        ----------
        x : array_like, shape (k,)
            One candidate, columns :attr:`names`.
        label : str
            Name for plots and tables; default the controller's ``str``.

        Returns
        -------
        Response
            The closed loop on the objective's plant, grid and reference.
        """
        pid = self.pid(x)
        return closed_loop(self.plant, pid, self.t, self.r, output=self.output,
                           method=self.method, label=label or str(pid))

    # -- parts -----------------------------------------------------------------
    def _find_limits(self):
        lo, hi = self.template.u_min, self.template.u_max
        if lo is None and hi is None and isinstance(self.plant, DCMotor) and \
                self.plant.v_max is not None:
            lo, hi = -self.plant.v_max, self.plant.v_max
        return lo, hi

    def _saturation(self, U: np.ndarray) -> np.ndarray:
        lo, hi = self._limits
        at = np.zeros(U.shape, bool)
        if hi is not None:
            at |= U >= hi - 1e-9 * max(1.0, abs(hi))
        if lo is not None:
            at |= U <= lo + 1e-9 * max(1.0, abs(lo))
        return at.mean(axis=1)

    def __repr__(self) -> str:
        return (f"Objective({self.cost!r}, structure={self.structure!r}, "
                f"template={self.template}, {self.evaluations} evaluations)")


def pid_objective(plant, t, r=1.0, *, cost: str = "itae", structure: str = "PID",
                  template: PID | None = None, beta: float = 0.7, effort_weight: float = 0.0,
                  saturation_weight: float = 0.0, method: str = "auto", output: str = "speed",
                  settle_fraction: float = 0.9, bounds=None) -> Objective:
    """A batched cost of PID gains on a plant, for :func:`labkit.tuning._ga` and friends.

    Parameters
    ----------
    plant : DCMotor, control.TransferFunction, control.StateSpace or identified model
        As for :func:`labkit.sim.closed_loop`.
    t : array_like
        Uniform time grid (s) of the step test; long enough for good candidates
        to settle well before its end (see ``settle_fraction``).
    r : float or array_like
        Reference (default a unit step).
    cost : {"iae", "ise", "itae", "eq20"}
        The step cost; see the module notes (``"eq20"`` is the denominator of
        the NPID paper's eq. 20, minimised).
    structure : {"PID", "PI", "PD", "P"}
        Which gains the columns of X are: ``(kp, ki, kd)``, ``(kp, ki)``,
        ``(kp, kd)`` or ``(kp,)``; the others are 0.
    template : PID, optional
        Controller structure (derivative filter N, sample time Ts, output
        limits, anti-windup); its gains are ignored. Default
        ``PID(0, 0, 0, N=100.0)``: a continuous PID whose derivative is filtered
        at 100 rad/s.
    beta : float
        β of eq. 20 (>= 0).
    effort_weight : float
        Weight of ∫u² dt (per plant-input unit² · s).
    saturation_weight : float
        Weight of the fraction of the time (0–1) the controller output sits at a
        limit (the template's u_min/u_max, else a DCMotor's ±v_max).
    method, output
        As for :func:`labkit.sim.closed_loop_batch`.
    settle_fraction : float
        With a constant reference, a stable candidate that has not settled by
        this fraction of the record gets the "unsettled" penalty.
    bounds : array_like, shape (k, 2), optional
        Suggested (low, high) per variable, stored as ``objective.bounds``.

    Returns
    -------
    Objective
        ``objective(X)`` with X of shape (n, k) → costs of shape (n,), from one
        batched simulation; finite for every candidate (see the module notes).

    Examples
    --------
    >>> from labkit.models import DCMotor
    >>> import numpy as np
    >>> f = pid_objective(DCMotor.preset("datadriven_pmdc"), np.linspace(0, 2, 2001),
    ...                   structure="PI")
    >>> f(np.array([[1.0, 20.0], [2.0, 40.0]])).shape
    (2,)
    """
    return Objective(plant, t, r, cost=cost, structure=structure, template=template, beta=beta,
                     effort_weight=effort_weight, saturation_weight=saturation_weight,
                     method=method, output=output, settle_fraction=settle_fraction,
                     bounds=bounds)
