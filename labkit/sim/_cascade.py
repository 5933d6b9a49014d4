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
cycle) is stable here; :func:`labkit.tuning._cascade_objective` ranks it as "unsettled".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._base import validate as check
from ..controllers import Cascade
from ..models import LeadScrewServo
from ._loop import Response, whole_steps
from ._plant import DIVERGED, DivergenceWatch, LeadScrewTable, mask_diverged

__all__ = ["CascadeResponse", "CascadeBatch", "simulate_cascade", "simulate_cascade_batch"]


# ----------------------------------------------------------------- responses
@dataclass
class CascadeResponse(Response):
    """A :class:`labkit.sim.Response` (y = table position in inches, u = drive command in V).

    The attributes of :class:`~labkit.sim.Response`, and:

    Attributes
    ----------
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

    Attributes
    ----------
    t, r : numpy.ndarray, shape (n_t,)
        Time (s) and position reference (in), shared by all rows.
    params : numpy.ndarray, shape (n, k)
        The parameter row of each run, columns ``columns``.
    columns : tuple of str
        The parameters' names (:data:`~labkit.controllers.COLUMNS` ``[kind]``).
    y, u : numpy.ndarray, shape (n, n_t)
        Table position (in) and drive command (V); NaN from a divergence on.
    speed, speed_ref : numpy.ndarray, shape (n, n_t)
        Measured speed and the outer loop's speed reference (in/s).
    stable : numpy.ndarray of bool, shape (n,)
        Per row: False when the loop diverged.
    messages : list of str
        Per row: why it is unstable, or "".
    template : Cascade or None
        The structure the rows' parameters were put into.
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
        """Row ``i`` as a :class:`CascadeResponse`.

        Parameters
        ----------
        i : int
            Row index (candidate) in the batch.
        label : str
            Name for plots and tables; default the row's parameters, ``column=value``.

        Returns
        -------
        CascadeResponse
            y the table position (in), u the drive command (V), plus ``speed`` and
            ``speed_ref`` (in/s), NaN from a divergence on.
        """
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
    hold = whole_steps(template.Ts, dt, "the cascade's Ts")
    y, u, v, vr, stable, msgs = _run(servo, template, P, t, dt, hold, r, backlash)
    return CascadeBatch(t, r, P, columns, y, u, v, vr, stable, msgs, template)


def _run(servo, template, rows, t, dt, hold, r, backlash):
    n, K = rows.shape[0], t.size
    outer, inner = template.laws(rows)
    plant = LeadScrewTable(servo, n, dt, backlash)
    y, u_out, v_out, vr_out = (np.empty((n, K)) for _ in range(4))
    u, vref = np.zeros(n), np.zeros(n)
    watch = DivergenceWatch(n, DIVERGED * max(1.0, float(np.max(np.abs(r)))),
                            "the loop diverged: position or speed")
    with np.errstate(all="ignore"):
        for k in range(K):
            table, speed = plant.output(), plant.speed()
            y[:, k], v_out[:, k] = table, speed
            if k % hold == 0:
                vref = outer.update(r[k] - table)
                u = inner.update(vref - speed)
            u_out[:, k], vr_out[:, k] = u, vref
            plant.advance(u)
            watch.check(plant, t[k], plant.output(), speed)
    stable = watch.alive.copy()
    y, u_out, stable, msgs = mask_diverged(y, u_out, r, stable, watch.messages)
    dead = ~stable[:, None] & np.isnan(y)
    v_out, vr_out = np.where(dead, np.nan, v_out), np.where(dead, np.nan, vr_out)
    return y, u_out, v_out, vr_out, stable, msgs
