"""Cascade position control of the lead-screw table: an outer PD/NPD on position, inner PID/NPID.

The loop of the servomechanism paper (its Fig. 10 and Table 3)::

    r ─▶(+)─ e_x ─▶ outer (PD/NPD) ─ v_ref ─▶(+)─ e_v ─▶ inner (PID/NPID) ─ u ─▶ servo ─┬─▶ x
         ▲−                         [limited]   ▲−                           [±5 V]     │ v
         │                                       └──────────────────────────────────────┤
         └──────────────────────────────────────────────────────────────────────────────┘

Units (the paper works in inches)
---------------------------------
* position x and reference r: **inches** of table travel;
* speed v and the speed reference v_ref: **in/s** (the nut speed, screw speed
  × screw ratio; the lead screw of :class:`~labkit.models.LeadScrewServo`
  gives about 6 in/s at full drive);
* u: the drive command in volts (±5 V).

So the outer controller's gains are in (in/s)/in, its limits ``u_min/u_max``
are the speed-reference limits in in/s, and the inner controller's gains are
in V/(in/s), its limits in volts (the drive clips at ±5 V in any case). The
outer controller has no integral (ki = 0, as in the paper); both controllers
are sampled at the same ``Ts``, updating on the same tick: the outer first,
then the inner with the new speed reference, their output held until the next
tick.

The plant is the reduced nonlinear model of :class:`LeadScrewServo` —
``servo.as_motor()`` (drive limit, dead zone, Coulomb and static friction)
stepped exactly on the time grid by :meth:`DCMotor.discretize` — with the
table following the nut through the backlash dead band (``backlash=True``),
and the table position fed back. The speed fed back is the screw speed (a
tachometer or the encoder's differentiated count), exact: no quantisation.

Batched runs (:func:`simulate_cascade_batch`, the tuners' hot path) take one
parameter set per row; the columns are :data:`COLUMNS` ``[kind]``:

``"PID"``   (outer kp, outer kd, inner kp, inner ki, inner kd)
``"NPID"``  (outer kp, outer kd, outer w1, outer w3,
            inner kp, inner ki, inner kd, inner w1, inner w2, inner w3)

Everything else (N, Ts, e_max, limits, anti-windup) comes from a template
:class:`Cascade`. As in :mod:`labkit.sim`, a run whose position or speed
blows up is flagged ``stable = False`` with a message, and its samples from the
divergence on are NaN. A run that stays bounded but never settles (a limit
cycle) is stable here; :func:`cascade_objective` ranks it as "unsettled".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _validate as check
from .controllers import npid_update
from .controllers.cascade import (
    _FULL,
    COLUMNS,
    DEFAULT_BOUNDS,
    Cascade,
    _to_npid,
    default_template,
)
from .metrics import integral_errors
from .models.leadscrew import INCH, LeadScrewServo
from .sim import Response, _mask_diverged
from .tuning.objectives import (
    _RANK_SPAN,
    UNSETTLED_COST,
    UNSTABLE_COST,
    Objective,
    _cost_kind,
    _row_metrics,
    eq20_weights,
    step_cost,
)

__all__ = ["Cascade", "CascadeResponse", "CascadeBatch", "CascadeObjective", "COLUMNS",
           "DEFAULT_BOUNDS", "simulate_cascade", "simulate_cascade_batch", "cascade_objective",
           "default_template"]

_DIVERGED = 1e6


# ----------------------------------------------------------------- responses
@dataclass
class CascadeResponse(Response):
    """A :class:`labkit.sim.Response` (y = table position in inches, u = drive command in V).

    Extra attributes
    ----------------
    speed : numpy.ndarray
        The measured speed (in/s) fed to the inner loop.
    speed_ref : numpy.ndarray
        The outer controller's output, the speed reference (in/s).
    """

    speed: np.ndarray | None = None
    speed_ref: np.ndarray | None = None


@dataclass
class CascadeBatch:
    """Cascade runs for many parameter rows (see :func:`simulate_cascade_batch`).

    ``y``, ``u``, ``speed``, ``speed_ref`` have shape (n, n_t); ``params`` is
    (n, k) with columns ``columns``; ``stable`` and ``messages`` are per row.
    """

    t: np.ndarray
    r: np.ndarray
    params: np.ndarray
    columns: tuple[str, ...]
    y: np.ndarray
    u: np.ndarray
    speed: np.ndarray
    speed_ref: np.ndarray
    stable: np.ndarray
    messages: list[str] = field(default_factory=list)
    template: Cascade | None = None

    def __len__(self) -> int:
        return self.y.shape[0]

    def response(self, i: int, label: str = "") -> CascadeResponse:
        """Row ``i`` as a :class:`CascadeResponse`."""
        if not label:
            label = ", ".join(f"{c}={v:.4g}" for c, v in zip(self.columns, self.params[i],
                                                              strict=True))
        return CascadeResponse(self.t, self.r, self.y[i], self.u[i], bool(self.stable[i]),
                               self.messages[i], label, "table position (in)",
                               "drive command u (V)", self.speed[i], self.speed_ref[i])


# ---------------------------------------------------------------- simulators
def simulate_cascade(servo: LeadScrewServo, cascade: Cascade, t, r=7.0, *,
                     backlash: bool = True, label: str = "") -> CascadeResponse:
    """Simulate the cascade position loop on the reduced nonlinear lead-screw model.

    Parameters
    ----------
    servo : LeadScrewServo
    cascade : Cascade
        Controllers in the units of the module notes (inches, in/s, volts).
    t : array_like
        Uniform time grid (s) starting at the step; ``cascade.Ts`` must be a
        whole number of its steps.
    r : float or array_like
        Position reference (inches); default a 7-inch step, the paper's test.
    backlash : bool
        Let the table follow the nut through the servo's backlash.
    label : str
        Name for plots and tables.

    Returns
    -------
    CascadeResponse
        y the table position (in), u the drive command (V), plus ``speed`` and
        ``speed_ref`` (in/s).
    """
    if not isinstance(cascade, Cascade):
        raise TypeError(f"cascade must be a labkit Cascade, got {type(cascade).__name__}")
    batch = simulate_cascade_batch(servo, cascade, cascade.params()[None], t, r,
                                   backlash=backlash)
    return batch.response(0, label or str(cascade))


def simulate_cascade_batch(servo: LeadScrewServo, template: Cascade, params, t, r=7.0, *,
                           backlash: bool = True) -> CascadeBatch:
    """Simulate the cascade for many parameter rows at once (every row in each numpy op).

    Parameters
    ----------
    servo, t, r, backlash
        As for :func:`simulate_cascade`.
    template : Cascade
        Structure (N, Ts, e_max, limits, anti-windup); its gains are ignored.
    params : array_like, shape (n, k)
        One row per candidate, columns :data:`COLUMNS` ``[template.kind]``
        (5 for a PID cascade, 10 for an NPID one; see the module notes).

    Returns
    -------
    CascadeBatch
    """
    if not isinstance(servo, LeadScrewServo):
        raise TypeError(f"servo must be a labkit LeadScrewServo, got {type(servo).__name__}")
    if not isinstance(template, Cascade):
        raise TypeError(f"template must be a labkit Cascade, got {type(template).__name__}")
    t = check.time_vector(t)
    dt = check.uniform_step(t)
    r = check.signal("r", r, t.size)
    columns = template.columns
    P = check.rows("params", params, columns, what=f"a {template.kind} cascade")
    for j, name in enumerate(columns):
        if name.split("_")[1].startswith("w") and np.any(P[:, j] < 0):
            raise ValueError(f"{name} must be >= 0 (Kn = cosh(w·e)), got {P[:, j].min()}")
    ts = template.Ts
    ratio = ts / dt
    hold = int(round(ratio))
    if hold < 1 or abs(ratio - hold) > 1e-6 * ratio:
        raise ValueError(f"the cascade's Ts = {ts:g} s must be a whole number of time steps "
                         f"(dt = {dt:g} s); choose t with a step that divides Ts")
    full = np.zeros((P.shape[0], len(_FULL)))
    for j, name in enumerate(columns):
        full[:, _FULL.index(name)] = P[:, j]
    y, u, v, vr, stable, msgs = _run(servo, template, full, t, dt, hold, r, backlash)
    return CascadeBatch(t, r, P, columns, y, u, v, vr, stable, msgs, template)


def _run(servo, template, full, t, dt, hold, r, backlash):
    n, K = full.shape[0], t.size
    ts = template.Ts
    o, i = _to_npid(template.outer), _to_npid(template.inner)
    okp, okd, ow1, ow3, ikp, iki, ikd, iw1, iw2, iw3 = full.T
    oa, oc1 = o.with_gains(0.0, 0.0, 1.0).discretization(ts)
    ia, ic1 = i.with_gains(0.0, 0.0, 1.0).discretization(ts)
    oc, ic = okd * oc1, ikd * ic1
    so, si = o.initial_state((n,)), i.initial_state((n,))
    motor = servo.as_motor()
    step = motor.discretize(dt)
    to_in = servo.screw_ratio / INCH          # inches of travel per screw radian
    half = servo.backlash / INCH / 2 if backlash else 0.0
    x = np.zeros((n, 3))
    stuck = np.full(n, motor.static > 0)
    table = np.zeros(n)
    y, u_out, v_out, vr_out = (np.empty((n, K)) for _ in range(4))
    u, vref = np.zeros(n), np.zeros(n)
    stable = np.ones(n, bool)
    msgs = [""] * n
    alive = np.ones(n, bool)
    scale = _DIVERGED * max(1.0, float(np.max(np.abs(r))))
    with np.errstate(all="ignore"):
        for k in range(K):
            speed = x[:, 1] * to_in
            y[:, k], v_out[:, k] = table, speed
            if k % hold == 0:
                vref = npid_update(so, r[k] - table, okp, 0.0, ts, oa, oc, ow1, 0.0, ow3,
                                   o.e_max, o.u_min, o.u_max, o.anti_windup)
                u = npid_update(si, vref - speed, ikp, iki, ts, ia, ic, iw1, iw2, iw3,
                                i.e_max, i.u_min, i.u_max, i.anti_windup)
            u_out[:, k], vr_out[:, k] = u, vref
            x, stuck = step.step(x, motor.drive(u), stuck)
            nut = x[:, 2] * to_in
            table = np.clip(table, nut - half, nut + half) if half else nut
            blown = alive & ~((np.abs(table) < scale) & (np.abs(speed) < scale))
            if blown.any():
                alive &= ~blown
                x[blown], table[blown] = 0.0, 0.0
                for j in np.flatnonzero(blown):
                    stable[j] = False
                    msgs[j] = (f"the loop diverged: position or speed passed {scale:.3g} at "
                               f"t = {t[k]:.4g} s")
    y, u_out, stable, msgs = _mask_diverged(y, u_out, r, stable, msgs)
    dead = ~stable[:, None] & np.isnan(y)
    v_out, vr_out = np.where(dead, np.nan, v_out), np.where(dead, np.nan, vr_out)
    return y, u_out, v_out, vr_out, stable, msgs


# ------------------------------------------------------------------ objective
class CascadeObjective:
    """A batched cost of cascade parameter rows: ``objective(X) -> costs`` (finite for all rows).

    Build it with :func:`cascade_objective`. Costs are tiered exactly as for
    :func:`labkit.tuning.pid_objective` (ok < ``UNSETTLED_COST`` <
    ``UNSTABLE_COST``, each ranked within its tier).

    Attributes
    ----------
    names : tuple of str
        The columns of X (:data:`COLUMNS` ``[kind]``).
    bounds : numpy.ndarray, shape (k, 2)
        Search bounds (:data:`DEFAULT_BOUNDS` unless given).
    evaluations, calls : int
        Rows simulated and batched calls so far.
    """

    def __init__(self, servo, t, r, *, cost, beta, kind, template, backlash, settle_fraction,
                 bounds):
        self.servo = servo
        self.t = check.time_vector(t, min_len=3)
        check.uniform_step(self.t)
        self.r = check.signal("r", r, self.t.size)
        self.cost = _cost_kind(cost)
        self.beta = check.finite("beta", beta, where="cascade_objective")
        eq20_weights(self.beta)
        if template is None:
            template = default_template("PID" if kind is None else kind)
        if not isinstance(template, Cascade):
            raise TypeError(f"template must be a labkit Cascade, got {type(template).__name__}")
        self.template = template if kind is None else template.as_kind(kind)
        self.kind = self.template.kind
        self.names = self.template.columns
        self.backlash = bool(backlash)
        self.settle_fraction = check.positive("settle_fraction", settle_fraction,
                                              where="cascade_objective")
        if self.settle_fraction > 1:
            raise ValueError(f"settle_fraction must be in (0, 1], got {settle_fraction}")
        if self.cost == "eq20" and self.r[-1] == 0:
            raise ValueError("the eq20 cost needs a nonzero reference step (r[-1] = 0)")
        if bounds is None:
            bounds = [DEFAULT_BOUNDS[c] for c in self.names]
        b = np.asarray(bounds, dtype=float)
        if b.shape != (self.dim, 2) or not np.all(np.isfinite(b)) or np.any(b[:, 0] >= b[:, 1]):
            raise ValueError(f"bounds must have shape ({self.dim}, 2), finite with low < high, "
                             f"one row per {', '.join(self.names)}; got {b.tolist()}")
        self.bounds = b
        self.evaluations = 0
        self.calls = 0
        self._step = bool(np.all(self.r == self.r[0]))

    @property
    def dim(self) -> int:
        """Number of decision variables (columns of X)."""
        return len(self.names)

    def cascade(self, x) -> Cascade:
        """The template cascade with the parameters of one row ``x``."""
        return self.template.with_params(x)

    def __call__(self, X) -> np.ndarray | float:
        """Costs: shape (n,) for X of shape (n, k); a float for one row of shape (k,)."""
        single = np.ndim(X) == 1
        cost = self.evaluate(X)[0]
        return float(cost[0]) if single else cost

    def evaluate(self, X):
        """(costs, status per row, the :class:`CascadeBatch`)."""
        batch = simulate_cascade_batch(self.servo, self.template, X, self.t, self.r,
                                       backlash=self.backlash)
        self.calls += 1
        self.evaluations += len(batch)
        t, r, y = batch.t, batch.r, batch.y
        T = float(t[-1] - t[0])
        unstable = ~batch.stable | ~np.all(np.isfinite(y), axis=1)
        Yc = np.where(unstable[:, None], 0.0, y)
        base = np.atleast_1d(step_cost(t, Yc, r, self.cost, beta=self.beta))
        scale = max(float(np.max(np.abs(r))), 1e-12)
        iae = integral_errors(t, r - Yc)["iae"]
        unsettled = ~unstable & (~np.isfinite(base) | self._not_settled(t, Yc))
        cost = np.minimum(base, 0.5 * UNSETTLED_COST)
        cost = np.where(unsettled, UNSETTLED_COST + _RANK_SPAN * iae / (iae + T * scale), cost)
        cost = np.where(unstable, UNSTABLE_COST + _RANK_SPAN * Objective._early(t, y, scale),
                        cost)
        status = np.where(unstable, "unstable", np.where(unsettled, "unsettled", "ok"))
        return cost, status, batch

    def response(self, x, label: str = "") -> CascadeResponse:
        """Simulate one row ``x`` for plotting (not counted in evaluations)."""
        c = self.cascade(x)
        return simulate_cascade(self.servo, c, self.t, self.r, backlash=self.backlash,
                                label=label or str(c))

    def _not_settled(self, t, Y):
        if not self._step:
            return np.zeros(Y.shape[0], bool)
        rise, settle, _ = _row_metrics(t, Y)
        limit = self.settle_fraction * (t[-1] - t[0])
        return ~np.isfinite(rise) | ~np.isfinite(settle) | (settle > limit)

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
        Step cost (see :mod:`labkit.tuning.objectives`); eq20 is the paper's.
    beta : float
        β of eq. 20.
    kind : {"PID", "NPID"}, optional
        Which parameters are searched (:data:`COLUMNS`); default the
        template's kind, or "PID" without a template.
    template : Cascade, optional
        Structure (N, Ts, e_max, limits); default :func:`default_template`.
    backlash, settle_fraction
        As for :func:`simulate_cascade` and :func:`labkit.tuning.pid_objective`.
    bounds : array_like, shape (k, 2), optional
        Stored as ``objective.bounds``; default :data:`DEFAULT_BOUNDS`.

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
