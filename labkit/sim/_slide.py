"""Internal Model Control of the high-precision linear slide (Mekid & Olejniczak 2000).

The plant is the paper's current-driven brushless motor driving a 100 kg table
through a friction roller, its eqs. (1)–(4)::

    J·θ̈ = Km·i − τ_r            τ_r = τ_f(prerolling) + τ_load + τ_d(t)

The controller model is eq. (4), J·θ̈ = Km·i: it knows nothing of the
resistant torque τ_r. The control structure is the paper's Fig. 2/3, sampled at
Ts = 1/330 s (its Fe = 330 Hz)::

    r ─▶(+)─ kp_pos ─ ω_ref ─▶(+)─ PID ─ i_pid ─▶(+)── i ──▶ slide ──┬─▶ θ
         ▲−                    ▲−                  ▲+                  │
         │                     └── ω̂ = Δθ/Ts ──────┼───────────────────┤ encoder
         │                                        i_imc = τ̂/Km         │
         │            IMC: a_pred = Km/J·i,  a_meas = Δ²θ/Ts²          │
         │                 τ̂ = J·LPF(a_pred − a_meas)                  │
         └─────────────────────────────────────────────────────────────┘

At tick k, from the encoder reading y_k (quantised, optionally noisy):

* speed ω̂_k = (y_k − y_{k−1})/Ts (the paper's first-order derivation);
* inner PID on the speed error ω_ref − ω̂ with ω_ref = kp_pos·(r_k − y_k),
  run by the PID's :class:`~labkit.controllers.SampledLaw` (the sampled law used
  everywhere in labkit);
* measured acceleration a_meas = (y_k − 2y_{k−1} + y_{k−2})/Ts² (double
  numerical derivation); under a zero-order-hold current it equals the mean
  acceleration over the last two sample periods, so the model's prediction is
  taken over the same periods: a_pred = Km/J·(i_{k−1} + i_{k−2})/2, with i the
  applied (limited) current. With a perfect model and no resistant torque the
  two agree exactly;
* the modelling error a_pred − a_meas (= τ_r/J) is low-pass filtered by a
  first-order filter of cut-off ``f_c`` Hz, discretised exactly (zero-order
  hold): z_k = α·z_{k−1} + (1 − α)·(a_pred − a_meas), α = exp(−2π·f_c·Ts).
  τ̂_k = J·z_k estimates the resistant torque and i_imc = τ̂_k/Km (the paper's
  M⁻¹) is added to the PID current;
* i_k = clip(i_pid + i_imc, ±i_max), held until the next tick. The PID's output is
  limited to what that clip leaves it (±i_max − i_imc, within its own limits), so its
  clamping anti-windup holds the integral whenever the drive saturates.

With ``enabled=False`` the estimate is still computed (and returned) but not
fed back: the same object then gives "PID alone".

Conventions: angles are the motor/roller angle θ (rad), torques in N·m,
currents in A. A resistant torque is positive when it opposes positive motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._base import validate as check
from ..controllers import IMC, PID
from ..models import LinearSlide
from ._loop import Response, whole_steps
from ._plant import DIVERGED, SlideTable

__all__ = ["SlideResponse", "simulate_slide"]

# The plant is integrated at this many steps per controller tick (at least).
_SUBSTEPS_PER_TICK = 20


def pid_limits(pid: PID, drive_lo: float, drive_hi: float) -> tuple[float, float]:
    """The PID's own limits intersected with the drive's room (A). When they do not meet (the
    IMC's share alone pushes the room outside the PID's range) the PID is pinned at its own
    limit nearest the room.

    Parameters
    ----------
    pid : PID
        The inner speed controller; its ``u_min``/``u_max`` (A) if set.
    drive_lo, drive_hi : float
        The current the drive leaves the PID this tick (A): ±i_max minus the IMC's share.

    Returns
    -------
    (float, float)
        The PID's output limits (A) for this tick, low <= high (equal when pinned).
    """
    lo = drive_lo if pid.u_min is None else max(pid.u_min, drive_lo)
    hi = drive_hi if pid.u_max is None else min(pid.u_max, drive_hi)
    if lo <= hi:
        return lo, hi
    return (lo, lo) if drive_hi < lo else (hi, hi)


@dataclass
class SlideResponse(Response):
    """A :class:`~labkit.sim.Response` of the slide with the IMC's internals.

    ``y`` is the true angle θ (rad), ``u`` the applied current (A).

    Attributes
    ----------
    y_measured : numpy.ndarray
        The encoder reading the controller used (rad), held between ticks.
    tau_hat : numpy.ndarray
        The IMC's estimate τ̂ of the resistant torque (N·m), held between ticks;
        computed also when the IMC is disabled.
    tau_r : numpy.ndarray
        The resistant torque actually acting (friction + load + disturbance, N·m).
    i_imc : numpy.ndarray
        The IMC's share of the current command (A); zero when disabled.
    """

    y_measured: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau_hat: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau_r: np.ndarray = field(default_factory=lambda: np.zeros(0))
    i_imc: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def recovery_time(self, after: float, band: float = 20e-6) -> float:
        """Time (s) from ``after`` (s, e.g. a load step) until the error ``y − r`` stays inside
        ±``band`` (rad); 0 if it never leaves the band, the record's rest if it never returns.

        Parameters
        ----------
        after : float
            Start of the measurement (s), e.g. the time of a load step.
        band : float
            Half-width (rad) of the band around the reference; default 20 µrad.

        Returns
        -------
        float
            Time (s) from ``after`` to the last sample outside the band (no interpolation);
            ``inf`` for a run that diverged.
        """
        late = self.t >= after
        if not self.stable and np.isnan(self.y[late]).any():
            return math.inf               # diverged: it never comes back
        outside = np.flatnonzero(late & (np.abs(self.y - self.r) > band))
        return float(self.t[outside[-1]] - after) if outside.size else 0.0


def simulate_slide(slide: LinearSlide, controller: IMC, t, r=0.0, *, disturbance=0.0,
                   rng: np.random.Generator | int | None = None,
                   label: str = "") -> SlideResponse:
    """Simulate the slide under the sampled IMC (or PID-alone) cascade.

    Parameters
    ----------
    slide : LinearSlide
        The plant, with its (unknown to the controller) friction and sensor.
    controller : IMC
        The controller; ``controller.Ts`` must be a whole number of grid steps.
    t : array_like, shape (n,)
        Uniformly spaced times (s); the controller ticks at ``t[0]`` and every
        ``Ts`` after. The plant is integrated at a step of at most Ts/20.
    r : float or array_like, shape (n,)
        Position reference (rad), sampled by the controller at its ticks.
    disturbance : float or array_like, shape (n,)
        Extra resistant torque τ_d (N·m) held over each grid interval (e.g. a
        step: ``np.where(t >= 0.2, 0.1, 0.0)``); positive opposes positive motion.
    rng : numpy.random.Generator or int, optional
        Source of the measurement noise (used only if ``slide.noise_std > 0``);
        an int is a seed; ``None`` means seed 0, so runs are reproducible.
    label : str
        Name for plots and tables (default: ``str(controller)``).

    Returns
    -------
    SlideResponse
        ``t, r, y`` (true angle, rad), ``u`` (applied current, A), ``stable``,
        and the IMC internals ``y_measured``, ``tau_hat``, ``tau_r``, ``i_imc``.
        A diverging run has ``stable=False``, a ``message`` and NaN samples from
        the divergence on.
    """
    if not isinstance(slide, LinearSlide):
        raise TypeError(f"slide must be a LinearSlide, got {type(slide).__name__}")
    if not isinstance(controller, IMC):
        raise TypeError(f"controller must be an IMC, got {type(controller).__name__}")
    t = check.time_vector(t)
    n = t.size
    dt = check.uniform_step(t)
    r = check.signal("r", r, n)
    dist = check.signal("disturbance", disturbance, n)
    every = whole_steps(controller.Ts, dt, "the controller's Ts")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(0 if rng is None else rng)
    plant = SlideTable(slide, 1, dt, max(1, math.ceil(_SUBSTEPS_PER_TICK / every)))
    i_max, load = slide.i_max, slide.load
    c = controller
    Ts, gain_model, alpha = c.Ts, c.Km / c.J, c.alpha
    pid = c.pid
    law = pid.law(Ts)
    limit = DIVERGED * max(float(np.max(np.abs(r))), slide.resolution, 1e-6)

    y_true, u_out, y_meas_out = np.empty(n), np.empty(n), np.empty(n)
    tau_hat_out, tau_r_out, i_imc_out = np.empty(n), np.empty(n), np.empty(n)
    y1 = y2 = None  # previous two encoder readings
    i1 = i2 = 0.0   # previous two applied currents
    z = 0.0         # filtered modelling error (rad/s²)
    i = ym = tau_hat = i_imc = 0.0
    stable, message = True, ""
    for k in range(n):
        theta = float(plant.theta[0])
        if k % every == 0:
            ym = slide.measure(theta, rng)
            if y1 is None:
                y1 = y2 = ym  # at rest before the first tick
            omega_hat = (ym - y1) / Ts
            a_meas = (ym - 2 * y1 + y2) / Ts ** 2
            a_pred = gain_model * 0.5 * (i1 + i2)
            z = alpha * z + (1 - alpha) * (a_pred - a_meas)
            tau_hat = c.J * z
            i_imc = tau_hat / c.Km if c.enabled else 0.0
            e = c.kp_pos * (r[k] - ym) - omega_hat
            # The PID's output limits this tick are what the drive's ±i_max leaves after
            # the IMC's share, so its anti-windup sees the clip that really acts.
            lo, hi = pid_limits(pid, -i_max - i_imc, i_max - i_imc)
            i_pid = float(law.update(e, u_min=lo, u_max=hi))
            i = min(max(i_pid + i_imc, -i_max), i_max)
            y2, y1, i2, i1 = y1, ym, i1, i
        y_true[k], u_out[k], y_meas_out[k] = theta, i, ym
        tau_hat_out[k], i_imc_out[k] = tau_hat, i_imc
        tau_r_out[k] = float(plant.friction[0]) + load + dist[k]
        if not (abs(theta) < limit and math.isfinite(plant.omega[0])):
            stable = False
            message = f"position diverged (|θ| > {limit:g} rad) at t = {t[k]:g} s"
            for arr in (y_true, u_out, y_meas_out, tau_hat_out, tau_r_out, i_imc_out):
                arr[k:] = np.nan
            break
        plant.advance(i, dist[k])
    return SlideResponse(t, r, y_true, u_out, stable, message, label or str(controller),
                         "position θ (rad)", "current i (A)", y_meas_out, tau_hat_out,
                         tau_r_out, i_imc_out)
