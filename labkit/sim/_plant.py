"""The plant side of every simulated loop: one adapter and one batched stepper.

:class:`LoopPlant` reduces any plant labkit takes — a :class:`~labkit.models.DCMotor`, a
python-control ``TransferFunction``/``StateSpace`` (continuous or discrete), an identified
model (``labkit.identify``) — to what the simulators and the tuning rules need: its state
space, its rational transfer function and input delay, its nonlinearities, its labels.

:func:`stepper` then advances ``n`` copies of it (one per candidate of a batch) one grid
step at a time with the input held over the step (zero-order hold), exactly for a linear
plant, by :meth:`~labkit.models.DCMotor.discretize` for a motor with friction and a
voltage limit, by one-step prediction for an identified discrete model. The closed loop
(:mod:`labkit.sim._loop`), the relay test, the cascade and the slide all step their plant
through a :class:`Stepper`; only the controllers around it differ.
"""

from __future__ import annotations

import sys
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._base import validate as check
from .._base.linalg import clip, zoh
from ..models import INCH, DCMotor, LeadScrewServo, LinearSlide

if TYPE_CHECKING:  # imported where a control object is built: a loop of a DCMotor needs none
    import control as ct

__all__ = ["LoopPlant", "stepper", "DIVERGED"]

DIVERGED = 1e6
"""An output this many times larger than the reference scale counts as diverged."""


@dataclass
class LoopPlant:
    """A plant reduced to what the simulators and the tuning rules need.

    Attributes
    ----------
    a, b, c, d : numpy.ndarray, numpy.ndarray, numpy.ndarray, float
        State space (b: one input column); for a discrete plant Φ, Γ at ``dt``.
    motor : DCMotor or None
        Set for a DCMotor plant (its nonlinearities are honoured when sampled).
    output : {"speed", "position"}
        Which output of a DCMotor is fed back.
    y_label, u_label : str
        Axis labels with units.
    dt : float or None
        Sample time (s) of a discrete plant, None for a continuous one.
    model : object or None
        An identified discrete model with ``one_step(y_past, u_past)``.
    tf : control.TransferFunction or None
        The rational transfer function without the input delay; None for an identified
        discrete model, whose own ``.tf()`` :meth:`rational` asks when needed (an affine or
        nonlinear NARX has none, and says why).
    delay : float
        Input dead time (s) of an identified continuous model, kept apart from ``tf``.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: float
    motor: DCMotor | None
    output: str
    y_label: str
    u_label: str
    dt: float | None = None
    model: object = None
    tf: ct.TransferFunction | None = None
    delay: float = 0.0

    @property
    def linear(self) -> bool:
        """True when the plant is linear (no motor nonlinearity, no identified model)."""
        return self.model is None and (self.motor is None or self.motor.is_linear)

    @property
    def discrete(self) -> bool:
        """True for a discrete-time plant."""
        return self.dt is not None

    def rational(self) -> tuple[ct.TransferFunction, float]:
        """(rational SISO transfer function, input delay in s), for the tuning rules.

        Returns
        -------
        tf : control.TransferFunction
            The plant without its input delay.
        delay : float
            Input dead time (s); 0 except for an identified continuous model.

        Raises
        ------
        TypeError
            If the plant has no transfer function (a nonlinear identified model).
        """
        if self.tf is None and self.motor is not None:   # built on first use: the loop's
            self.tf = (self.motor.speed_tf() if self.output == "speed"   # own simulation
                       else self.motor.position_tf())                    # needs no control
        if self.tf is None and callable(getattr(self.model, "tf", None)):
            return self.model.tf(), 0.0   # an identified discrete model: its own .tf() says
        if self.tf is None:                # why not, if it cannot (an affine NARX)
            raise TypeError("this plant has no transfer function (a nonlinear identified "
                            "model); give a DCMotor, a python-control system or a linear "
                            "identified model")
        return self.tf, self.delay

    @classmethod
    def of(cls, plant, output: str = "speed") -> LoopPlant:
        """The adapter for ``plant`` (see the module notes); a ``TypeError`` names what it got.

        Parameters
        ----------
        plant : DCMotor, control.TransferFunction, control.StateSpace or identified model
        output : {"speed", "position"}
            For a DCMotor: which output is fed back.

        Returns
        -------
        LoopPlant
        """
        if isinstance(plant, LoopPlant):
            return plant
        if isinstance(plant, DCMotor):
            if output not in ("speed", "position"):
                raise ValueError(f"output must be 'speed' or 'position', got {output!r}")
            a, b, c = plant._abc(with_position=output == "position", output=output)
            label = "speed ω (rad/s)" if output == "speed" else "angle θ (rad)"
            return cls(a, b[:, :1], c, 0.0, plant, output, label, "voltage u (V)")
        if isinstance(plant, _control_lti_types()):
            return cls._of_lti(plant, output)
        tf = getattr(plant, "tf", None)
        if hasattr(plant, "one_step") and hasattr(plant, "max_lag"):
            units = getattr(plant, "units", None) or {}
            return cls(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 0.0, None, output,
                       f"output y ({units.get('y', '')})".replace(" ()", ""),
                       f"input u ({units.get('u', '')})".replace(" ()", ""),
                       dt=float(plant.Ts), model=plant)
        if callable(tf):
            # An identified continuous model (transfer-function or step fit): simulated as
            # its LTI form (dead time as Padé), analysed with the dead time kept exact.
            loop = cls._of_lti(tf(), output)
            delay = float(getattr(plant, "delay", 0.0) or 0.0)
            if delay > 0:
                loop.tf, loop.delay = cls._of_lti(tf(pade_order=0), output).tf, delay
            return loop
        raise TypeError("plant must be a labkit DCMotor, a python-control TransferFunction or "
                        "StateSpace, or an identified model (labkit.identify), got "
                        f"{type(plant).__name__}")

    @classmethod
    def _of_lti(cls, plant, output: str) -> LoopPlant:
        import control as ct  # already imported: ``plant`` is one of its objects (and
        from scipy.linalg import matrix_balance  # scipy.linalg with it)

        if not plant.issiso():
            raise ValueError("plant must be single-input single-output, got "
                             f"{plant.ninputs} inputs and {plant.noutputs} outputs")
        if plant.isdtime() and plant.dt is True:
            raise ValueError("a discrete plant needs a numeric sample time (dt=True given)")
        tf = plant if isinstance(plant, ct.TransferFunction) else ct.tf(plant)
        if isinstance(plant, ct.TransferFunction):
            num, den = np.trim_zeros(plant.num[0][0], "f"), np.trim_zeros(plant.den[0][0], "f")
            if np.count_nonzero(num) and len(num) > len(den):
                raise ValueError("plant transfer function is improper (more zeros than "
                                 "poles); a physical plant cannot be")
        sys = ct.ss(plant)
        a, b, c = np.asarray(sys.A, float), np.asarray(sys.B, float), np.asarray(sys.C, float)
        if plant.isctime() and a.size:
            # A transfer function's companion form can span 17 decades (a 5th-order Padé at
            # 10 ms); a diagonal similarity (LAPACK's balancing) brings it to one scale, so
            # that the matrix exponentials of the exact path stay accurate. Same I/O map.
            a, scale = matrix_balance(a, permute=False)
            d_inv = 1.0 / np.diag(scale)
            b, c = d_inv[:, None] * b, c * np.diag(scale)[None, :]
        return cls(a, b, c, float(np.asarray(sys.D).item()), None, output, "output y",
                   "control u", dt=None if plant.isctime() else plant.dt, tf=tf)


def _control_lti_types() -> tuple[type, ...]:
    """python-control's LTI classes, or none if it was never imported (so nothing can be one
    of its objects): a loop of a DCMotor then runs without its import (about 1 s)."""
    ct = sys.modules.get("control")
    return (ct.TransferFunction, ct.StateSpace) if ct is not None else ()


# -------------------------------------------------------------------- steppers
class Stepper(ABC):
    """``n`` copies of a plant advanced one grid step at a time, input held over the step.

    Every kind offers :meth:`output` (the fed-back output now, shape (n,)), :meth:`advance`
    (apply the inputs over one step) and :meth:`drop` (zero the state of rows that diverged,
    so they cannot overflow). Build one with :func:`stepper`.
    """

    @abstractmethod
    def output(self) -> np.ndarray:
        """The fed-back output of each copy at the current step, shape (n,).

        Returns
        -------
        numpy.ndarray, shape (n,)
            In the plant's output unit (e.g. rad/s or rad for a motor).
        """

    @abstractmethod
    def advance(self, u: np.ndarray) -> None:
        """Hold the inputs ``u`` (shape (n,)) over one step.

        Parameters
        ----------
        u : numpy.ndarray, shape (n,)
            One input per copy, in the plant-input unit (V for a motor).
        """

    @abstractmethod
    def drop(self, rows: np.ndarray) -> None:
        """Zero the state of the copies selected by the boolean mask ``rows``.

        Parameters
        ----------
        rows : numpy.ndarray of bool, shape (n,)
            True for the copies to reset.
        """


class _Linear(Stepper):
    """x⁺ = Φx + Γu, y = Cx + D·u_held: exact ZOH of a linear plant."""

    def __init__(self, loop: LoopPlant, n: int, dt: float):
        phi, gam = (loop.a, loop.b) if loop.discrete else zoh(loop.a, loop.b, dt)
        self._phiT, self._gam, self._c, self._d = phi.T, gam[:, 0], loop.c[0], loop.d
        self.x = np.zeros((n, loop.a.shape[0]))
        self._u = np.zeros(n)

    def output(self):
        return self.x @ self._c + self._d * self._u

    def advance(self, u):
        self._u = u
        self.x = self.x @ self._phiT + np.multiply.outer(u, self._gam)

    def drop(self, rows):
        self.x[rows] = 0.0


class _Motor(Stepper):
    """A DCMotor with its voltage limit, friction and dead zone (:meth:`DCMotor.discretize`)."""

    def __init__(self, motor: DCMotor, n: int, dt: float, output: str):
        self.motor, self._step = motor, motor.discretize(dt)
        self.x = np.zeros((n, 3))           # current, speed, angle
        self._stuck = np.full(n, motor.static > 0)
        self._out = 1 if output == "speed" else 2

    def output(self):
        return self.x[:, self._out]

    def advance(self, u):
        self.x, self._stuck = self._step.step(self.x, self.motor.drive(u), self._stuck)

    def drop(self, rows):
        self.x[rows] = 0.0


class _Model(Stepper):
    """An identified discrete model, by one-step prediction from its past outputs and inputs."""

    def __init__(self, model, n: int):
        lags = max(int(model.max_lag), 1)
        self.model = model
        # A model with an internal signal (a Hammerstein–Wiener model's linear output z)
        # steps that signal and maps it to y with observe(); others step y itself.
        self._observe = getattr(model, "observe", None)
        self._y, self._u = np.zeros((n, lags)), np.zeros((n, lags))
        self._now = self.model.one_step(self._y, self._u)

    def output(self):
        return self._now if self._observe is None else self._observe(self._now)

    def advance(self, u):
        self._y = np.column_stack([self._now, self._y[:, :-1]])
        self._u = np.column_stack([u, self._u[:, :-1]])
        self._now = self.model.one_step(self._y, self._u)

    def drop(self, rows):
        self._y[rows], self._u[rows] = 0.0, 0.0
        self._now = self.model.one_step(self._y, self._u)


class _Delayed(Stepper):
    """Another stepper behind an input dead time of a whole number of steps."""

    def __init__(self, inner: Stepper, n: int, steps: int):
        self.inner, self._queue, self._head = inner, np.zeros((steps, n)), 0

    def output(self):
        return self.inner.output()

    def advance(self, u):
        applied = self._queue[self._head].copy()
        self._queue[self._head] = u
        self._head = (self._head + 1) % self._queue.shape[0]
        self.inner.advance(applied)

    def drop(self, rows):
        self._queue[:, rows] = 0.0
        self.inner.drop(rows)


class LeadScrewTable(Stepper):
    """The lead-screw servo's reduced motor with the table following the nut through backlash.

    Output: the table position (in); :meth:`speed` the screw speed fed to an inner loop (in/s).
    """

    def __init__(self, servo: LeadScrewServo, n: int, dt: float, backlash: bool = True):
        self._motor = _Motor(servo.as_motor(), n, dt, "position")
        self._to_in = servo.screw_ratio / INCH        # inches of travel per screw radian
        self._half = servo.backlash / INCH / 2 if backlash else 0.0
        self.table = np.zeros(n)

    def output(self):
        return self.table

    def speed(self) -> np.ndarray:
        """Screw speed as nut speed (in/s), shape (n,)."""
        return self._motor.x[:, 1] * self._to_in

    def advance(self, u):
        self._motor.advance(u)
        nut = self._motor.x[:, 2] * self._to_in
        self.table = clip(self.table, nut - self._half, nut + self._half) \
            if self._half else nut

    def drop(self, rows):
        self._motor.drop(rows)
        self.table = np.where(rows, 0.0, self.table)


class SlideTable(Stepper):
    """The linear slide (current-driven, Dahl prerolling friction), integrated in sub-steps.

    :meth:`advance` takes the current (A) and the extra resistant torque of the step (N·m);
    :meth:`output` is the true angle θ (rad); :attr:`friction` the Dahl torque τ_f (N·m).
    """

    def __init__(self, slide: LinearSlide, n: int, dt: float, substeps: int):
        self.slide, self._h, self._sub = slide, dt / substeps, substeps
        self.theta, self.omega, self.friction = np.zeros(n), np.zeros(n), np.zeros(n)

    def output(self):
        return self.theta

    def advance(self, u, torque=0.0):
        s, h = self.slide, self._h
        if self.theta.size == 1:
            # One copy (every slide lesson): the same sums on Python floats, 4× faster than on
            # one-element arrays over the sub-steps.
            drive = s.Km * float(np.ravel(u)[0]) - s.load - float(torque)
            self.theta[0], self.omega[0], self.friction[0] = _dahl_steps(
                self.theta.item(), self.omega.item(), self.friction.item(), drive, s, h,
                self._sub)
            return
        drive = s.Km * np.asarray(u, float) - s.load - torque
        self.theta, self.omega, self.friction = _dahl_steps(
            self.theta, self.omega, self.friction, drive, s, h, self._sub)

    def drop(self, rows):
        for part in (self.theta, self.omega, self.friction):
            part[rows] = 0.0


def _dahl_steps(theta, omega, friction, drive, slide: LinearSlide, h: float, steps: int):
    """``steps`` sub-steps of h seconds of J·θ̈ = drive − τ_f with Dahl friction (floats or arrays).

    Position and speed by the exact update for constant acceleration over a sub-step; the Dahl
    law implicit in τ_f, so |τ_f| stays below tau_c for any step.
    """
    J, sigma, tau_c = slide.J, slide.sigma, slide.tau_c
    for _ in range(steps):
        acc = (drive - friction) / J
        theta = theta + omega * h + 0.5 * acc * h * h
        omega = omega + acc * h
        if tau_c > 0:
            friction = (friction + sigma * omega * h) / (1 + sigma * abs(omega) * h / tau_c)
    return theta, omega, friction


def stepper(plant, n: int, dt: float, *, output: str = "speed", delay_steps: int = 0,
            linear: bool = False) -> Stepper:
    """A :class:`Stepper` advancing ``n`` copies of ``plant`` by ``dt`` seconds a step.

    Parameters
    ----------
    plant : LoopPlant or anything :meth:`LoopPlant.of` takes
    n : int
        Number of copies (rows of the batch).
    dt : float
        Grid step (s); a discrete plant's own sample time.
    output : {"speed", "position"}
        For a DCMotor: which output is fed back.
    delay_steps : int
        Input dead time in whole steps (0 for none).
    linear : bool
        Step a DCMotor as its linear model even if it has nonlinearities.

    Returns
    -------
    Stepper

    Raises
    ------
    ValueError
        If ``n`` or ``delay_steps`` is not a whole number (>= 1, >= 0) or ``dt`` is not a
        finite number > 0, each named.
    """
    n = check.count("n", n, 1, where="stepper")
    delay_steps = check.count("delay_steps", delay_steps, 0, where="stepper")
    check.positive("dt", dt, where="stepper")
    loop = LoopPlant.of(plant, output)
    if loop.model is not None:
        inner: Stepper = _Model(loop.model, n)
    elif loop.motor is not None and not loop.motor.is_linear and not linear:
        inner = _Motor(loop.motor, n, dt, loop.output)
    else:
        inner = _Linear(loop, n, dt)
    return _Delayed(inner, n, delay_steps) if delay_steps else inner


# ------------------------------------------------------------------- divergence
class DivergenceWatch:
    """Flags rows whose signals pass ``scale`` and stops them (their state zeroed).

    Attributes
    ----------
    alive : numpy.ndarray of bool, shape (n,)
        Rows not yet diverged.
    messages : list of str
        Per row: where it diverged, or "".
    """

    def __init__(self, n: int, scale: float, what: str = "the output diverged: |y|"):
        self.alive = np.ones(n, bool)
        self.messages = [""] * n
        self.scale, self.what = scale, what

    def check(self, plant: Stepper, t: float, *signals: np.ndarray) -> None:
        """Stop the rows where any of ``signals`` is not below the scale at time ``t`` (s).

        A row that diverges is marked in :attr:`alive` and :attr:`messages` and its plant
        copy is zeroed (:meth:`Stepper.drop`); NaN counts as diverged.

        Parameters
        ----------
        plant : Stepper
            The stepper whose diverged copies are dropped.
        t : float
            Current time (s), for the message.
        *signals : numpy.ndarray, shape (n,)
            Signals compared in magnitude with the scale (at least one).
        """
        ok = np.abs(signals[0]) < self.scale
        for s in signals[1:]:
            ok &= np.abs(s) < self.scale
        blown = self.alive & ~ok
        if blown.any():
            self.alive &= ~blown
            plant.drop(blown)
            for i in np.flatnonzero(blown):
                self.messages[i] = f"{self.what} passed {self.scale:.3g} at t = {t:.4g} s"


def mask_diverged(y, u, r, stable, msgs):
    """Replace overflowing samples of unstable rows (and all after them) by NaN.

    Parameters
    ----------
    y, u : numpy.ndarray, shape (n, n_t)
        Outputs and inputs.
    r : numpy.ndarray
        Reference, setting the scale (:data:`DIVERGED` × max |r|).
    stable : array_like of bool, shape (n,)
    msgs : list of str

    Returns
    -------
    tuple
        (y, u, stable, msgs) with the divergent samples NaN: ``y`` and ``u`` themselves,
        changed in place in the unstable rows only (3 unstable loops of 5000 cost 3 rows).
    """
    scale = DIVERGED * max(1.0, abs(float(np.max(r))), abs(float(np.min(r))))  # no |r| copy
    bad_rows = np.flatnonzero(~np.asarray(stable))
    # A few unstable rows at a time: their copies stay small beside the batch's outputs.
    group = max(1, (1 << 16) // max(1, y.shape[1]))
    for first in range(0, bad_rows.size, group):
        rows = bad_rows[first:first + group]
        with np.errstate(invalid="ignore"):
            blown = ~(np.abs(y[rows]) < scale)
        blown = np.maximum.accumulate(blown, axis=1)   # once diverged, the rest is meaningless
        for out in (y, u):
            part = out[rows]
            part[blown] = np.nan
            out[rows] = part
    return y, u, np.asarray(stable, bool), list(msgs)
