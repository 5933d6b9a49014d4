"""The sampled state-feedback law with an integrator and an observer, as the board runs it.

The law is the discrete design of :mod:`labkit.analysis.state_space` (``u = −K x̂ + kᵢ z``,
``z[k+1] = z[k] + Ts·(r[k] − y[k])``) on a discrete Luenberger observer of the zero-order-hold
model, ``x̂[k+1] = Ad x̂[k] + Bd u[k] + L (y[k] − C x̂[k])``, fed the law's own (limited)
output u, as a board is. The integrator is held in volts, ``I = kᵢ z``, so that it is clamped
exactly as the PID's (:class:`~labkit.controllers.SampledLaw`) is.

Order of floating-point operations
----------------------------------
One tick, :meth:`StateFeedbackLaw.update` ``(r, y)``, in float64, every sum left to right and
no fused multiply-add (``firmware/core/state_feedback.h`` does the same in C++, bit for bit on
the shared vectors ``firmware/test/vectors/state_feedback.json``)::

    e    = r − y
    kx   = K[0]·x̂[0] + K[1]·x̂[1] + … + K[n−1]·x̂[n−1]
    v    = I − kx
    u    = v;  u = u_min if u < u_min;  u = u_max if u > u_max   (a missing limit is skipped)
    stp  = (kᵢ·Ts)·e
    clamp: stp = 0 if u ≠ v and sign(stp) = sign(v − u)
    I    = I + stp
    cx   = C[0]·x̂[0] + … + C[n−1]·x̂[n−1]
    ν    = y − cx
    x̂'[i] = Ad[i][0]·x̂[0] + … + Ad[i][n−1]·x̂[n−1] + Bd[i]·u + L[i]·ν     (each i)
    x̂    = x̂'

The output u is returned, and is what the observer is fed. A board narrows the law's limits
to its supply when it takes the gains (``firmware/PROTOCOL.md``), so that this u is also the
u the bridge applies.
"""

from __future__ import annotations

import math

from .._base import validate as check

__all__ = ["StateFeedbackLaw"]

_WHERE = "StateFeedbackLaw"
MAX_STATES = 3


def _sign(x: float) -> int:
    return (x > 0.0) - (x < 0.0)


def _vector(name: str, value, n: int | None) -> tuple[float, ...]:
    try:
        items = list(value)
    except TypeError:
        raise ValueError(f"{_WHERE}: {name} must be a sequence of numbers, got {value!r}") from None
    if n is not None and len(items) != n:
        raise ValueError(f"{_WHERE}: {name} must hold {n} numbers (one per state), got "
                         f"{len(items)}")
    return tuple(check.finite(f"{name}[{i}]", x, where=_WHERE) for i, x in enumerate(items))


class StateFeedbackLaw:
    """State feedback on an observer's estimate, with integral action: one tick per call.

    The law and its order of operations are in the module notes. The numbers are held as
    Python floats (float64), so the C++ core's ``StateFeedback<double>`` gives the same
    outputs bit for bit.

    Parameters
    ----------
    Ad : array_like, shape (n, n)
        The discrete (zero-order-hold) model's state matrix, n = 1 … 3 (2 for the motor's
        speed model: current i in A, speed ω in rad/s).
    Bd : array_like, shape (n,)
        The discrete model's input vector (state units per V).
    C : array_like, shape (n,)
        The output row: y = C x (e.g. [0, 1] for the speed).
    K : array_like, shape (n,)
        State-feedback gains (V per state unit).
    ki : float
        Integral gain (V per output unit·s): I = kᵢ·z with z the summed Ts·(r − y).
    L : array_like, shape (n,)
        Observer gain (state units per output unit); zeros run the model open loop.
    Ts : float
        Sample time (s), > 0.
    u_min, u_max : float, optional
        Output limits (V); ``None`` for no limit on that side. u_min < u_max when both given.
    anti_windup : {"clamp", "none"}, optional
        ``"clamp"`` (default) holds the integrator while the output is limited and the error
        pushes further out, as :class:`~labkit.controllers.PID`'s clamp does.

    Attributes
    ----------
    n : int
        Number of states.
    estimate : tuple of float
        The observer's estimate x̂ for the next tick.
    integral : float
        The integrator's contribution I = kᵢ·z to the next output (V).

    Raises
    ------
    ValueError
        For a coefficient that is not a finite number (the message names it, e.g. ``Ad[1][0]``),
        shapes that do not agree, Ts <= 0, u_min >= u_max, or an unknown anti_windup.

    Examples
    --------
    >>> law = StateFeedbackLaw([[1.0]], [0.5], [1.0], [0.2], 10.0, [0.5], 1e-3, u_max=12.0)
    >>> round(law.update(1.0, 0.0), 6), round(law.update(1.0, 0.0), 6)
    (0.0, 0.01)
    """

    def __init__(self, Ad, Bd, C, K, ki, L, Ts, *, u_min: float | None = None,
                 u_max: float | None = None, anti_windup: str = "clamp"):
        try:
            rows = [list(row) for row in Ad]
        except TypeError:
            raise ValueError(f"{_WHERE}: Ad must be an n-by-n matrix, got {Ad!r}") from None
        n = len(rows)
        if not 1 <= n <= MAX_STATES:
            raise ValueError(f"{_WHERE}: the model must have 1 to {MAX_STATES} states, got {n}")
        self.n = n
        self.Ad = tuple(_vector(f"Ad[{i}]", row, n) for i, row in enumerate(rows))
        self.Bd = _vector("Bd", Bd, n)
        self.C = _vector("C", C, n)
        self.K = _vector("K", K, n)
        self.L = _vector("L", L, n)
        self.ki = check.finite("ki", ki, where=_WHERE)
        self.Ts = check.positive("Ts", Ts, where=_WHERE)
        self.u_min = None if u_min is None else check.finite("u_min", u_min, where=_WHERE)
        self.u_max = None if u_max is None else check.finite("u_max", u_max, where=_WHERE)
        if self.u_min is not None and self.u_max is not None and not self.u_min < self.u_max:
            raise ValueError(f"{_WHERE}: u_min must be < u_max, got {self.u_min} and "
                             f"{self.u_max}")
        if anti_windup not in ("clamp", "none"):
            raise ValueError(f"{_WHERE}: anti_windup must be 'clamp' or 'none', got "
                             f"{anti_windup!r}")
        self.anti_windup = anti_windup
        self._step_gain = self.ki * self.Ts
        if not math.isfinite(self._step_gain):
            raise ValueError(f"{_WHERE}: ki·Ts must be finite, got {self._step_gain}")
        self.reset()

    @classmethod
    def from_design(cls, plant, design, L, *, u_min: float | None = None,
                    u_max: float | None = None, anti_windup: str = "clamp") -> StateFeedbackLaw:
        """The law of a discrete design on its zero-order-hold plant.

        Parameters
        ----------
        plant : control.StateSpace
            The discrete SISO plant (``plant.dt`` > 0, e.g. ``control.c2d(motor.ss(), Ts)``).
        design : labkit.analysis.state_space.StateFeedback
            Its discrete design (``K``, ``ki``, ``dt`` = ``plant.dt``), from
            :func:`~labkit.analysis.state_space.place_poles` or
            :func:`~labkit.analysis.state_space.lqr_design`.
        L : array_like, shape (n,)
            The observer gain, e.g. from :func:`~labkit.analysis.state_space.observer_gain`
            on the discrete plant.
        u_min, u_max : float, optional
            Output limits (V).
        anti_windup : {"clamp", "none"}, optional
            As for the class.

        Returns
        -------
        StateFeedbackLaw
            The law at rest.

        Raises
        ------
        ValueError
            If the plant is not discrete, or the design's sample time is not the plant's.
        """
        dt = float(getattr(plant, "dt", 0) or 0)
        if dt <= 0:
            raise ValueError(f"{_WHERE}.from_design: the plant must be discrete (dt > 0), got "
                             f"dt = {getattr(plant, 'dt', None)}")
        if float(design.dt) != dt:
            raise ValueError(f"{_WHERE}.from_design: the design is for dt = {design.dt} s, the "
                             f"plant has dt = {dt} s")
        b = [float(x) for x in _flat(plant.B)]
        c = [float(x) for x in _flat(plant.C)]
        return cls([[float(x) for x in row] for row in plant.A], b, c,
                   [float(x) for x in _flat(design.K)], float(design.ki), _flat(L), dt,
                   u_min=u_min, u_max=u_max, anti_windup=anti_windup)

    def reset(self, estimate=None) -> None:
        """Back to rest: the integrator at 0 and the estimate at 0 (or at ``estimate``).

        Parameters
        ----------
        estimate : array_like, shape (n,), optional
            The observer's starting estimate x̂[0]; zeros by default.
        """
        self.estimate = (0.0,) * self.n if estimate is None else _vector("estimate", estimate,
                                                                            self.n)
        self.integral = 0.0

    def update(self, r: float, y: float) -> float:
        """One tick of the law (module notes), in that order of operations.

        Parameters
        ----------
        r : float
            The reference r[k] (the output's unit, e.g. rad/s).
        y : float
            The measurement y[k].

        Returns
        -------
        float
            The limited output u[k] (V); the estimate and the integrator move to tick k + 1.
        """
        r, y = float(r), float(y)
        x, n = self.estimate, self.n
        e = r - y
        kx = self.K[0] * x[0]
        for j in range(1, n):
            kx = kx + self.K[j] * x[j]
        v = self.integral - kx
        u = v
        if self.u_min is not None and u < self.u_min:
            u = self.u_min
        if self.u_max is not None and u > self.u_max:
            u = self.u_max
        step = self._step_gain * e
        if self.anti_windup == "clamp" and u != v and _sign(step) == _sign(v - u):
            step = 0.0
        self.integral = self.integral + step
        cx = self.C[0] * x[0]
        for j in range(1, n):
            cx = cx + self.C[j] * x[j]
        innovation = y - cx
        new = []
        for i in range(n):
            row = self.Ad[i]
            acc = row[0] * x[0]
            for j in range(1, n):
                acc = acc + row[j] * x[j]
            acc = acc + self.Bd[i] * u
            acc = acc + self.L[i] * innovation
            new.append(acc)
        self.estimate = tuple(new)
        return u


def _flat(value) -> list:
    """The entries of a vector or a 1-by-n / n-by-1 matrix, in order."""
    out = []
    for item in value:
        try:
            out.extend(list(item))
        except TypeError:
            out.append(item)
    return out
