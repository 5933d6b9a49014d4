"""What a rig measures: tachometer through a level shifter, RC filter and ADC; quadrature encoder.

These turn a simulated plant's true speed or angle into the numbers an Arduino
would report, with the imperfections that make data-driven modelling worth
teaching: quantisation, noise, filtering lag, a measuring range. The virtual
rig and the scripts that make ``data/`` use them; seeded generators make every
draw repeatable.

scipy.signal is imported where it is used: the virtual rig imports this module and never
needs it (1.5 s; ``tests/system/test_first_run.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._base import validate as check

__all__ = ["Tachometer", "Encoder", "RPM"]

RPM = 2 * math.pi / 60
"""rad/s per rpm."""


@dataclass(frozen=True)
class Tachometer:
    """A DC tachometer read by a microcontroller's ADC.

    The chain of the first-principles-vs-data-driven paper: the tachometer
    gives ``volts_per_krpm`` per 1000 rpm (1.9 V there), a resistive level
    shifter scales its range onto the ADC's 0–``v_ref`` input, an RC low-pass
    filter removes brush noise, and a ``bits``-bit ADC samples it. The host
    reports speed = ADC code converted back with the nominal gains, so the
    reported speed carries the filter lag, the noise and the quantisation.

    Parameters
    ----------
    volts_per_krpm : float
        Tachometer constant (V per 1000 rpm).
    full_scale_rpm : float
        Speed that maps to ``v_ref`` after the level shifter (rpm); faster clips.
    rc_time_constant : float
        RC filter time constant (s).
    bits : int
        ADC resolution.
    v_ref : float
        ADC reference (V).
    noise_rms : float
        Electrical noise at the ADC input (V rms), white at the sample rate.
    bidirectional : bool
        If True, the shifter maps −full scale…+full scale onto 0…v_ref (mid-scale
        is zero speed); if False (the paper's circuit) only forward speed is read
        and reverse speed reads 0.

    Raises
    ------
    ValueError
        If a setting is not a finite number in range or ``bits`` is not a whole
        number >= 1, each named.
    """

    volts_per_krpm: float = 1.9
    full_scale_rpm: float = 4500.0
    rc_time_constant: float = 2e-3
    bits: int = 10
    v_ref: float = 5.0
    noise_rms: float = 0.004
    bidirectional: bool = False

    def __post_init__(self) -> None:
        for name in ("volts_per_krpm", "full_scale_rpm", "v_ref"):
            check.positive(name, getattr(self, name), where="Tachometer")
        check.nonnegative("rc_time_constant", self.rc_time_constant, where="Tachometer")
        check.nonnegative("noise_rms", self.noise_rms, where="Tachometer")
        check.count("bits", self.bits, 1, where="Tachometer")

    @property
    def resolution(self) -> float:
        """Speed per ADC code (rad/s)."""
        span = 2 * self.full_scale_rpm if self.bidirectional else self.full_scale_rpm
        return span * RPM / (2 ** self.bits - 1)

    def measure(self, t, omega, *, rng: np.random.Generator) -> np.ndarray:
        """Reported speed (rad/s) at times ``t`` for true speed ``omega`` (rad/s).

        The RC filter is discretised exactly for a signal held between samples.

        Parameters
        ----------
        t : array_like, shape (n,)
            Uniformly spaced sample times (s).
        omega : float or array_like, shape (n,)
            True speed (rad/s) at those times.
        rng : numpy.random.Generator
            Draws the ADC input noise (seed it for a repeatable reading).

        Returns
        -------
        numpy.ndarray, shape (n,)
            Reported speed (rad/s), in steps of :attr:`resolution` and clipped to the
            measuring range (0 to full scale, or ± full scale if ``bidirectional``).
        """
        t = check.time_vector(t)
        dt = check.uniform_step(t)
        omega = check.signal("omega", omega, t.size)
        fs = self.full_scale_rpm * RPM
        # Normalised ADC input 0..1 after the level shifter.
        if self.bidirectional:
            x = 0.5 + 0.5 * omega / fs
        else:
            x = omega / fs
        if self.rc_time_constant > 0:
            # Exact for an input held over each sample: v[n] = a·v[n−1] + (1 − a)·x[n−1],
            # starting settled at x[0].
            from scipy.signal import lfilter

            a = math.exp(-dt / self.rc_time_constant)
            x = lfilter([0.0, 1 - a], [1, -a], x, zi=[x[0]])[0]
        x = x + rng.normal(0.0, self.noise_rms / self.v_ref, size=x.shape)
        top = 2 ** self.bits - 1
        code = np.clip(np.round(x * top), 0, top)
        if self.bidirectional:
            return (code / top - 0.5) * 2 * fs
        return code / top * fs


@dataclass(frozen=True)
class Encoder:
    """An incremental encoder counted by the board.

    Parameters
    ----------
    counts_per_rev : int
        Counts per shaft revolution after decoding (pulses × edges counted).

    Raises
    ------
    ValueError
        If ``counts_per_rev`` is not a whole number >= 1.
    """

    counts_per_rev: int = 400

    def __post_init__(self) -> None:
        check.count("counts_per_rev", self.counts_per_rev, 1, where="Encoder")

    def counts(self, theta) -> np.ndarray:
        """Counter value for shaft angle ``theta`` (rad), starting from 0.

        Parameters
        ----------
        theta : float or array_like
            Shaft angle (rad) from the position where the counter was zeroed.

        Returns
        -------
        numpy.ndarray of int64
            floor(θ/2π × ``counts_per_rev``), same shape as ``theta``.
        """
        theta = np.asarray(theta, dtype=float)
        return np.floor(theta / (2 * math.pi) * self.counts_per_rev + 1e-9).astype(np.int64)

    def angle(self, counts) -> np.ndarray:
        """Angle (rad) that a count represents.

        Parameters
        ----------
        counts : int or array_like
            Counter values.

        Returns
        -------
        numpy.ndarray
            The angles (rad), same shape as ``counts``.
        """
        return np.asarray(counts, dtype=float) * 2 * math.pi / self.counts_per_rev

    def speed(self, counts, dt: float) -> np.ndarray:
        """Speed estimate (rad/s) from count differences over each sample (first sample 0).

        Parameters
        ----------
        counts : array_like, shape (n,)
            Counter values at successive samples.
        dt : float
            Sample time (s), > 0.

        Returns
        -------
        numpy.ndarray, shape (n,)
            Backward-difference speed (rad/s); the first value is 0.

        Raises
        ------
        ValueError
            If ``dt`` is not a finite number > 0.
        """
        d = np.diff(np.asarray(counts, dtype=float), prepend=counts[0])
        return d * 2 * math.pi / self.counts_per_rev / check.positive("dt", dt)
