"""The classical ultimate-gain procedure: a proportional-gain sweep (§3 of the GA paper).

With the controller in P mode, raise Kp until the response oscillates steadily. Here a whole
array of gains is simulated at once (one :func:`labkit.sim.closed_loop_batch` call), each
response classified as settling, oscillating steadily or diverging from the growth of its
oscillation per period, and Ku is interpolated where that growth ratio crosses 1. Compare
with the model's :func:`labkit.tuning.ultimate_gain` and the relay experiment
(:func:`labkit.tuning.relay_test`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np
import pandas as pd

from .._base import validate as check
from ..controllers import PID
from ..models import DCMotor
from ..sim import BatchResponse, LoopPlant, Response, closed_loop_batch
from ._ziegler_nichols import KuTuEstimate

__all__ = ["SweepResult", "p_sweep", "SETTLES", "SUSTAINED", "DIVERGES"]

SETTLES, SUSTAINED, DIVERGES = "settles", "sustained", "diverges"


@dataclass
class SweepResult(KuTuEstimate):
    """Outcome of a proportional-gain sweep (one P loop per gain).

    Attributes
    ----------
    kps : numpy.ndarray, shape (n,)
        The gains, in ascending order.
    status : numpy.ndarray of str, shape (n,)
        ``"settles"``, ``"sustained"`` or ``"diverges"`` per gain.
    growth : numpy.ndarray, shape (n,)
        Growth ratio of the oscillation per period (amplitude after one period /
        before): < 1 decays, 1 sustained, > 1 grows; 0 for a response that does
        not oscillate and settles, NaN when it does not oscillate and diverges.
    period : numpy.ndarray, shape (n,)
        Oscillation period (s); NaN where there is no oscillation.
    Ku, Tu : float
        Ultimate gain (interpolated where the growth ratio crosses 1) and period
        (s); NaN if the sweep does not bracket it (see ``message``).
    message : str
    batch : BatchResponse
        The simulated responses, for plotting (rows in ``kps`` order).
    """

    kps: np.ndarray
    status: np.ndarray
    growth: np.ndarray
    period: np.ndarray
    Ku: float
    Tu: float
    message: str
    batch: BatchResponse = field(repr=False)

    def response(self, i: int) -> Response:
        """Row ``i`` as a :class:`labkit.sim.Response`.

        Parameters
        ----------
        i : int
            Row index, in ``kps`` order.

        Returns
        -------
        Response
            The P loop's response at gain ``kps[i]``.
        """
        return self.batch.response(i)

    def table(self):
        """A :class:`pandas.DataFrame`: kp, status, growth ratio per period, period (s).

        Returns
        -------
        pandas.DataFrame
            One row per gain, columns "kp", "status", "growth per period", "period (s)".
        """
        return pd.DataFrame({"kp": self.kps, "status": self.status,
                             "growth per period": self.growth, "period (s)": self.period})

    def __str__(self) -> str:
        return self.message


def p_sweep(plant, kps, *, t, r: float = 1.0, controller_ts: float | None = None,
            delay: float = 0.0, pade_order: int = 5, tol: float = 0.02,
            output: str = "speed", method: str = "auto") -> SweepResult:
    """Simulate P-only loops for many gains at once and find where they start to oscillate.

    The procedure of §3 of the separately-excited-motor paper, as a batch: the
    loops r → kp·e → plant for every gain in ``kps`` are simulated in one
    :func:`labkit.sim.closed_loop_batch` call; each response is classified from
    its oscillation's growth ratio per period ρ (from the peak-to-peak
    differences of successive extrema, fitted over the last ones):
    ρ < 1 − tol "settles", |ρ − 1| <= tol "sustained", ρ > 1 + tol "diverges".
    Ku is where ρ crosses 1, interpolated linearly in log ρ between the
    neighbouring gains (the smallest gain that does not decay); Tu is the
    period there, interpolated the same way.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace, DCMotor or identified model
        As for :func:`labkit.sim.closed_loop`.
    kps : array_like, shape (n,)
        Proportional gains to try (sorted ascending in the result).
    t : array_like
        Uniform time grid (s): long enough for several periods of the
        oscillation near Ku, fine enough to resolve it (20+ samples a period).
    r : float
        Reference step.
    controller_ts : float, optional
        Sample time (s) of a sampled P controller (``PID(kp, Ts=...)``); must be
        a whole number of grid steps. Default: continuous.
    delay : float
        Input delay (s), modelled as a Padé approximation of order
        ``pade_order`` (the batched simulator takes rational plants).
    pade_order : int
        Order of that Padé approximation, >= 1.
    tol : float
        Band around ρ = 1 that counts as a sustained oscillation.
    output, method
        As for :func:`labkit.sim.closed_loop_batch`.

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        If ``tol`` or ``delay`` is not a finite number in range, or ``pade_order`` is not a
        whole number >= 1, each named.
    """
    kps = np.sort(np.atleast_1d(np.asarray(kps, dtype=float)))
    if kps.ndim != 1 or kps.size < 1:
        raise ValueError("kps must be a 1-D array of proportional gains")
    if not np.all(np.isfinite(kps)) or np.any(kps <= 0):
        raise ValueError(f"kps must be finite and > 0, got {kps}")
    tol = check.positive("tol", tol, where="p_sweep")
    delay = check.nonnegative("delay", delay, where="p_sweep")
    pade_order = check.count("pade_order", pade_order, 1, where="p_sweep")
    loop_plant = plant
    if delay > 0:
        g, model_delay = LoopPlant.of(plant, output).rational()
        if g.isdtime():
            raise ValueError("p_sweep: give a discrete plant its delay as z^-d in the model")
        loop_plant = g * ct.tf(*ct.pade(delay + model_delay, pade_order))
        if isinstance(plant, DCMotor) and not plant.is_linear:
            raise ValueError("p_sweep: a delay is modelled by a Padé approximation, which "
                             "needs a linear plant; use plant.linear()")
    template = PID(0.0, Ts=controller_ts)
    gains = np.column_stack([kps, np.zeros_like(kps), np.zeros_like(kps)])
    batch = closed_loop_batch(loop_plant, template, gains, t, r, output=output, method=method)
    scale = max(float(np.max(np.abs(batch.r))), 1e-300)
    status, growth, period = [], [], []
    for i in range(kps.size):
        s, rho, p = _classify(batch.t, batch.y[i], bool(batch.stable[i]), scale, tol)
        status.append(s)
        growth.append(rho)
        period.append(p)
    status, growth, period = np.array(status), np.array(growth), np.array(period)
    ku, tu, msg = _ultimate_from_sweep(kps, status, growth, period)
    return SweepResult(kps, status, growth, period, ku, tu, msg, batch)


def _extrema(y: np.ndarray) -> np.ndarray:
    """Indices of strict local extrema (plateaus count once)."""
    dy = np.diff(y)
    nz = np.flatnonzero(dy != 0)
    if nz.size < 2:
        return np.zeros(0, int)
    s = np.sign(dy[nz])
    turn = np.flatnonzero(s[1:] != s[:-1])
    return nz[turn] + 1


def _classify(t: np.ndarray, y: np.ndarray, stable: bool, scale: float, tol: float):
    """(status, growth ratio per period, period) of one P-loop response."""
    finite = np.isfinite(y)
    blew_up = not finite.all()
    y = y[finite] if blew_up else y
    tt = t[: y.size]
    ext = _extrema(y)
    if ext.size >= 3:
        swings = np.abs(np.diff(y[ext]))          # peak-to-trough, independent of the level
        mid = 0.5 * (tt[ext[1:]] + tt[ext[:-1]])  # when each swing happens
        half = np.diff(tt[ext])                   # half-periods
        keep = swings > 1e-9 * max(scale, float(np.max(np.abs(y))))
        swings, mid, half = swings[keep], mid[keep], half[keep]
        if swings.size >= 4:                      # skip the first swing (the step itself)
            swings, mid, half = swings[1:], mid[1:], half[1:]
        swings, mid, half = swings[-8:], mid[-8:], half[-8:]
        if swings.size >= 2 and mid[-1] > mid[0]:
            per = 2 * float(np.median(half))
            rate = np.polyfit(mid, np.log(swings), 1)[0]    # growth rate σ (1/s)
            rho = float(np.exp(rate * per))
            if blew_up or rho > 1 + tol:
                return DIVERGES, rho, per
            if rho >= 1 - tol:
                return SUSTAINED, rho, per
            return SETTLES, rho, per
    # Not an oscillation (or too few swings to measure one).
    if blew_up or not stable:
        return DIVERGES, math.nan, math.nan
    return SETTLES, 0.0, math.nan


def _ultimate_from_sweep(kps, status, growth, period):
    grows = np.flatnonzero(status != SETTLES)
    if grows.size == 0:
        j = int(np.argmax(kps))
        return math.nan, math.nan, (
            f"no gain in the sweep made the loop oscillate steadily: up to kp = {kps[j]:.4g} "
            f"every response settles (growth ratio {growth[j]:.3g} per period); raise the "
            "largest kp, or the plant may have no ultimate gain")
    i = int(grows[0])
    if i == 0:
        return math.nan, math.nan, (
            f"the smallest gain kp = {kps[0]:.4g} already {status[0]} (growth ratio "
            f"{growth[0]:.3g}): Ku is below it; start the sweep lower")
    lo, hi = i - 1, i
    g_lo, g_hi = growth[lo], growth[hi]
    if status[hi] == SUSTAINED and g_hi < 1 and hi + 1 < kps.size and growth[hi + 1] > 1:
        lo, hi = hi, hi + 1                     # the crossing of 1 is just above kps[i]
        g_lo, g_hi = growth[lo], growth[hi]
    if g_lo > 0 and np.isfinite(g_hi) and g_hi > 0 and np.isfinite(g_lo) and g_hi != g_lo:
        w = -math.log(g_lo) / (math.log(g_hi) - math.log(g_lo))
        w = min(max(w, 0.0), 1.0)
        ku = float(kps[lo] + w * (kps[hi] - kps[lo]))
        p_lo, p_hi = period[lo], period[hi]
        tu = float(p_lo + w * (p_hi - p_lo)) if np.isfinite(p_lo) and np.isfinite(p_hi) \
            else float(p_hi if np.isfinite(p_hi) else p_lo)
        how = (f"interpolated where the growth ratio crosses 1 between kp = {kps[lo]:.4g} "
               f"(ratio {g_lo:.3g}) and {kps[hi]:.4g} (ratio {g_hi:.3g})")
    else:
        ku, tu = float(kps[i]), float(period[i])
        how = (f"the first gain that does not decay (kp = {kps[i]:.4g}, {status[i]}); the "
               "gain below it does not oscillate, so no interpolation")
    if not math.isfinite(tu):   # a real pole crossed over: the loop runs away, no cycle
        return ku, math.nan, (
            f"the loop diverges without oscillating from kp ≈ {ku:.4g} on ({how}): there is "
            "no ultimate cycle, so no Tu, and the Ziegler–Nichols ultimate-cycle rules do not "
            "apply (a plant whose gain has the wrong sign, a motor wired backwards, does this)")
    return ku, tu, f"Ku ≈ {ku:.4g}, Tu ≈ {tu:.4g} s: {how}"
