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
  run by :func:`labkit.controllers.pid_update` (the sampled law used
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

from . import _validate as check
from .controllers import IMC, PID, pid_update
from .sim import Response

__all__ = ["LinearSlide", "IMC", "SlideResponse", "simulate_slide"]

# The plant is integrated at this many steps per controller tick (at least).
_SUBSTEPS_PER_TICK = 20
# A position this many times larger than the reference scale counts as diverged.
_DIVERGED = 1e6


@dataclass(frozen=True)
class LinearSlide:
    """The linear slide of Mekid & Olejniczak (2000) as the controller sees it.

    ``J·θ̈ = Km·i − τ_f − load − τ_d(t)`` with a Dahl prerolling friction
    (a bristle model, unknown to the controller)::

        dτ_f/dt = sigma·(θ̇ − |θ̇|·τ_f/tau_c)

    i.e. dτ_f/dθ = sigma·(1 − τ_f/tau_c·sign θ̇): for small displacements the
    contact is a spring of stiffness ``sigma`` (prerolling, about tau_c/sigma
    of travel), for large ones the torque saturates at ±tau_c (rolling).

    From the paper: the current-driven model (eqs. 1–4), the 100 kg table,
    the ±6 A current range, the 16 nm linear encoder, the 330 Hz control rate
    (in :class:`IMC`), prerolling friction as the main unmodelled effect.
    labkit's choices (the paper gives no numbers): a 10 mm roller, so J = 100 kg
    × (10 mm)² = 0.01 kg·m² reflected to the roller and one 16 nm encoder count
    is 1.6 µrad; Km = 0.5 N·m/A; a 2 N rolling resistance at the table
    (tau_c = 0.02 N·m) reached after a few µm of prerolling (sigma = 50 N·m/rad:
    tau_c/sigma = 0.4 mrad, 4 µm of table travel).

    Parameters
    ----------
    J : float
        Inertia reflected to the roller (kg·m²).
    Km : float
        Torque constant (N·m/A).
    i_max : float
        Current limit (A), symmetric.
    tau_c : float
        Dahl saturation (rolling) friction torque (N·m); 0 removes the friction.
    sigma : float
        Dahl rest stiffness (N·m/rad).
    load : float
        Constant resistant torque (N·m), e.g. the bar crushing under the
        roller's preload; positive opposes positive motion.
    resolution : float
        Encoder quantisation (rad per count); 0 means a perfect position sensor.
    noise_std : float
        Standard deviation of white noise added to the position reading (rad),
        before quantisation.
    """

    J: float = 0.01
    Km: float = 0.5
    i_max: float = 6.0
    tau_c: float = 0.02
    sigma: float = 50.0
    load: float = 0.0
    resolution: float = 1.6e-6
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        for name in ("J", "Km", "i_max", "sigma"):
            object.__setattr__(self, name,
                               check.positive(name, getattr(self, name), where="LinearSlide"))
        for name in ("tau_c", "resolution", "noise_std"):
            object.__setattr__(self, name,
                               check.nonnegative(name, getattr(self, name), where="LinearSlide"))
        object.__setattr__(self, "load", check.finite("load", self.load, where="LinearSlide"))

    @property
    def prerolling_distance(self) -> float:
        """tau_c/sigma (rad): the travel over which the friction builds up."""
        return self.tau_c / self.sigma

    def measure(self, theta: float, rng: np.random.Generator | None) -> float:
        """Encoder reading (rad) of the true angle ``theta``: noise, then whole counts × resolution.

        Counts are floor(θ/resolution), as an incremental encoder counts edges;
        ``rng`` is needed only when ``noise_std > 0``.
        """
        y = theta
        if self.noise_std > 0:
            if rng is None:
                raise ValueError("LinearSlide.measure: rng is needed when noise_std > 0")
            y += self.noise_std * rng.standard_normal()
        if self.resolution > 0:
            y = self.resolution * math.floor(y / self.resolution + 1e-9)
        return y


def _pid_limits(pid: PID, drive_lo: float, drive_hi: float) -> tuple[float, float]:
    """The PID's own limits intersected with the drive's room (A). When they do not meet (the
    IMC's share alone pushes the room outside the PID's range) the PID is pinned at its own
    limit nearest the room."""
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
        ±``band`` (rad); 0 if it never leaves the band, the record's rest if it never returns."""
        late = self.t >= after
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
    ratio = controller.Ts / dt
    every = round(ratio)
    if every < 1 or abs(ratio - every) > 1e-6 * ratio:
        raise ValueError(f"controller Ts ({controller.Ts:g} s) must be a whole number of grid "
                         f"steps ({dt:g} s)")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(0 if rng is None else rng)
    sub = max(1, math.ceil(_SUBSTEPS_PER_TICK / every))
    h = dt / sub

    J, Km, i_max = slide.J, slide.Km, slide.i_max
    tau_c, sig, load = slide.tau_c, slide.sigma, slide.load
    c = controller
    Ts, gain_model, alpha = c.Ts, c.Km / c.J, c.alpha
    pid = c.pid
    a_d, c_d = pid.discretization(Ts)
    state = pid.initial_state()
    limit = _DIVERGED * max(float(np.max(np.abs(r))), slide.resolution, 1e-6)

    y_true, u_out, y_meas_out = np.empty(n), np.empty(n), np.empty(n)
    tau_hat_out, tau_r_out, i_imc_out = np.empty(n), np.empty(n), np.empty(n)
    theta = omega = tau_f = 0.0
    y1 = y2 = None  # previous two encoder readings
    i1 = i2 = 0.0   # previous two applied currents
    z = 0.0         # filtered modelling error (rad/s²)
    i = ym = tau_hat = i_imc = 0.0
    stable, message = True, ""
    for k in range(n):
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
            lo, hi = _pid_limits(pid, -i_max - i_imc, i_max - i_imc)
            i_pid = float(pid_update(state, np.float64(e), pid.kp, pid.ki, Ts, a_d, c_d,
                                     lo, hi, pid.anti_windup))
            i = min(max(i_pid + i_imc, -i_max), i_max)
            y2, y1, i2, i1 = y1, ym, i1, i
        y_true[k], u_out[k], y_meas_out[k] = theta, i, ym
        tau_hat_out[k], i_imc_out[k] = tau_hat, i_imc
        tau_r_out[k] = tau_f + load + dist[k]
        if not (abs(theta) < limit and math.isfinite(omega)):
            stable = False
            message = f"position diverged (|θ| > {limit:g} rad) at t = {t[k]:g} s"
            for arr in (y_true, u_out, y_meas_out, tau_hat_out, tau_r_out, i_imc_out):
                arr[k:] = np.nan
            break
        drive = Km * i - load - dist[k]
        for _ in range(sub):
            acc = (drive - tau_f) / J
            theta += omega * h + 0.5 * acc * h * h
            omega += acc * h
            if tau_c > 0:  # Dahl, implicit in τ_f so |τ_f| stays below tau_c
                tau_f = (tau_f + sig * omega * h) / (1 + sig * abs(omega) * h / tau_c)
    return SlideResponse(t, r, y_true, u_out, stable, message, label or str(controller),
                         "position θ (rad)", "current i (A)", y_meas_out, tau_hat_out,
                         tau_r_out, i_imc_out)
