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
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from . import _validate as check

__all__ = ["PID", "PIDState", "pid_update"]

_ANTI_WINDUP = ("clamp", "none")


@dataclass(frozen=True)
class PID:
    """Parallel PID controller with derivative filter, output limits and anti-windup.

    Parameters
    ----------
    kp : float
        Proportional gain (controller-output unit per error unit, e.g. V/(rad/s)).
    ki : float
        Integral gain (per second).
    kd : float
        Derivative gain (seconds).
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
        """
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
        """Coefficients (a, c) of the sampled derivative D_k = a·D_{k−1} + c·(e_k − e_{k−1})."""
        ts = check.positive("Ts", Ts if Ts is not None else self.Ts, where="PID")
        if self.N is None:
            return 0.0, self.kd / ts
        tf_ = 1.0 / self.N
        return tf_ / (tf_ + ts), self.kd / (tf_ + ts)

    def initial_state(self, shape: tuple[int, ...] = ()) -> PIDState:
        """A controller at rest (zero integral, derivative and previous error)."""
        return PIDState(np.zeros(shape), np.zeros(shape), np.zeros(shape))

    def with_gains(self, kp: float, ki: float, kd: float) -> PID:
        """The same controller structure with other gains."""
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
    """State of a sampled PID between ticks: integral I, derivative D, last error."""

    integral: np.ndarray
    derivative: np.ndarray
    last_error: np.ndarray


def pid_update(state: PIDState, e: np.ndarray, kp, ki, Ts: float, a: float, c,
               u_min: float | None, u_max: float | None,
               anti_windup: str = "clamp") -> np.ndarray:
    """One tick of the sampled PID law (module notes), batched; updates ``state``.

    ``kp``, ``ki`` and ``c`` (= the derivative coefficient from
    :meth:`PID.discretization`) may be arrays that broadcast against ``e`` (one
    gain set per candidate in the batched simulator, or per-tick gains for a
    nonlinear PID). Returns the limited output u_k.
    """
    d = a * state.derivative + c * (e - state.last_error)
    v = kp * e + state.integral + d
    u = v
    if u_min is not None or u_max is not None:
        u = np.clip(v, -np.inf if u_min is None else u_min, np.inf if u_max is None else u_max)
    step = ki * Ts * e
    if anti_windup == "clamp":
        # Hold the integrator while saturated and the error pushes further out.
        winding = (u != v) & (np.sign(step) == np.sign(v - u))
        step = np.where(winding, 0.0, step)
    state.integral = state.integral + step
    state.derivative = d
    state.last_error = e
    return u


def _fmt(x: float | None, default: str) -> str:
    return default if x is None else f"{x:g}"
