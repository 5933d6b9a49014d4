"""The high-precision linear slide of Mekid & Olejniczak (2000): a current-driven table on a
friction roller, with Dahl prerolling friction and a quantising encoder.

Conventions: angles are the motor/roller angle θ (rad), torques in N·m, currents in A. A
resistant torque is positive when it opposes positive motion. The loop around it (IMC) is in
:mod:`labkit.controllers._imc`; :func:`labkit.sim.simulate_slide` steps the two together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._base import validate as check

__all__ = ["LinearSlide"]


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

        Parameters
        ----------
        theta : float
            True roller angle (rad).
        rng : numpy.random.Generator or None
            Source of the reading noise; may be None when ``noise_std`` is 0.

        Returns
        -------
        float
            The reading (rad): a whole number of ``resolution`` steps, or the noisy angle
            itself when ``resolution`` is 0.

        Raises
        ------
        ValueError
            If ``noise_std > 0`` and ``rng`` is None.
        """
        y = theta
        if self.noise_std > 0:
            if rng is None:
                raise ValueError("LinearSlide.measure: rng is needed when noise_std > 0")
            y += self.noise_std * rng.standard_normal()
        if self.resolution > 0:
            y = self.resolution * math.floor(y / self.resolution + 1e-9)
        return y
