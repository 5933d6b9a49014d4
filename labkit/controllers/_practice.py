"""The PID as it is implemented in practice: what a textbook PID leaves to the programmer.

The rig's law (:class:`labkit.controllers.PID`, ``SampledLaw``) is the parallel PID on the error
with
conditional-integration anti-windup. A working controller makes four more choices, and
each shows in a step response (Åström & Hägglund, *Advanced PID Control*, ch. 3):

* **Derivative on the measurement** (setpoint weight ``c`` = 0): the derivative of e = r − y
  jumps when r steps — the *derivative kick*, a spike as tall as kd·Δr/Ts in the output;
  the derivative of −y does not, and rejects disturbances the same.
* **Setpoint weighting** (``b`` < 1): the proportional term acts on b·r − y, so a setpoint
  step moves the output less (less overshoot) while disturbance rejection, which sees
  only y, is unchanged.
* **Anti-windup**: while the actuator is saturated an integrator keeps integrating and the
  loop overshoots by as much as it wound up. ``"clamp"`` holds the integral while the
  output is saturated and the error drives it further (the rig's choice);
  ``"back-calculation"`` bleeds the integral by (u − v)/Tt, tracking the limit.
* **Bumpless transfer**: switching from manual (the operator sets u) to automatic must not
  jump the output: in manual the integral tracks u − P − D, so at the switch v = u.

Written by hand because these choices *are* the lesson; with b = c = 1, clamping and no
manual mode it is ``SampledLaw`` sample for sample (``tests/controllers/test_practice.py``).

Per tick, at sample time Ts, with Tf = 1/N (0 without a filter)::

    P = kp·(b·r − y)
    D = a·D⁻ + kd/(Tf + Ts)·((c·r − y) − (c·r⁻ − y⁻))      a = Tf/(Tf + Ts)
    v = P + I + D
    manual:  u = clip(u_manual); I = u − P − D (bumpless) or I unchanged
    auto:    u = clip(v);  I += ki·Ts·(r − y)   ("none")
                           unless saturated and winding further                ("clamp")
                           I += ki·Ts·(r − y) + Ts/Tt·(u − v)                  ("back-calculation")

before the first tick the loop is at rest (r⁻ = y⁻ = 0, I = D = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._base import validate as check

__all__ = ["PracticePID", "PracticeLaw", "ANTI_WINDUP"]

ANTI_WINDUP = ("none", "clamp", "back-calculation")


@dataclass(frozen=True)
class PracticePID:
    """A PID with the implementation choices of practice (see the module notes).

    Parameters
    ----------
    kp, ki, kd : float
        Parallel gains, units as for :class:`labkit.controllers.PID`.
    N : float, optional
        Derivative filter cut-off (rad/s); None for an unfiltered backward difference.
    b : float
        Setpoint weight of the proportional term (1: on the error).
    c : float
        Setpoint weight of the derivative (1: on the error — the kick; 0: on the
        measurement).
    u_min, u_max : float, optional
        Actuator limits.
    anti_windup : {"none", "clamp", "back-calculation"}
        What the integral does while the output is limited.
    tracking_time : float, optional
        Tt (s) of back-calculation; default √(Ti·Td) with Ti = kp/ki, Td = kd/kp, or Ti
        without a derivative (the usual choice, Åström & Hägglund).
    bumpless : bool
        Whether manual mode makes the integral track the manual output.

    Raises
    ------
    ValueError
        If a gain, weight, rate or limit is not a finite number (N and tracking_time
        > 0), or ``u_min >= u_max``, each named.
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    N: float | None = None
    b: float = 1.0
    c: float = 1.0
    u_min: float | None = None
    u_max: float | None = None
    anti_windup: str = "clamp"
    tracking_time: float | None = None
    bumpless: bool = True

    def __post_init__(self) -> None:
        where = "PracticePID"
        for name in ("kp", "ki", "kd", "b", "c"):
            object.__setattr__(self, name, check.finite(name, getattr(self, name),
                                                        where=where))
        for name in ("N", "tracking_time"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, check.positive(name, getattr(self, name),
                                                              where=where))
        for name in ("u_min", "u_max"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, check.finite(name, getattr(self, name),
                                                            where=where))
        if self.anti_windup not in ANTI_WINDUP:
            raise ValueError(f"{where}: anti_windup must be one of {ANTI_WINDUP}, got "
                             f"{self.anti_windup!r}")
        if self.anti_windup == "back-calculation" and self.ki == 0:
            raise ValueError(f"{where}: back-calculation needs an integral (ki ≠ 0)")
        if (self.u_min is not None and self.u_max is not None
                and not self.u_min < self.u_max):
            raise ValueError(f"{where}: u_min ({self.u_min}) must be below u_max "
                             f"({self.u_max})")

    @property
    def Tt(self) -> float:
        """The back-calculation tracking time (s)."""
        if self.tracking_time is not None:
            return self.tracking_time
        ti = self.kp / self.ki if self.ki else math.inf
        return math.sqrt(ti * self.kd / self.kp) if self.kd and self.kp else ti

    def law(self, Ts: float) -> PracticeLaw:
        """The sampled law at ``Ts`` (s), at rest.

        Parameters
        ----------
        Ts : float
            Sample time (s).

        Returns
        -------
        PracticeLaw
        """
        return PracticeLaw(self, Ts)


class PracticeLaw:
    """One :class:`PracticePID` running at ``Ts``: call :meth:`update` once per tick.

    Parameters
    ----------
    pid : PracticePID
        The controller and its implementation choices.
    Ts : float
        Sample time (s), > 0.
    """

    def __init__(self, pid: PracticePID, Ts: float) -> None:
        self.pid = pid
        self.Ts = check.positive("Ts", Ts, where="PracticeLaw")
        tf_ = 0.0 if pid.N is None else 1.0 / pid.N
        self.a, self.cd = tf_ / (tf_ + self.Ts), pid.kd / (tf_ + self.Ts)
        self.lo = -math.inf if pid.u_min is None else pid.u_min
        self.hi = math.inf if pid.u_max is None else pid.u_max
        self.integral = self.derivative = self.last = 0.0

    def update(self, r: float, y: float, manual: float | None = None) -> float:
        """One tick: the output for reference ``r`` and measurement ``y``.

        Parameters
        ----------
        r, y : float
            Reference and measurement at this tick.
        manual : float, optional
            The operator's output (manual mode); None for automatic.

        Returns
        -------
        float
            The limited output u.
        """
        pid, ts = self.pid, self.Ts
        p = pid.kp * (pid.b * r - y)
        target = pid.c * r - y
        d = self.a * self.derivative + self.cd * (target - self.last)
        v = p + self.integral + d
        if manual is not None and not math.isnan(manual):
            u = min(max(float(manual), self.lo), self.hi)
            if pid.bumpless:
                self.integral = u - p - d
        else:
            u = min(max(v, self.lo), self.hi)
            step = pid.ki * ts * (r - y)
            if pid.anti_windup == "clamp" and u != v and np.sign(step) == np.sign(v - u):
                step = 0.0
            elif pid.anti_windup == "back-calculation":
                step += ts / pid.Tt * (u - v)
            self.integral += step
        self.derivative, self.last = d, target
        return u
