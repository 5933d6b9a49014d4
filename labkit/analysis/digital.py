"""What changes when the controller is digital: discretised PIDs, the sampled loop, its delays.

Conventions
-----------
* A sampled loop is C(z) · G_zoh(z) · z^(−d): the controller's z-transfer function, the
  plant as the board sees it (zero-order hold on its input, sampled output: exact, by
  python-control's ``sample_system(…, "zoh")``) and d whole samples of computational
  delay (d = 1: the voltage computed from sample k is applied at tick k + 1, as on a
  board that computes between ticks).
* Discretisations (:data:`METHODS`) are python-control's / scipy's ``cont2discrete``:
  ``"zoh"``, ``"tustin"`` (bilinear), ``"backward_euler"`` (s ≈ (z − 1)/(z·Ts)) and
  ``"forward_euler"`` (s ≈ (z − 1)/Ts); ``"labkit"`` is the law the rig firmware runs
  (:class:`labkit.controllers.PID`'s notes: forward-Euler integral, backward-Euler filtered
  derivative), written out as a transfer function here.
* Phase lags are in degrees, frequencies in rad/s unless a name says Hz.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from .._base import validate as check
from ..controllers import PID

__all__ = ["METHODS", "discretize_pid", "sampled_loop", "delay_phase_lag", "hold_phase_lag",
           "alias_frequency", "sample_time_for_phase_loss"]

#: Names accepted by :func:`discretize_pid` → python-control's method names.
METHODS = {"zoh": "zoh", "tustin": "tustin", "backward_euler": "backward_diff",
           "forward_euler": "euler", "labkit": None}


def discretize_pid(pid: PID, Ts: float, method: str = "tustin") -> ct.TransferFunction:
    """The PID's transfer function C(z) at sample time ``Ts`` by ``method``.

    Parameters
    ----------
    pid : PID
        The continuous design (its own ``Ts`` is ignored). A derivative needs a filter
        (``N``): an ideal kd·s has no proper discrete equivalent by these methods.
    Ts : float
        Sample time (s).
    method : {"zoh", "tustin", "backward_euler", "forward_euler", "labkit"}
        See the module notes.

    Returns
    -------
    control.TransferFunction
        Discrete, ``dt = Ts``, from the error to the output.

    Raises
    ------
    ValueError
        For an unknown method, Ts ≤ 0, or a derivative without a filter.
    """
    Ts = check.positive("Ts", Ts, where="discretize_pid")
    if method not in METHODS:
        raise ValueError(f"discretize_pid: method must be one of {sorted(METHODS)}, "
                         f"got {method!r}")
    if pid.kd != 0 and pid.N is None and method != "labkit":
        raise ValueError("discretize_pid: the derivative needs a filter (give the PID an N, "
                         "e.g. N=10/Ts): an ideal kd·s has no proper discrete equivalent")
    if method == "labkit":
        return _rig_law(pid, Ts)
    return ct.sample_system(pid.tf(), Ts, method=METHODS[method])


def _rig_law(pid: PID, Ts: float) -> ct.TransferFunction:
    """The firmware's law: kp + ki·Ts/(z − 1) + c·(z − 1)/(z − a) (see :class:`PID`)."""
    a, c = pid.discretization(Ts)
    z = ct.tf([1.0, 0.0], [1.0], Ts)
    law = pid.kp + pid.ki * Ts / (z - 1)
    if pid.kd != 0:
        law = law + c * (z - 1) / (z - a)
    return ct.minreal(ct.tf(law), verbose=False)


def sampled_loop(plant, controller, Ts: float | None = None, *,
                 delay_samples: int = 1) -> ct.TransferFunction:
    """The open loop a board closes: C(z) · G_zoh(z) · z^(−delay_samples).

    Parameters
    ----------
    plant : control.LTI
        G(s), continuous.
    controller : control.TransferFunction or PID
        C(z), discrete; a :class:`PID` is discretised with the rig's own law at ``Ts``.
    Ts : float, optional
        Sample time (s); default the controller's ``dt``.
    delay_samples : int
        Whole samples of computational delay (0: the output is applied at the sample that
        measured it — an ideal, instantaneous computer).

    Returns
    -------
    control.TransferFunction
        L(z), discrete.

    Raises
    ------
    ValueError
        If the sample time is missing or disagrees with the controller's, or
        ``delay_samples`` is not a whole number >= 0.
    """
    if isinstance(controller, PID):
        controller = _rig_law(controller, check.positive("Ts", Ts if Ts is not None
                                                         else controller.Ts,
                                                         where="sampled_loop"))
    if not controller.isdtime(strict=True):
        raise ValueError("sampled_loop: the controller must be discrete (discretize_pid)")
    Ts = controller.dt if Ts is None else check.positive("Ts", Ts, where="sampled_loop")
    if not math.isclose(Ts, controller.dt, rel_tol=1e-9):
        raise ValueError(f"sampled_loop: Ts = {Ts} but the controller samples at "
                         f"{controller.dt}")
    delay_samples = check.count("delay_samples", delay_samples, 0, where="sampled_loop")
    g = ct.sample_system(ct.tf(plant), Ts, method="zoh")
    delay = ct.tf([1.0], [1.0] + [0.0] * int(delay_samples), Ts)
    return ct.tf(controller * g * delay)


def delay_phase_lag(omega, Ts: float, samples: float = 1.0):
    """Phase lag (degrees) of ``samples`` samples of pure delay at ``omega`` (rad/s): ω·d·Ts.

    Parameters
    ----------
    omega : float or array_like
        Frequency (rad/s).
    Ts : float
        Sample time (s).
    samples : float
        Delay in samples.

    Returns
    -------
    float or numpy.ndarray

    Raises
    ------
    ValueError
        For a frequency that is not finite, a sample time that is not > 0, or a delay that
        is not a finite number >= 0.
    """
    Ts = check.positive("Ts", Ts, where="delay_phase_lag")
    samples = check.nonnegative("samples", samples, where="delay_phase_lag")
    return np.degrees(check.frequencies("omega", omega, where="delay_phase_lag") * samples * Ts)


def hold_phase_lag(omega, Ts: float):
    """Phase lag (degrees) of the zero-order hold at ``omega``: half a sample, ω·Ts/2.

    Parameters
    ----------
    omega : float or array_like
        Frequency (rad/s), below the Nyquist frequency π/Ts.
    Ts : float
        Sample time (s).

    Returns
    -------
    float or numpy.ndarray
    """
    return delay_phase_lag(omega, Ts, 0.5)


def alias_frequency(frequency_hz, sample_rate_hz: float):
    """The frequency (Hz) a sampled sine of ``frequency_hz`` appears at: folded into 0 … fs/2.

    Parameters
    ----------
    frequency_hz : float or array_like
        The true frequency (Hz), ≥ 0.
    sample_rate_hz : float
        fs (Hz).

    Returns
    -------
    float or numpy.ndarray
        |f − fs·round(f/fs)|.
    """
    fs = check.positive("sample_rate_hz", sample_rate_hz, where="alias_frequency")
    f = check.frequencies("frequency_hz", frequency_hz, where="alias_frequency")
    return np.abs(f - fs * np.round(f / fs))


def sample_time_for_phase_loss(crossover: float, phase_loss: float, *,
                               delay_samples: int = 1) -> float:
    """The longest Ts whose hold and delay cost at most ``phase_loss`` degrees at ``crossover``.

    (d + ½)·ωc·Ts = phase loss (rad): the usual first choice of Ts, to be checked on the
    sampled loop (:func:`sampled_loop`, :func:`labkit.analysis.frequency.loop_margins`), since the
    crossover itself moves a little.

    Parameters
    ----------
    crossover : float
        The continuous loop's gain crossover ωc (rad/s).
    phase_loss : float
        Degrees of phase margin one is willing to give away.
    delay_samples : int
        Samples of computational delay.

    Returns
    -------
    float
        Ts (s).

    Raises
    ------
    ValueError
        If ``crossover`` or ``phase_loss`` is not a finite number > 0, or
        ``delay_samples`` is not a whole number >= 0, each named.
    """
    delay_samples = check.count("delay_samples", delay_samples, 0,
                                where="sample_time_for_phase_loss")
    crossover = check.positive("crossover", crossover, where="sample_time_for_phase_loss")
    phase_loss = check.positive("phase_loss", phase_loss, where="sample_time_for_phase_loss")
    return math.radians(phase_loss) / ((delay_samples + 0.5) * crossover)
