"""System type and steady-state error of a unity-feedback loop.

Conventions
-----------
* ``loop`` is the open loop L(s) = C(s)·P(s) of a unity-feedback loop, continuous, SISO;
  the error is e = r − y.
* The type is the number of poles of L at s = 0 (integrators). The error constants are the
  limits Kp = lim L(s), Kv = lim s·L(s), Ka = lim s²·L(s) as s → 0, so that the steady-state
  error to a unit step, ramp and parabola is 1/(1 + Kp), 1/Kv and 1/Ka (0 above the type,
  ∞ below it) — valid only when the closed loop is stable, which :func:`steady_state_errors`
  checks first (the final-value theorem needs it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._base.linalg import siso_polynomials
from .routh import routh_table

__all__ = ["SteadyState", "system_type", "steady_state_errors"]


def _split(loop, where: str) -> tuple[float, int]:
    """(lim s^type·L(s) as s → 0, type): both polynomials with their s factors taken out."""
    if loop.isdtime(strict=True):
        raise ValueError(f"{where}: a continuous loop L(s) is needed")
    num, den = (np.trim_zeros(np.asarray(p, dtype=float), "f") for p in siso_polynomials(loop))
    if num.size == 0:
        raise ValueError(f"{where}: the loop's numerator is zero")
    num_r, den_r = np.trim_zeros(num, "b"), np.trim_zeros(den, "b")
    kind = (den.size - den_r.size) - (num.size - num_r.size)
    return float(num_r[-1] / den_r[-1]), kind


def system_type(loop) -> int:
    """The number of integrators of L(s) (poles at s = 0 not cancelled by zeros there).

    Parameters
    ----------
    loop : control.TransferFunction or control.StateSpace
        The open loop, continuous.

    Returns
    -------
    int
        0, 1, 2, …; negative when zeros at the origin outnumber its poles (a differentiator).

    Raises
    ------
    ValueError
        If the loop is discrete or zero.
    """
    return _split(loop, "system_type")[1]


@dataclass(frozen=True)
class SteadyState:
    """The error constants and steady-state errors of a unity-feedback loop.

    Attributes
    ----------
    type : int
        The system type.
    Kp, Kv, Ka : float
        Position, velocity and acceleration error constants (``inf`` above the type).
    step, ramp, parabola : float
        Steady-state error to a unit step, unit ramp and unit parabola (r = t²/2), in the
        output's unit (``inf`` where the error grows without bound).
    """

    type: int
    Kp: float
    Kv: float
    Ka: float
    step: float
    ramp: float
    parabola: float


def steady_state_errors(loop) -> SteadyState:
    """The error constants of L(s) and the steady-state error to a step, a ramp, a parabola.

    Parameters
    ----------
    loop : control.TransferFunction or control.StateSpace
        The open loop L(s), continuous; the loop around it has unity feedback.

    Returns
    -------
    SteadyState
        As in the module's conventions.

    Raises
    ------
    ValueError
        If the closed loop 1 + L(s) = 0 is not stable (the Routh test of N + D says so):
        then no steady state exists.
    """
    gain, kind = _split(loop, "steady_state_errors")
    num, den = (np.asarray(p, float) for p in siso_polynomials(loop))
    if not routh_table(np.polyadd(den, num)).stable:
        raise ValueError("steady_state_errors: the closed loop is not stable (Routh test of "
                         "D(s) + N(s)): there is no steady state")
    def constant(power: int) -> float:
        if kind > power:
            return float("inf")
        return gain if kind == power else 0.0

    kp, kv, ka = constant(0), constant(1), constant(2)
    with np.errstate(divide="ignore"):
        return SteadyState(type=kind, Kp=kp, Kv=kv, Ka=ka, step=float(1.0 / (1.0 + kp)),
                           ramp=float(np.divide(1.0, kv)), parabola=float(np.divide(1.0, ka)))
