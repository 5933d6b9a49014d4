"""Feedback controllers: continuous transfer functions and the sampled law a rig runs.

Conventions
-----------
* Parallel ("independent gains") PID with a first-order derivative filter::

      C(s) = kp + ki/s + kd·s / (1 + s/N)

  ``N`` (rad/s) is the derivative filter's cut-off (MATLAB's ``pid(Kp,Ki,Kd,Tf)``
  has Tf = 1/N). ``N=None`` is the ideal derivative kd·s.
* The error is e = r − y; the controller output u is in the plant's input unit
  (volts for a motor).
* The sampled law (what :func:`labkit.sim.closed_loop` and the rig firmware run
  at sample time ``Ts``), at tick k::

      e_k = r_k − y_k
      D_k = a·D_{k−1} + kd/(Tf + Ts)·(e_k − e_{k−1})     a = Tf/(Tf + Ts), Tf = 1/N
      v_k = kp·e_k + I_k + D_k
      u_k = clip(v_k, u_min, u_max)
      I_{k+1} = I_k + ki·Ts·e_k   unless anti-windup holds it (below)

  The derivative is the backward-difference discretisation of the filter
  (stable for every N and Ts; with ``N=None`` it is kd·(e_k − e_{k−1})/Ts). The
  integral is forward Euler, so u_k depends only on measurements up to k.
  Anti-windup "clamp" (conditional integration) freezes I while the output is
  saturated and the error would drive it further into saturation; "none"
  integrates always. Before the first tick the loop is at rest (e_{−1} = 0).
* Nonlinear PID (:class:`NPID`, eqs. 17–19 of the lead-screw servomechanism
  paper)::

      u(t) = kp·Kn1(e)·e + ki·∫Kn2(e)·e dt + kd·Kn3(e)·de/dt
      Kn_i(e) = cosh(w_i·ẽ),   ẽ = clip(e, −e_max, e_max)

  so 1 <= Kn_i <= cosh(w_i·e_max): a high gain far from the target and the
  linear gain at it. The sampled NPID law is the PID law above with the gains
  evaluated at the current error e_k on every tick::

      D_k = a·D_{k−1} + kd/(Tf + Ts)·(e_k − e_{k−1})       (linear filter state)
      v_k = kp·Kn1(e_k)·e_k + I_k + Kn3(e_k)·D_k
      u_k = clip(v_k, u_min, u_max)
      I_{k+1} = I_k + ki·Ts·Kn2(e_k)·e_k   unless anti-windup holds it

  The filtered derivative state D is the same as the PID's; only its
  contribution to the output is scaled by Kn3. With w1 = w2 = w3 = 0 every
  Kn_i is 1 and the NPID is the PID sample for sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._base import validate as check
from .._base.linalg import clip

if TYPE_CHECKING:  # imported in PID.tf, its one use: the rig's host and board never need it
    import control as ct

__all__ = ["PID", "NPID", "PIDState", "SampledLaw"]

_ANTI_WINDUP = ("clamp", "none")


@dataclass(frozen=True)
class PID:
    """Parallel PID controller with derivative filter, output limits and anti-windup.

    Parameters
    ----------
    kp, ki, kd : float
        The gains of the parallel form u = kp·e + ki·∫e dt + kd·de/dt. kp is in output unit
        per error unit (V/(rad/s), i.e. V·s/rad, for a speed loop), ki in kp's unit per
        second (V/rad), kd in kp's unit times seconds (V·s²/rad). Seconds and "per second"
        belong to the ideal form's Ti and Td (ki = kp/Ti, kd = kp·Td).
    N : float, optional
        Derivative filter cut-off (rad/s); ``None`` means an ideal derivative.
    Ts : float, optional
        Sample time (s) of the discrete controller; ``None`` means continuous.
    u_min, u_max : float, optional
        Output limits (e.g. ±12 V); ``None`` means unlimited on that side.
    anti_windup : {"clamp", "none"}
        How the integrator behaves while the output is limited (see module notes).

    Examples
    --------
    >>> pid = PID(kp=2.182, ki=35.81)
    >>> pid.tf()                                 # doctest: +SKIP
    (2.182 s + 35.81) / s
    >>> rig_pid = PID(2.0, 30.0, 0.01, N=200, Ts=1e-3, u_min=-12, u_max=12)
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    N: float | None = None
    Ts: float | None = None
    u_min: float | None = None
    u_max: float | None = None
    anti_windup: str = "clamp"

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            object.__setattr__(self, name, check.finite(name, getattr(self, name), where="PID"))
        for name in ("N", "Ts"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, check.positive(name, value, where="PID"))
        for name in ("u_min", "u_max"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, check.finite(name, value, where="PID"))
        if self.u_min is not None and self.u_max is not None and self.u_min >= self.u_max:
            raise ValueError(f"PID: u_min ({self.u_min}) must be below u_max ({self.u_max})")
        if self.anti_windup not in _ANTI_WINDUP:
            raise ValueError(f"PID: anti_windup must be one of {_ANTI_WINDUP}, "
                             f"got {self.anti_windup!r}")

    @property
    def is_limited(self) -> bool:
        """True when the output has a limit (the loop is then nonlinear)."""
        return self.u_min is not None or self.u_max is not None

    @property
    def gains(self) -> tuple[float, float, float]:
        """(kp, ki, kd)."""
        return self.kp, self.ki, self.kd

    def tf(self) -> ct.TransferFunction:
        """Continuous transfer function C(s) = U(s)/E(s).

        With ``N=None`` and ``kd != 0`` this is improper (kd·s); python-control
        keeps it as a transfer function, and :func:`labkit.sim.closed_loop`
        handles it exactly through the closed-loop polynomials.

        Returns
        -------
        control.TransferFunction
            C(s) from the error ``e`` to the controller output ``u``, continuous
            whatever ``Ts`` is (``N`` filters the derivative when given).
        """
        import control as ct

        kp, ki, kd = self.gains
        if kd == 0 or self.N is None:
            if ki == 0:  # no integrator: kd s + kp, without a cancelling s/s
                return ct.tf([kd, kp] if kd else [kp], [1.0], inputs="e", outputs="u")
            return ct.tf([kd, kp, ki], [1.0, 0.0], inputs="e", outputs="u")
        n = self.N
        if ki == 0:
            # kp + kd N s/(s+N) = ((kp + kd N) s + kp N) / (s + N)
            return ct.tf([kp + kd * n, kp * n], [1.0, n], inputs="e", outputs="u")
        # (kp + ki/s + kd N s/(s+N)) = ((kp + kd N) s^2 + (kp N + ki) s + ki N) / (s (s + N))
        return ct.tf([kp + kd * n, kp * n + ki, ki * n], [1.0, n, 0.0], inputs="e", outputs="u")

    def discretization(self, Ts: float | None = None) -> tuple[float, float]:
        """Coefficients (a, c) of the sampled derivative D_k = a·D_{k−1} + c·(e_k − e_{k−1}).

        Parameters
        ----------
        Ts : float, optional
            Sample time (s); default ``self.Ts``.

        Returns
        -------
        a : float
            Filter pole Tf/(Tf + Ts) with Tf = 1/N; 0 for an ideal derivative.
        c : float
            Derivative coefficient kd/(Tf + Ts); kd/Ts for an ideal derivative.

        Raises
        ------
        ValueError
            If neither ``Ts`` nor ``self.Ts`` gives a positive sample time.
        """
        ts = check.positive("Ts", Ts if Ts is not None else self.Ts, where="PID")
        if self.N is None:
            return 0.0, self.kd / ts
        tf_ = 1.0 / self.N
        return tf_ / (tf_ + ts), self.kd / (tf_ + ts)

    def law(self, Ts: float | None = None, *, kp=None, ki=None, kd=None,
            shape: tuple[int, ...] | None = None) -> SampledLaw:
        """The sampled law at ``Ts`` (default ``self.Ts``), at rest: call its ``update(e)``.

        Parameters
        ----------
        Ts : float, optional
            Sample time (s); required for a continuous controller.
        kp, ki, kd : float or array_like, optional
            Gains replacing the controller's own, e.g. one per candidate of a
            batched simulation (arrays broadcast together).
        shape : tuple of int, optional
            Shape of the error the law will receive; default the gains' broadcast shape.

        Returns
        -------
        SampledLaw

        Examples
        --------
        >>> law = PID(2.0, 10.0, Ts=0.01).law()
        >>> float(law.update(1.0)), float(law.update(1.0))
        (2.0, 2.1)
        """
        return SampledLaw(self, Ts, kp=kp, ki=ki, kd=kd, shape=shape)

    def with_gains(self, kp: float, ki: float, kd: float) -> PID:
        """The same controller structure with other gains.

        Parameters
        ----------
        kp, ki, kd : float
            The new proportional, integral and derivative gains (units as for :class:`PID`:
            V·s/rad, V/rad and V·s²/rad for a speed loop).

        Returns
        -------
        PID
            A new controller keeping ``N``, ``Ts``, the output limits and anti-windup.
        """
        return PID(kp, ki, kd, N=self.N, Ts=self.Ts, u_min=self.u_min, u_max=self.u_max,
                   anti_windup=self.anti_windup)

    def __str__(self) -> str:
        parts = [f"kp={self.kp:g}", f"ki={self.ki:g}", f"kd={self.kd:g}"]
        if self.N is not None:
            parts.append(f"N={self.N:g}")
        if self.Ts is not None:
            parts.append(f"Ts={self.Ts:g}")
        if self.is_limited:
            parts.append(f"u in [{_fmt(self.u_min, '-inf')}, {_fmt(self.u_max, 'inf')}]")
        return "PID(" + ", ".join(parts) + ")"


@dataclass
class PIDState:
    """State of a sampled PID between ticks: integral I, derivative D, last error.

    Attributes
    ----------
    integral : numpy.ndarray
        The integral term I (controller-output unit, e.g. V), of the error's shape.
    derivative : numpy.ndarray
        The filtered derivative term D (controller-output unit).
    last_error : numpy.ndarray
        The previous tick's error (error unit, e.g. rad/s).
    """

    integral: np.ndarray
    derivative: np.ndarray
    last_error: np.ndarray


def _pick(given, own) -> np.ndarray:
    return np.asarray(own if given is None else given, dtype=float)


class SampledLaw:
    """A PID or NPID compiled for one sample time, holding its state between ticks.

    Build it with :meth:`PID.law` or :meth:`NPID.law`. Each :meth:`update` is one
    tick of the sampled law of the module notes; the gains (and an NPID's rates)
    may be arrays, one set per candidate of a batched simulation. This is the
    one implementation of the law in labkit: the simulators, the virtual rig and
    the tests all run it.

    Parameters
    ----------
    controller : PID or NPID
        The law's structure: its filter N, limits, anti-windup and (unless given) gains.
    Ts : float, optional
        Sample time (s); default ``controller.Ts``.
    kp, ki, kd : float or array_like, optional
        Gains replacing the controller's own (units as for :class:`PID`); arrays broadcast
        together, one set per candidate.
    w1, w2, w3 : float or array_like, optional
        An NPID's rates (per error unit) replacing its own; 0 (linear) for a PID.
    shape : tuple of int, optional
        Shape of the error the law will receive; default the parameters' broadcast shape.

    Attributes
    ----------
    Ts : float
        Sample time (s).
    a : float
        Derivative filter pole a = Tf/(Tf + Ts) (0 for an ideal derivative).
    c : numpy.ndarray
        Derivative coefficient kd/(Tf + Ts) (kd/Ts for an ideal derivative), per set.
    kp, ki : numpy.ndarray
        Gains per set.
    state : PIDState
        Integral, derivative and previous error, of the error's shape.
    """

    def __init__(self, controller: PID | NPID, Ts: float | None = None, *, kp=None, ki=None,
                 kd=None, w1=None, w2=None, w3=None, shape: tuple[int, ...] | None = None):
        self.Ts = check.positive("Ts", Ts if Ts is not None else controller.Ts,
                                 where=type(controller).__name__)
        self.kp, self.ki = _pick(kp, controller.kp), _pick(ki, controller.ki)
        kd = _pick(kd, controller.kd)
        if controller.N is None:
            self.a, self.c = 0.0, kd / self.Ts
        else:
            tf_ = 1.0 / controller.N
            self.a, self.c = tf_ / (tf_ + self.Ts), kd / (tf_ + self.Ts)
        nonlinear = isinstance(controller, NPID)
        self.w = tuple(_pick(given, getattr(controller, name) if nonlinear else 0.0)
                       for given, name in ((w1, "w1"), (w2, "w2"), (w3, "w3")))
        self._nonlinear = any(np.any(w != 0) for w in self.w)
        self.e_max = controller.e_max if nonlinear else math.inf
        self.u_min, self.u_max = controller.u_min, controller.u_max
        self.clamp = controller.anti_windup == "clamp"
        if shape is None:
            shape = np.broadcast_shapes(self.kp.shape, self.ki.shape, self.c.shape,
                                        *(w.shape for w in self.w))
        self.shape = tuple(shape)
        self.reset()

    def reset(self, rows=None) -> None:
        """Back to rest: every element, or only those selected by the boolean/index ``rows``.

        Parameters
        ----------
        rows : array_like of bool or int, optional
            Mask or indices of the elements of the state to zero (integral,
            derivative and last error); ``None`` resets them all.
        """
        if rows is None:
            self.state = PIDState(np.zeros(self.shape), np.zeros(self.shape),
                                  np.zeros(self.shape))
            return
        for part in (self.state.integral, self.state.derivative, self.state.last_error):
            part[rows] = 0.0

    def update(self, e, *, u_min: float | None = None, u_max: float | None = None) -> np.ndarray:
        """One tick: the output u_k for the error e_k (state updated).

        Parameters
        ----------
        e : float or array_like
            Error r_k − y_k, of the law's shape (or broadcasting to it).
        u_min, u_max : float, optional
            Output limits for this tick only, replacing the controller's (the
            slide's IMC gives its PID what the drive leaves it).

        Returns
        -------
        numpy.ndarray
            The limited output, of the error's shape.
        """
        e = np.asarray(e, dtype=float)
        lo = self.u_min if u_min is None else u_min
        hi = self.u_max if u_max is None else u_max
        state = self.state
        d = self.a * state.derivative + self.c * (e - state.last_error)
        if self._nonlinear:
            kn1, kn2, kn3 = _cosh_gains(e, *self.w, self.e_max)
            v = self.kp * kn1 * e + state.integral + kn3 * d
            step = self.ki * kn2 * self.Ts * e
        else:
            v = self.kp * e + state.integral + d
            step = self.ki * self.Ts * e
        u = v
        if lo is not None or hi is not None:
            u = clip(v, -np.inf if lo is None else lo, np.inf if hi is None else hi)
            if self.clamp:
                # Hold the integrator while saturated and the error pushes further out.
                winding = (u != v) & (np.sign(step) == np.sign(v - u))
                step = np.where(winding, 0.0, step)
        state.integral = state.integral + step
        state.derivative = d
        state.last_error = e
        return u


@dataclass(frozen=True)
class NPID:
    """Nonlinear PID with the sector-bounded cosh gains of eqs. 17–19 (module notes).

    Parameters
    ----------
    kp, ki, kd : float
        The linear fixed gains, as for :class:`PID`.
    w1, w2, w3 : float
        Rates (per error unit, >= 0) of the nonlinear gains on the P, I and D
        terms: Kn_i(e) = cosh(w_i·clip(e, −e_max, e_max)). 0 makes that gain 1.
    e_max : float
        Range of deviation (error unit, > 0) beyond which the gains stop
        growing; Kn_i is at most cosh(w_i·e_max).
    N, Ts, u_min, u_max, anti_windup
        As for :class:`PID`.

    Examples
    --------
    >>> c = NPID(10.45, 0.0, 0.0045, w1=0.67, w3=0.93, e_max=2.0, N=100, Ts=1e-3)
    >>> [round(float(k), 4) for k in c.nonlinear_gains(0.0)]
    [1.0, 1.0, 1.0]
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    w1: float = 0.0
    w2: float = 0.0
    w3: float = 0.0
    e_max: float = 1.0
    N: float | None = None
    Ts: float | None = None
    u_min: float | None = None
    u_max: float | None = None
    anti_windup: str = "clamp"

    def __post_init__(self) -> None:
        for name in ("w1", "w2", "w3"):
            value = check.finite(name, getattr(self, name), where="NPID")
            if value < 0:
                raise ValueError(f"NPID: {name} must be >= 0 (Kn = cosh(w·e) with w >= 0), "
                                 f"got {value}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "e_max", check.positive("e_max", self.e_max, where="NPID"))
        # The linear part checks (and normalises) kp, ki, kd, N, Ts, limits and anti-windup.
        try:
            lin = self.linear()
        except ValueError as err:
            raise ValueError(str(err).replace("PID:", "NPID:", 1)) from None
        for name in ("kp", "ki", "kd", "N", "Ts", "u_min", "u_max"):
            object.__setattr__(self, name, getattr(lin, name))

    @property
    def is_limited(self) -> bool:
        """True when the output has a limit."""
        return self.u_min is not None or self.u_max is not None

    @property
    def gains(self) -> tuple[float, float, float]:
        """(kp, ki, kd), the linear fixed gains."""
        return self.kp, self.ki, self.kd

    @property
    def weights(self) -> tuple[float, float, float]:
        """(w1, w2, w3)."""
        return self.w1, self.w2, self.w3

    def nonlinear_gains(self, e) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Kn1, Kn2, Kn3) at error(s) ``e`` (any shape): cosh(w_i·clip(e, ±e_max)), eqs. 18–19.

        Parameters
        ----------
        e : float or array_like
            Error(s) r − y, in the error unit of ``w_i`` and ``e_max``.

        Returns
        -------
        tuple of three numpy.ndarray
            The gains on the P, I and D terms, each of ``e``'s shape and >= 1.
        """
        return _cosh_gains(np.asarray(e, dtype=float), self.w1, self.w2, self.w3, self.e_max)

    def linear(self) -> PID:
        """The linear PID with the same kp, ki, kd, N, Ts, limits and anti-windup (all w = 0).

        Returns
        -------
        PID
        """
        return PID(self.kp, self.ki, self.kd, N=self.N, Ts=self.Ts, u_min=self.u_min,
                   u_max=self.u_max, anti_windup=self.anti_windup)

    def discretization(self, Ts: float | None = None) -> tuple[float, float]:
        """Coefficients (a, c) of the linear derivative filter (see :meth:`PID.discretization`).

        Parameters
        ----------
        Ts : float, optional
            Sample time (s); default ``self.Ts``.

        Returns
        -------
        a, c : float
            Filter pole and derivative coefficient, as for :meth:`PID.discretization`.
        """
        return self.linear().discretization(Ts)

    def with_gains(self, kp: float, ki: float, kd: float, w1: float | None = None,
                   w2: float | None = None, w3: float | None = None) -> NPID:
        """The same structure with other gains (and, if given, other rates).

        Parameters
        ----------
        kp, ki, kd : float
            The new linear gains, as for :meth:`PID.with_gains`.
        w1, w2, w3 : float, optional
            New rates of the nonlinear gains (per error unit); ``None`` keeps the current one.

        Returns
        -------
        NPID
            A new controller keeping ``e_max``, ``N``, ``Ts``, the limits and anti-windup.
        """
        return NPID(kp, ki, kd, self.w1 if w1 is None else w1, self.w2 if w2 is None else w2,
                    self.w3 if w3 is None else w3, e_max=self.e_max, N=self.N, Ts=self.Ts,
                    u_min=self.u_min, u_max=self.u_max, anti_windup=self.anti_windup)

    def law(self, Ts: float | None = None, *, kp=None, ki=None, kd=None, w1=None, w2=None,
            w3=None, shape: tuple[int, ...] | None = None) -> SampledLaw:
        """The sampled NPID law at ``Ts`` (default ``self.Ts``), at rest.

        Parameters
        ----------
        Ts : float, optional
            Sample time (s); required for a continuous controller.
        kp, ki, kd, w1, w2, w3 : float or array_like, optional
            Gains and rates replacing the controller's own (arrays broadcast together).
        shape : tuple of int, optional
            Shape of the error; default the parameters' broadcast shape.

        Returns
        -------
        SampledLaw
        """
        return SampledLaw(self, Ts, kp=kp, ki=ki, kd=kd, w1=w1, w2=w2, w3=w3, shape=shape)

    def __str__(self) -> str:
        parts = [f"kp={self.kp:g}", f"ki={self.ki:g}", f"kd={self.kd:g}", f"w1={self.w1:g}",
                 f"w2={self.w2:g}", f"w3={self.w3:g}", f"e_max={self.e_max:g}"]
        if self.N is not None:
            parts.append(f"N={self.N:g}")
        if self.Ts is not None:
            parts.append(f"Ts={self.Ts:g}")
        if self.is_limited:
            parts.append(f"u in [{_fmt(self.u_min, '-inf')}, {_fmt(self.u_max, 'inf')}]")
        return "NPID(" + ", ".join(parts) + ")"


def _cosh_gains(e, w1, w2, w3, e_max):
    ec = clip(e, -e_max, e_max)
    return np.cosh(w1 * ec), np.cosh(w2 * ec), np.cosh(w3 * ec)


def _fmt(x: float | None, default: str) -> str:
    return default if x is None else f"{x:g}"
