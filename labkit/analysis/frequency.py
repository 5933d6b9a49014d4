"""The frequency response of a loop: margins, sensitivity, the ultimate point, a lead design.

Conventions
-----------
* ``loop`` is the open-loop transfer function L(s) = C(s)·G(s) (or L(z), discrete) of a
  unity negative-feedback loop; the closed loop is T = L/(1 + L), the sensitivity
  S = 1/(1 + L).
* Frequencies are in rad/s, phases in degrees, gains as ratios (``*_db`` properties give
  decibels).
* The margins are python-control's (:func:`control.margin`), so a notebook's numbers are
  the library's; this module adds what python-control does not report in one call: the
  sensitivity peak Ms and where it is, the complementary peak Mt, the closed loop's
  stability, and the Ziegler–Nichols ultimate point read off the plant's phase crossover.
* :func:`lead_for_phase_margin` is the textbook one-shot lead design (Ogata §7-11): written
  here because it *is* the lesson, and checked against :func:`control.margin`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import control as ct
import numpy as np

from .._base import validate as check
from .._base.linalg import siso_polynomials

__all__ = ["LoopMargins", "loop_margins", "UltimatePoint", "ultimate_point",
           "lead_for_phase_margin", "frequency_grid", "evaluate", "frequency_at_phase"]


def frequency_grid(loop, points: int = 600, *, decades_beyond: float = 1.5) -> np.ndarray:
    """A log-spaced grid (rad/s) around every pole and zero of ``loop``.

    Parameters
    ----------
    loop : control.LTI
        Continuous or discrete; a discrete grid stops at the Nyquist frequency π/Ts.
    points : int
        Number of frequencies.
    decades_beyond : float
        Decades below the slowest and above the fastest pole or zero.

    Returns
    -------
    numpy.ndarray
        Increasing frequencies (rad/s).

    Raises
    ------
    ValueError
        If ``points`` is not a whole number >= 1 or ``decades_beyond`` is not a finite
        number >= 0, each named.
    """
    points = check.count("points", points, 1, where="frequency_grid")
    check.nonnegative("decades_beyond", decades_beyond, where="frequency_grid")
    roots = np.concatenate([np.atleast_1d(loop.poles()), np.atleast_1d(loop.zeros())])
    if loop.isdtime(strict=True):
        roots = np.log(roots[np.abs(roots) > 0].astype(complex)) / loop.dt
    speeds = np.abs(roots[np.isfinite(roots)])
    speeds = speeds[speeds > 1e-9]
    lo, hi = (speeds.min(), speeds.max()) if speeds.size else (1.0, 1.0)
    lo, hi = lo / 10 ** decades_beyond, hi * 10 ** decades_beyond
    if loop.isdtime(strict=True):
        hi = math.pi / loop.dt
        lo = min(lo, hi / 1e3)
    return np.logspace(math.log10(lo), math.log10(hi), points)


def evaluate(loop, omega) -> np.ndarray:
    """L(jω) (or L(e^{jωTs}) for a discrete loop) as complex numbers.

    Parameters
    ----------
    loop : control.LTI
        Single input, single output.
    omega : array_like
        Frequencies (rad/s).

    Returns
    -------
    numpy.ndarray of complex

    Raises
    ------
    ValueError
        If ``omega`` is not a finite number or an array of them.
    """
    check.frequencies("omega", omega, where="evaluate", signed=True)
    return np.asarray(loop(np.exp(1j * np.asarray(omega) * loop.dt)
                           if loop.isdtime(strict=True) else 1j * np.asarray(omega)),
                      dtype=complex).reshape(-1)


def frequency_at_phase(loop, phase: float, omega=None) -> float:
    """The lowest frequency (rad/s) at which the phase of ``loop`` falls to ``phase`` degrees.

    The phase is unwrapped from the lowest frequency of the grid (as a Bode plot draws
    it), and the crossing refined by bisection between grid points.

    Parameters
    ----------
    loop : control.LTI
        Continuous or discrete.
    phase : float
        The phase (degrees), e.g. −180 for the phase crossover, −167 for the point a relay
        with hysteresis oscillates at.
    omega : array_like, optional
        The grid searched; :func:`frequency_grid` by default.

    Returns
    -------
    float
        ω (rad/s), or ``nan`` if the phase never reaches ``phase`` on the grid.

    Raises
    ------
    ValueError
        If ``phase`` is not a finite number.
    """
    phase = check.finite("phase", phase, where="frequency_at_phase")
    omega = frequency_grid(loop, 2000) if omega is None else np.asarray(omega, float)
    unwrapped = np.degrees(np.unwrap(np.angle(evaluate(loop, omega))))
    below = np.flatnonzero(unwrapped <= phase)
    if below.size == 0 or below[0] == 0:
        return math.nan
    lo, hi = omega[below[0] - 1], omega[below[0]]
    at_hi, ref = unwrapped[below[0]], np.angle(evaluate(loop, [hi])[0])

    def unwrapped_at(w: float) -> float:  # on the branch of the grid's value at hi
        step = np.angle(evaluate(loop, [w])[0]) - ref
        return at_hi + math.degrees((step + math.pi) % (2 * math.pi) - math.pi)

    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if unwrapped_at(mid) > phase else (lo, mid)
    return math.sqrt(lo * hi)


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins and sensitivity peaks of a unity-feedback loop.

    Attributes
    ----------
    gain_margin : float
        Factor by which the loop gain may grow before the closed loop is unstable
        (``inf`` when the phase never crosses −180°).
    phase_margin : float
        Degrees of extra phase lag the loop takes at its gain crossover (``inf`` when
        |L| never crosses 1).
    phase_crossover : float
        Where the phase crosses −180° (rad/s), ``nan`` if nowhere.
    gain_crossover : float
        Where |L| crosses 1 (rad/s), ``nan`` if nowhere.
    sensitivity_peak, sensitivity_peak_at : float
        Ms = max |S(jω)| and where (rad/s). 1/Ms is the shortest distance from the
        Nyquist curve to −1; Ms < 2 (6 dB) is the usual robustness target.
    complementary_peak : float
        Mt = max |T(jω)|, the closed loop's resonance peak.
    stable : bool
        True when every closed-loop pole is in the left half-plane (inside the unit
        circle for a discrete loop).
    """

    gain_margin: float
    phase_margin: float
    phase_crossover: float
    gain_crossover: float
    sensitivity_peak: float
    sensitivity_peak_at: float
    complementary_peak: float
    stable: bool

    @property
    def gain_margin_db(self) -> float:
        """The gain margin in dB (``inf`` when there is none to reach)."""
        return 20 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    @property
    def sensitivity_peak_db(self) -> float:
        """Ms in dB."""
        return 20 * math.log10(self.sensitivity_peak)

    def __str__(self) -> str:
        gm = ("GM ∞" if math.isinf(self.gain_margin)
              else f"GM {self.gain_margin:.3g} ({self.gain_margin_db:.1f} dB) "
                   f"at {self.phase_crossover:.4g} rad/s")
        pm = ("PM ∞" if math.isinf(self.phase_margin)
              else f"PM {self.phase_margin:.1f}° at {self.gain_crossover:.4g} rad/s")
        state = "stable" if self.stable else "UNSTABLE closed loop"
        return (f"{gm}, {pm}, Ms {self.sensitivity_peak:.2f} ({self.sensitivity_peak_db:.1f} dB) "
                f"at {self.sensitivity_peak_at:.4g} rad/s, Mt {self.complementary_peak:.2f}"
                f" — {state}")


def _closed_loop_stable(loop) -> bool:
    num, den = siso_polynomials(loop)
    poles = np.roots(np.polyadd(den, num))
    if loop.isdtime(strict=True):
        return bool(np.all(np.abs(poles) < 1.0))
    return bool(np.all(poles.real < 0.0))


def loop_margins(loop, omega=None) -> LoopMargins:
    """Gain and phase margins (python-control's), Ms, Mt and closed-loop stability of ``loop``.

    Parameters
    ----------
    loop : control.TransferFunction
        Open-loop L = C·G, continuous or discrete, single input and output.
    omega : array_like, optional
        Frequencies (rad/s) searched for the peaks of |S| and |T|; :func:`frequency_grid`
        by default. The peak is refined between the grid's neighbours of its largest value.

    Returns
    -------
    LoopMargins

    Raises
    ------
    ValueError
        If ``loop`` is not a python-control system, or not single-input single-output.
    """
    if not isinstance(loop, ct.LTI):
        raise ValueError(f"loop_margins: loop must be a python-control system (a "
                         f"TransferFunction or StateSpace, e.g. control.tf(...)), got {loop!r}")
    if loop.ninputs != 1 or loop.noutputs != 1:
        raise ValueError(f"loop_margins: a single-input single-output loop is needed, got "
                         f"{loop.ninputs} inputs and {loop.noutputs} outputs")
    if isinstance(loop, ct.StateSpace):
        loop = ct.tf(loop)        # the grid and the peaks are evaluated on its polynomials
    with warnings.catch_warnings():
        # python-control says when it falls back from polynomial roots to its frequency
        # grid for accuracy: the margins are then still its own, and the best it has
        warnings.filterwarnings("ignore", "stability_margins: Falling back", UserWarning)
        gm, pm, w_pc, w_gc = ct.margin(loop)
    omega = frequency_grid(loop, 2000) if omega is None else np.asarray(omega, float)
    ms, ms_at = _peak(lambda w: np.abs(1.0 / (1.0 + evaluate(loop, w))), omega)
    mt, _ = _peak(lambda w: np.abs(evaluate(loop, w) / (1.0 + evaluate(loop, w))), omega)
    gm = math.inf if gm is None or not np.isfinite(gm) else float(gm)
    pm = math.inf if pm is None or not np.isfinite(pm) else float(pm)
    return LoopMargins(gain_margin=gm, phase_margin=pm,
                       phase_crossover=float(w_pc) if np.isfinite(gm) else math.nan,
                       gain_crossover=float(w_gc) if np.isfinite(pm) else math.nan,
                       sensitivity_peak=ms, sensitivity_peak_at=ms_at,
                       complementary_peak=mt, stable=_closed_loop_stable(loop))


def _peak(magnitude, omega: np.ndarray) -> tuple[float, float]:
    """Largest value of ``magnitude(ω)`` on ``omega``, refined by golden-section search."""
    values = magnitude(omega)
    i = int(np.nanargmax(values))
    lo, hi = omega[max(i - 1, 0)], omega[min(i + 1, omega.size - 1)]
    golden = (math.sqrt(5) - 1) / 2
    for _ in range(40):
        a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
        if magnitude(np.array([a]))[0] > magnitude(np.array([b]))[0]:
            hi = b
        else:
            lo = a
    w = (lo + hi) / 2
    best = float(magnitude(np.array([w]))[0])
    return (best, float(w)) if best >= values[i] else (float(values[i]), float(omega[i]))


@dataclass(frozen=True)
class UltimatePoint:
    """Where a proportional loop reaches the stability limit: Ziegler–Nichols' Ku and Tu.

    Attributes
    ----------
    Ku : float
        The proportional gain that puts L = Ku·G through −1 (``inf`` if the phase of G
        never reaches −180°: no P gain makes the loop oscillate).
    Tu : float
        The period of that oscillation, 2π/ω180 (s); ``nan`` when Ku is infinite.
    omega : float
        ω180, the phase crossover of G (rad/s).
    """

    Ku: float
    Tu: float
    omega: float

    def __str__(self) -> str:
        if math.isinf(self.Ku):
            return "Ku = ∞: the phase never reaches −180°, no P gain makes this loop oscillate"
        return f"Ku = {self.Ku:.4g}, Tu = {self.Tu * 1e3:.4g} ms (ω180 = {self.omega:.4g} rad/s)"


def ultimate_point(plant) -> UltimatePoint:
    """Ku and Tu of ``plant`` read off its frequency response, as a Bode plot shows them.

    Ku = 1/|G(jω180)| is the plant's gain margin under a unit P gain; Tu = 2π/ω180.

    Parameters
    ----------
    plant : control.LTI
        G(s) (or G(z)), everything in the loop but the P gain: include sensor filters and
        delays (a Padé approximation, or a discrete model) — they set ω180.

    Returns
    -------
    UltimatePoint
    """
    gm, _, w_pc, _ = ct.margin(plant)
    if gm is None or not np.isfinite(gm) or not np.isfinite(w_pc) or w_pc <= 0:
        return UltimatePoint(math.inf, math.nan, math.nan)
    return UltimatePoint(float(gm), 2 * math.pi / float(w_pc), float(w_pc))


def lead_for_phase_margin(plant, phase_margin: float, crossover: float, *,
                          gain: float = 1.0) -> ct.TransferFunction:
    """A lead compensator that puts the gain crossover at ``crossover`` with ``phase_margin``.

    C(s) = Kc·(T s + 1)/(α T s + 1), α < 1, with its largest phase lead φ placed at the
    crossover (T = 1/(ωc √α)), φ = PM − 180° − ∠(gain·G(jωc)), α = (1 − sin φ)/(1 + sin φ),
    and Kc making |C·gain·G(jωc)| = 1.

    Parameters
    ----------
    plant : control.TransferFunction
        G(s), continuous.
    phase_margin : float
        Target phase margin (degrees), 0 < PM < 180.
    crossover : float
        Target gain crossover ωc (rad/s).
    gain : float
        A gain already chosen (e.g. for a steady-state error) in series with G; the lead's
        Kc includes it.

    Returns
    -------
    control.TransferFunction
        C(s), input the error, output the plant input.

    Raises
    ------
    ValueError
        If one lead cannot give the phase asked (needed lead ≤ 0° or ≥ 90°): a lag (or
        nothing) or two leads in series is the answer then, and the message says which;
        or if ``phase_margin``, ``crossover`` or ``gain`` is not a finite number (each named).
    """
    phase_margin = check.finite("phase_margin", phase_margin, where="lead_for_phase_margin")
    crossover = check.positive("crossover", crossover, where="lead_for_phase_margin")
    check.finite("gain", gain, where="lead_for_phase_margin")
    if not 0 < phase_margin < 180:
        raise ValueError(f"lead_for_phase_margin: phase_margin must be between 0 and 180°, "
                         f"got {phase_margin}")
    g = gain * evaluate(plant, [crossover])[0]
    phase = math.degrees(np.angle(g))
    phase = (phase + 360.0) % 360.0 - 360.0  # the plant's phase as a lag, −360 … 0
    needed = phase_margin - 180.0 - phase
    if needed <= 0:
        raise ValueError(f"lead_for_phase_margin: at {crossover:g} rad/s the plant already "
                         f"has {180 + phase:.1f}° of phase margin (> {phase_margin}°): no lead "
                         "is needed — a gain (or a lag) sets the crossover")
    if needed >= 90:
        raise ValueError(f"lead_for_phase_margin: {needed:.1f}° of lead is needed at "
                         f"{crossover:g} rad/s; one lead gives less than 90° — use two in "
                         "series or a lower crossover")
    s = math.sin(math.radians(needed))
    alpha = (1 - s) / (1 + s)
    T = 1 / (crossover * math.sqrt(alpha))
    kc = math.sqrt(alpha) / abs(g)  # |lead(jωc)| = 1/√α
    return ct.tf([gain * kc * T, gain * kc], [alpha * T, 1.0], inputs="e", outputs="u")
