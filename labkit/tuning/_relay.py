"""The ultimate-gain experiments a student runs on a rig, here on a simulated loop.

* :func:`relay_test` — Åström and Hägglund's relay feedback (1984): replace the
  controller by a relay u = bias ± d; the loop settles into a limit cycle at
  (nearly) the phase-crossover frequency, and the describing function of the
  relay gives Ku ≈ 4d/(πa) from the output amplitude a, with Tu the period (with a
  hysteresis ε, 4d/(π√(a² − ε²))). One short, safe experiment instead of hunting for the
  edge of instability.
* :func:`relay_from_data` — the same estimate from a *recorded* relay experiment, such as
  :meth:`labkit.rig.Rig.relay_test` (the board's relay at its 1 kHz tick).
Both give Ku, Tu for :func:`labkit.tuning._ziegler_nichols`; compare them with the
model's :func:`labkit.tuning.ultimate_gain` and with the classical P-gain sweep,
:func:`labkit.tuning._p_sweep`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import control as ct
import numpy as np

from .._base import validate as check
from ..data import Dataset
from ..sim import LoopPlant, Response, stepper
from ._ziegler_nichols import KuTuEstimate, NoUltimateGain, ultimate_gain

__all__ = ["RelayResult", "relay_test", "relay_from_data"]

_MIN_RELAY_SAMPLES = 6  # relay decisions per period below which the sampling sets the cycle


# ------------------------------------------------------------------ relay test
@dataclass
class RelayResult(KuTuEstimate):
    """Outcome of a relay-feedback experiment.

    Attributes
    ----------
    Ku : float
        Ultimate-gain estimate (plant-input unit per output unit): 4d/(π√(a² − ε²)),
        4d/(πa) without hysteresis; NaN when no sustained oscillation was found.
    Tu : float
        Ultimate-period estimate: the limit cycle's period (s); NaN when none.
    amplitude : float
        Output amplitude a, half the peak-to-peak over the measured periods
        (output unit); NaN if the relay never cycled.
    relay_amplitude : float
        The relay's d (plant-input unit).
    period : float
        Measured period of whatever cycle was seen (s), even an artefact; NaN if none.
    oscillating : bool
        True when a sustained limit cycle of the loop was found.
    converged : bool
        True when the last measured periods agree (period and amplitude within
        1 %): the transient had died out.
    message : str
        What was found, or why there is no estimate.
    t, y, u, e : numpy.ndarray
        The recorded run: time (s), output, relay output (plant input before
        any delay) and error setpoint − y, for plotting.
    hysteresis, bias, setpoint, dt : float
        Settings used (dt is the simulation step, or the record's sample time, s).
    """

    Ku: float
    Tu: float
    amplitude: float
    relay_amplitude: float
    period: float
    oscillating: bool
    converged: bool
    message: str
    t: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)
    e: np.ndarray = field(repr=False)
    hysteresis: float = 0.0
    bias: float = 0.0
    setpoint: float = 0.0
    dt: float = math.nan

    def response(self) -> Response:
        """The run as a :class:`labkit.sim.Response` (``r`` = the setpoint) for plotting.

        Returns
        -------
        Response
            ``y`` the output, ``u`` the relay output (plant-input unit), ``r`` constant.
        """
        return Response(self.t, np.full(self.t.size, self.setpoint), self.y, self.u,
                        label=f"relay test, d = {self.relay_amplitude:g}")

    def plot(self, axes=None, **line_kw):
        """Output and relay output against time (see :meth:`labkit.sim.Response.plot`).

        Parameters
        ----------
        axes : pair of matplotlib Axes, optional
            Where to draw; a new two-panel figure by default.
        **line_kw
            Line properties passed on to the plot.

        Returns
        -------
        matplotlib.figure.Figure
        """
        return self.response().plot(axes=axes, **line_kw)

    def __str__(self) -> str:
        return self.message


def relay_test(plant, *, amplitude: float = 1.0, hysteresis: float = 0.0, bias: float = 0.0,
               setpoint: float = 0.0, delay: float = 0.0, Ts: float | None = None,
               t_end: float | None = None, dt: float | None = None, periods: int = 4,
               output: str = "speed") -> RelayResult:
    """Relay-feedback experiment (Åström–Hägglund) on a simulated loop: Ku and Tu.

    The controller is replaced by a relay on the error e = setpoint − y::

        u = bias + d   if e >  ε     (or e >= 0 at the start)
        u = bias − d   if e < −ε     (between: u keeps its last value)

    The loop settles into a limit cycle; from the last ``periods`` full periods
    (after the transient) the output amplitude a (half the peak-to-peak) and the
    period give, by the relay's describing function (N(a) = 4d/(πa) without hysteresis;
    see :func:`relay_from_data` for ε > 0),

        Ku ≈ 4d/(π√(a² − ε²)),   Tu ≈ period.

    The describing function ignores the harmonics of the square wave, so the
    estimate is a few per cent off the model's Ku (4.6 % low, Tu 1.5 % long, on
    1000/(s²+11s+1010) with a 10 ms delay; 2.8 % low on 1/(s+1)³): the price
    of a safe experiment. A sampled relay (``Ts``) can only switch on samples,
    so with few samples per period its estimate is coarse.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace, DCMotor or identified model
        A SISO plant. A DCMotor with a voltage limit, friction or dead zone is
        simulated with them (as on the rig); a linear plant is stepped exactly
        (zero-order hold) at every ``dt``. An identified model's dead time is
        added to ``delay``.
    amplitude : float
        Relay amplitude d (plant-input unit, e.g. V), > 0.
    hysteresis : float
        Relay hysteresis ε (output unit), >= 0: it rejects noise, and shifts
        the measured point to where ∠G = −180° + asin(ε/a) (Ku, Tu slightly
        off; keep ε small against a).
    bias : float
        Constant added to the relay output (plant-input unit): the operating
        point. Choose the input that holds the output at ``setpoint``, so the
        cycle is symmetric (the estimate assumes it; the message says if not).
    setpoint : float
        Reference the relay switches about (output unit).
    delay : float
        Input dead time (s), simulated exactly (a shift by a whole number of
        steps; ``dt`` is adjusted so the delay is one).
    Ts : float, optional
        Relay sample time (s): the relay then decides only every ``Ts`` (a whole
        number of ``dt``), as a digital relay would. Default: every ``dt``.
    t_end : float, optional
        Length of the run (s). Default: run until the limit cycle has converged
        (``periods`` consecutive periods within 0.2 %), at most 60 expected periods.
    dt : float, optional
        Simulation step (s). Default: a thousandth of the expected period (from
        the model's phase crossover), or of the plant's fastest time scale.
    periods : int
        Number of final full periods measured (>= 2).
    output : {"speed", "position"}
        For a DCMotor: which output is fed back.

    Returns
    -------
    RelayResult
        ``Ku``, ``Tu``, the amplitude and the run itself; ``oscillating`` is
        False with a message saying why when no sustained oscillation was found
        (e.g. a second-order motor without delay: it only chatters at the
        simulation step).

    Raises
    ------
    ValueError
        If a setting is not a finite number in range, or ``periods`` is not a whole
        number >= 2, each named.
    """
    d = check.positive("amplitude", amplitude, where="relay_test")
    eps = check.nonnegative("hysteresis", hysteresis, where="relay_test")
    bias = check.finite("bias", bias, where="relay_test")
    setpoint = check.finite("setpoint", setpoint, where="relay_test")
    periods = check.count("periods", periods, 2, where="relay_test")
    loop = LoopPlant.of(plant, output)
    g, model_delay = loop.rational()
    delay = check.nonnegative("delay", delay, where="relay_test") + model_delay
    if Ts is not None:
        Ts = check.positive("Ts", Ts, where="relay_test")

    # What the model predicts (used to choose the grid, and to tell a real limit cycle
    # from one made only by the simulation step).
    try:
        expected = ultimate_gain(g, delay=delay, Ts=Ts if g.isctime() else None)
    except NoUltimateGain:
        expected = None
    dt_, hold, n_delay = _grid(g, dt, Ts, delay, expected)
    period_guess = expected.Tu if expected is not None else 1000 * dt_
    if t_end is None:
        k_max, adaptive = int(min(60 * period_guess / dt_, 2_000_000)), True
    else:
        t_end = check.positive("t_end", t_end, where="relay_test")
        k_max, adaptive = int(round(t_end / dt_)), False
    k_max = max(k_max, 10)

    # The rational model without the dead time, behind the dead time in whole steps (a
    # DCMotor keeps its nonlinearities: the relay runs on the plant as the rig would).
    stepped = loop if loop.motor is not None else LoopPlant.of(g)
    if stepped.d != 0:
        raise ValueError("relay_test needs a strictly proper plant (no direct feedthrough): "
                         "the relay would see its own output")
    plant_step = stepper(stepped, 1, dt_, delay_steps=n_delay)
    y_rec, u_rec = np.empty(k_max), np.empty(k_max)
    ups: list[int] = []
    high = True
    u = bias + d
    k_end = k_max
    k_give_up = int(10 * period_guess / dt_) if adaptive else k_max   # no switch by then
    for k in range(k_max):
        if k == k_give_up and not ups:
            k_end = k
            break
        yk = float(plant_step.output()[0])
        y_rec[k] = yk
        if k % hold == 0:
            e = setpoint - yk
            if k == 0:
                high = e >= 0
            elif high and e < -eps:
                high = False
            elif not high and e > eps:
                high = True
                ups.append(k)
                if adaptive and len(ups) > periods + 2 and \
                        _converged(y_rec, ups[-periods - 1:], 0.002):
                    u_rec[k] = bias + d
                    k_end = k + 1
                    break
            u = bias + d if high else bias - d
            if not math.isfinite(yk) or abs(yk) > 1e12:
                k_end = k + 1
                u_rec[k] = u
                break
        u_rec[k] = u
        plant_step.advance(np.array([u]))
    t = np.arange(k_end) * dt_
    y_rec, u_rec = y_rec[:k_end], u_rec[:k_end]
    e_rec = setpoint - y_rec
    return _relay_result(t, y_rec, u_rec, e_rec, ups, d, eps, bias, setpoint, dt_, hold,
                         periods, expected)


def _relay_ku(d: float, a: float, eps: float) -> float:
    """Ku from the describing function of a relay of amplitude d and hysteresis ε for an
    output amplitude a: 4d/(π√(a² − ε²)) (4d/(πa) for ε = 0); inf if a ≤ ε."""
    a_eff = math.sqrt(a * a - eps * eps) if a > eps else 0.0
    return 4 * d / (math.pi * a_eff) if a_eff > 0 else math.inf


def _ku_formula(eps: float) -> str:
    return "4d/(π√(a²−ε²))" if eps > 0 else "4d/(πa)"


def _eps_text(eps: float) -> str:
    return f", ε = {eps:g}" if eps > 0 else ""


def _too_short_cycle(period: float, step: float, a: float, converged: bool, common: dict,
                     unit: str, cure: str) -> RelayResult:
    """The result for a cycle only a few ``step`` s long: the sampling sets it, not the loop."""
    return RelayResult(math.nan, math.nan, a, period=period, oscillating=False,
                       converged=converged,
                       message=(f"no usable oscillation: the cycle (period {period:.3g} s) is "
                                f"only {period / step:.3g} {unit} long, so the relay's own "
                                "sampling sets it and the describing function does not "
                                f"apply; {cure}"), **common)


def _whole(x: float) -> bool:
    return abs(x - round(x)) <= 1e-6 * max(1.0, abs(x))


def _grid(g: ct.TransferFunction, dt, Ts, delay: float, expected) -> tuple[float, int, int]:
    """(simulation step, relay hold in steps, delay in steps), checked or chosen."""
    fixed = dt is not None or g.isdtime()
    if g.isdtime():
        step = float(g.dt)
        if dt is not None and abs(dt - step) > 1e-9 * step:
            raise ValueError(f"the plant is discrete with dt = {step:g} s; dt must equal it")
    elif dt is not None:
        step = check.positive("dt", dt, where="relay_test")
    else:
        step = _default_step(g, delay, expected, Ts)
    if not fixed:
        # Shrink the step so that Ts and the delay are whole numbers of it.
        if Ts is not None and delay > 0:
            frac = Fraction(delay / Ts).limit_denominator(1000)
            if abs(float(frac) - delay / Ts) > 1e-9 * delay / Ts:
                raise ValueError(f"the delay ({delay:g} s) and Ts ({Ts:g} s) have no common "
                                 "simulation step; give dt")
            q = frac.denominator
            step = Ts / (q * math.ceil(Ts / step / q))
        elif Ts is not None:
            step = Ts / math.ceil(Ts / step - 1e-9)
        elif delay > 0:
            step = delay / math.ceil(delay / step - 1e-9)
    hold = 1
    if Ts is not None:
        if not _whole(Ts / step) or round(Ts / step) < 1:
            raise ValueError(f"Ts = {Ts:g} s must be a whole number of steps dt = {step:g} s")
        hold = int(round(Ts / step))
    if not _whole(delay / step):
        raise ValueError(f"the delay ({delay:g} s) must be a whole number of simulation steps "
                         f"dt = {step:g} s: choose a dt that divides it")
    return step, hold, int(round(delay / step))


def _default_step(g: ct.TransferFunction, delay: float, expected, Ts) -> float:
    if expected is not None:
        return expected.Tu / 1000
    rates = [abs(p) for p in np.concatenate([g.poles(), g.zeros()]) if abs(p) > 0]
    if delay > 0:
        rates.append(1.0 / delay)
    if Ts is not None:
        rates.append(1.0 / Ts)
    fastest = max(rates) if rates else 1.0
    return 2 * np.pi / fastest / 1000


def _span(y: np.ndarray) -> float:
    """Peak-to-peak, ignoring NaN (NaN if there is nothing else)."""
    return float(np.nanmax(y) - np.nanmin(y)) if np.any(np.isfinite(y)) else math.nan


def _converged(y: np.ndarray, ups: list[int], tol: float) -> bool:
    """Whether consecutive periods (between up-switches) agree in length and amplitude, to
    within ``tol`` and the resolution of the record: one sample in length, two steps of a
    quantised measurement (an ADC's) in amplitude."""
    lengths = np.diff(ups).astype(float)
    amps = np.array([_span(y[a:b]) for a, b in zip(ups[:-1], ups[1:], strict=True)])
    if lengths.min() <= 0 or amps.max() <= 0:
        return False
    levels = np.unique(y[ups[0]:ups[-1]])
    quantum = float(np.min(np.diff(levels))) if levels.size > 1 else 0.0
    return bool(np.ptp(lengths) <= tol * lengths.mean() + 1.0
                and np.ptp(amps) <= tol * amps.mean() + 2 * quantum)


def _relay_result(t, y, u, e, ups, d, eps, bias, setpoint, dt, hold, periods,
                  expected) -> RelayResult:
    common = dict(relay_amplitude=d, t=t, y=y, u=u, e=e, hysteresis=eps, bias=bias,
                  setpoint=setpoint, dt=dt)
    if not np.all(np.isfinite(y)) or np.max(np.abs(y)) > 1e12:
        return RelayResult(math.nan, math.nan, math.nan, period=math.nan, oscillating=False,
                           converged=False,
                           message=("no sustained oscillation: the output diverged under the "
                                    "relay (an unstable plant, or a relay that pushes the "
                                    "wrong way: check the sign of the plant gain)"), **common)
    if len(ups) < periods + 1:
        return RelayResult(math.nan, math.nan, math.nan, period=math.nan, oscillating=False,
                           converged=False,
                           message=(f"no sustained oscillation found in {t[-1]:.4g} s: the "
                                    f"relay switched up only {len(ups)} time(s), fewer than "
                                    f"the {periods + 1} needed to measure {periods} periods "
                                    "(run longer with t_end, or check that the relay "
                                    "amplitude and hysteresis let the output cross the "
                                    "setpoint; a plant with a negative gain moves away from "
                                    "it: negate its output)"), **common)
    period, a, converged, notes = _limit_cycle(y, u, ups, periods, dt, bias, tol=0.01,
                                               longer=": run longer with t_end")
    ku = _relay_ku(d, a, eps)
    if expected is None:
        return RelayResult(math.nan, math.nan, a, period=period, oscillating=False,
                           converged=converged,
                           message=("no sustained oscillation of the loop: the model's loop "
                                    "has no ultimate gain (its phase never reaches −180°); the "
                                    f"relay only cycles at period {period:.3g} s with amplitude "
                                    f"{a:.3g}, set by the simulation step dt = {dt:.3g} s, and "
                                    "it shrinks as dt does. A delay, a sensor filter or a "
                                    "sampled relay (Ts) gives a real limit cycle"), **common)
    if period < _MIN_RELAY_SAMPLES * hold * dt:
        return _too_short_cycle(period, hold * dt, a, converged, common, "relay samples",
                                "relay faster (smaller Ts) or add the loop's real delay or "
                                "filter")
    msg = (f"relay test: limit cycle of amplitude a = {a:.4g} and period {period:.4g} s "
           f"with d = {d:g}{_eps_text(eps)} → Ku ≈ {_ku_formula(eps)} = {ku:.4g}, "
           f"Tu ≈ {period:.4g} s{notes}")
    return RelayResult(ku, period, a, period=period, oscillating=True, converged=converged,
                       message=msg, **common)


def _limit_cycle(y: np.ndarray, u: np.ndarray, ups, periods: int, dt: float, bias: float,
                 *, tol: float, longer: str) -> tuple[float, float, bool, str]:
    """Period (s), output amplitude a (half the peak-to-peak), convergence (periods and
    amplitudes within the fraction ``tol``) and remarks of the last ``periods`` full periods
    between the relay's up-switches ``ups``; ``longer`` ends the remark on an unconverged
    cycle (how to get a longer run)."""
    window = ups[-periods - 1:]
    period = float(np.mean(np.diff(window))) * dt
    a = _span(y[window[0]:window[-1]]) / 2
    converged = _converged(y, window, tol)
    notes = ""
    high_share = float(np.mean(u[window[0]:window[-1]] > bias))
    if abs(high_share - 0.5) > 0.1:
        notes += (f"; the cycle is asymmetric (relay high {100 * high_share:.0f} % of the "
                  "time): the describing function assumes a symmetric one, so set bias to the "
                  "input that holds the setpoint")
    if not converged and len(ups) - 1 >= 3 * periods:  # long past any transient
        notes += (f"; the periods differ from one another by more than {100 * tol:g} % "
                  f"(noise, on a cycle only {period / dt:.0f} samples long): Ku and Tu are "
                  f"the mean of the last {periods}; average more (periods=…) or raise the "
                  "hysteresis")
    elif not converged:
        notes += (f"; the last periods still differ by more than {100 * tol:g} % (the "
                  f"transient had not died out{longer})")
    return period, a, converged, notes


def relay_from_data(data, *, amplitude: float | None = None, hysteresis: float | None = None,
                    bias: float | None = None, setpoint: float | None = None,
                    periods: int = 4, tolerance: float = 0.1) -> RelayResult:
    """Ku and Tu from a recorded relay experiment (e.g. :meth:`labkit.rig.Rig.relay_test`).

    The relay's up-switches are found in the recorded input u (where it goes from
    ``bias − d`` to ``bias + d``). Over the last ``periods`` full periods between them
    (fewer if the record has fewer, at least 2) the period and the output amplitude a
    (half the peak-to-peak) give, by the describing function of a relay with hysteresis
    ε, N(a) = 4d/(πa²)·(√(a² − ε²) − jε), whose real-axis projection is used::

        Ku ≈ 4d / (π·√(a² − ε²)),    Tu ≈ the mean period.

    (:func:`relay_test` reports the same estimate from a simulation.) The estimate is as
    good as the record: a sampled relay switches only on samples, so with few samples a
    period Tu is coarse (each half-period is a whole number of samples), and sensor noise
    widens the peak-to-peak a little (Ku a little low).

    Parameters
    ----------
    data : Dataset or tuple (t, y, u)
        The recording: time (s, uniform), output (its unit, e.g. rad/s) and relay output
        (V). A :class:`labkit.data.Dataset` from ``Rig.relay_test`` carries the relay's
        settings in ``data.rig["relay"]`` and its reference in ``r``.
    amplitude : float, optional
        Relay amplitude d (V), > 0. Default: the recorded settings, else half the distance
        between the two levels of u.
    hysteresis : float, optional
        Relay hysteresis ε (output unit), >= 0. Default: the recorded settings; required
        for a tuple.
    bias : float, optional
        The relay's mid level (V). Default: the recorded settings, else midway between the
        two levels of u.
    setpoint : float, optional
        Reference the relay switched about (output unit), for the error column. Default:
        the median of ``r``, else the recorded settings, else 0.
    periods : int
        Number of final full periods measured (>= 2).
    tolerance : float
        The measured periods count as converged (``converged``) when their lengths (give
        or take one sample) and peak-to-peaks agree within this fraction. 10 % by default:
        sensor noise and ADC steps move each period's peaks in a record; :func:`relay_test`
        uses 1 % on its noise-free simulation.

    Returns
    -------
    RelayResult
        ``Ku``, ``Tu``, the amplitude and the record (``e`` = setpoint − y). ``oscillating``
        is False, with a message, when the cycle is only a few samples long (the sampling,
        not the loop, sets it: the describing function does not apply).

    Raises
    ------
    ValueError
        If the record holds fewer than 2 full periods of the relay or has missing samples
        (NaN: frames lost on the link), if a setting is missing or out of range, or if the
        amplitude does not exceed the hysteresis.
    """
    t, dt, y, u, r, settings = _relay_record(data)
    where = "relay_from_data"
    periods = check.count("periods", periods, 2, where=where)
    lo, hi = float(np.nanmin(u)), float(np.nanmax(u))
    d = check.positive("amplitude", _setting(amplitude, settings, "amplitude", (hi - lo) / 2),
                       where=where)
    bias = check.finite("bias", _setting(bias, settings, "bias", (hi + lo) / 2), where=where)
    eps = _setting(hysteresis, settings, "hysteresis", None)
    if eps is None:
        raise ValueError(f"{where}: give the relay's hysteresis (in the output's unit; 0 for "
                         "none): the record does not say it")
    eps = check.nonnegative("hysteresis", eps, where=where)
    if setpoint is None:
        setpoint = float(np.nanmedian(r)) if r is not None else settings.get("reference", 0.0)
    setpoint = check.finite("setpoint", setpoint, where=where)
    high = u > bias
    ups = list(np.flatnonzero(high[1:] & ~high[:-1]) + 1)
    if len(ups) < 3:
        raise ValueError(
            f"{where}: the record ({t[-1] - t[0]:.4g} s) holds {max(len(ups) - 1, 0)} full "
            "period(s) of the relay, fewer than the 2 needed for Tu: record longer (the "
            "transient and at least three periods), or check that the relay switched, i.e. "
            "that the output crossed the reference by more than the hysteresis")
    periods = min(periods, len(ups) - 1)
    tolerance = check.positive("tolerance", tolerance, where=where)
    period, a, converged, notes = _limit_cycle(y, u, ups, periods, dt, bias, tol=tolerance,
                                               longer=": record longer")
    common = dict(relay_amplitude=d, t=t, y=y, u=u, e=setpoint - y, hysteresis=eps,
                  bias=bias, setpoint=setpoint, dt=dt)
    if period < _MIN_RELAY_SAMPLES * dt:
        return _too_short_cycle(period, dt, a, converged, common, "samples",
                                "add hysteresis (it lengthens the cycle) or sample faster")
    if not a > eps:
        raise ValueError(f"{where}: the output amplitude a = {a:.4g} does not exceed the "
                         f"hysteresis ε = {eps:.4g}: not a relay limit cycle (noise larger "
                         "than the hysteresis, or the wrong hysteresis given)")
    ku = _relay_ku(d, a, eps)
    msg = (f"relay record: limit cycle of amplitude a = {a:.4g} and period {period:.4g} s "
           f"over the last {periods} periods, d = {d:g}{_eps_text(eps)} → "
           f"Ku ≈ {_ku_formula(eps)} = {ku:.4g}, Tu ≈ {period:.4g} s{notes}")
    return RelayResult(ku, period, a, period=period, oscillating=True, converged=converged,
                       message=msg, **common)


def _relay_record(data):
    """(t, dt, y, u, r or None, recorded relay settings) from a Dataset or a (t, y, u)."""
    if isinstance(data, Dataset):
        settings = dict(data.rig.get("relay") or {}) if isinstance(data.rig, dict) else {}
        t, y, u, r = data.t, data.y, data.u, data.r
    else:
        try:
            t, y, u = data
        except (TypeError, ValueError):
            raise ValueError("relay_from_data: data must be a labkit Dataset or a tuple "
                             f"(t, y, u), got {type(data).__name__}") from None
        settings, r = {}, None
    t = check.time_vector(t)
    dt = check.uniform_step(t, rtol=1e-3)
    y = np.asarray(y, dtype=float)
    u = np.asarray(u, dtype=float)
    for name, x in (("y", y), ("u", u)):
        if x.shape != t.shape:
            raise ValueError(f"relay_from_data: {name} has shape {x.shape}, t has {t.shape}")
        missing = np.flatnonzero(np.isnan(x))
        if missing.size:  # a lost sample would be read as a switch of the relay
            raise ValueError(f"relay_from_data: {name} has {missing.size} missing sample(s) "
                             f"(NaN, the first at t = {t[missing[0]]:.6g} s: frames lost on "
                             "the rig link?); the relay's switches and peaks need every "
                             "sample: fill them with data.fill_missing() or cut them out with "
                             "data.window(a, b)")
    return t, dt, y, u, r, settings


def _setting(given, settings: dict, key: str, default):
    """The argument if given, else the recorded setting, else ``default``."""
    if given is not None:
        return given
    value = settings.get(key)
    return default if value is None else value
