"""Step-response fits: first order plus dead time (FOPDT) and second order.

From one recorded step (the input changes once, from u₀ to u₀ + Δu, at t_s):

* :func:`fit_fopdt` — ``G(s) = K e^{−Ls} / (τs + 1)``, whose response is
  ``y(t) = y₀ + K Δu (1 − e^{−(t − t_s − L)/τ})`` for ``t > t_s + L``;
* :func:`fit_second_order` — ``G(s) = K ωn² e^{−Ls} / (s² + 2ζωn s + ωn²)``
  (``L = 0`` unless ``delay=True``), under-, critically or over-damped.

Both are nonlinear least-squares fits (:func:`scipy.optimize.least_squares`) of
the *analytic* step response to every sample, with the baseline y₀ fitted
too, started from the classical graphical estimates (the 28.3 %/63.2 % times for
FOPDT, overshoot and peak time for an under-damped second order). The analytic
response of a step held by a zero-order hold is exact at the sample instants,
so a noise-free record gives the parameters back to rounding.

A :class:`StepModel` is a deviation model about the step's operating point:
``y = y₀ + G(s)(u − u₀)``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from .._base import validate as check
from ._base import check_io, check_order
from ._tfest import TFModel, with_initial_state, zoh_filter

__all__ = ["fit_fopdt", "fit_second_order", "StepModel", "step_record", "step_levels"]


class StepModel(TFModel):
    """A step-response model: FOPDT or second order, about an operating point.

    Parameters
    ----------
    kind : {"fopdt", "second_order"}
        The model's structure.
    params : dict
        The fitted parameters: ``K``, ``tau`` and ``L`` (FOPDT) or ``K``, ``wn``, ``zeta``
        and optionally ``L`` (second order); units as in the attributes below.
    u0, y0 : float
        Input and output before the step (input and output units).
    du : float
        Step size (input unit).
    t_step : float
        Time of the step (s).
    Ts : float
        Sample time of the step record (s).
    residuals : numpy.ndarray
        Errors y − ŷ of the fitted response on the step record (output unit).
    y_est : numpy.ndarray
        The measured output of the step record.
    units : dict, optional
        Units of ``u`` and ``y``.
    result : scipy.optimize.OptimizeResult, optional
        The least-squares fit that produced ``params``.

    Attributes
    ----------
    kind : str
        ``"fopdt"`` or ``"second_order"``.
    K : float
        Steady-state gain (output unit per input unit).
    tau : float or None
        FOPDT time constant (s).
    wn, zeta : float or None
        Second order: natural frequency (rad/s) and damping ratio (1).
    L : float
        Dead time (s) (the :attr:`delay` of the transfer function).
    u0, y0 : float
        Input and output before the step (the operating point).
    du : float
        Step size (input unit).
    t_step : float
        Time of the step (s).
    fit_percent, mse : float
        Fit (%) and mean squared error (output unit²) of the fitted response
        on the step record.

    Notes
    -----
    :meth:`tf` returns a rational :class:`control.TransferFunction`: the dead
    time is included as a Padé approximation (order 5 by default, see
    :meth:`TFModel.tf`), because python-control has no exact delay element;
    ``tf(pade_order=0)`` gives the delay-free part. :meth:`simulate` uses the
    exact delay.
    """

    def __init__(self, kind: str, params: dict, *, u0: float, y0: float, du: float,
                 t_step: float, Ts: float, residuals, y_est, units=None, result=None) -> None:
        self.kind = kind
        self.K = float(params["K"])
        self.L = float(params.get("L", 0.0))
        if self.L < 1e-9 * Ts:      # a fitted dead time at the bound: exactly none
            self.L = 0.0
            if "L" in params:
                params = {**params, "L": 0.0}
        self.tau = float(params["tau"]) if "tau" in params else None
        self.wn = float(params["wn"]) if "wn" in params else None
        self.zeta = float(params["zeta"]) if "zeta" in params else None
        if kind == "fopdt":
            num, den = [self.K / self.tau], [1.0, 1.0 / self.tau]
        else:
            num = [self.K * self.wn ** 2]
            den = [1.0, 2 * self.zeta * self.wn, self.wn ** 2]
        self.params = dict(params)
        self.u0, self.y0, self.du, self.t_step = float(u0), float(y0), float(du), float(t_step)
        super().__init__(num, den, delay=self.L, Ts=Ts, residuals=residuals, y_est=y_est,
                         initial="zero", units=units, result=result, n_params=len(params))

    def simulate(self, data, *, initial: str = "zero") -> np.ndarray:
        """Free-run output ``y₀ + G(s)(u − u₀)`` for ``data.u`` (exact delay, ZOH input).

        Parameters
        ----------
        data : labkit.data.Dataset
            Input ``u`` (input unit), any sample time; the model starts at rest at
            the operating point (``u = u₀``, ``y = y₀``) before the first sample.
        initial : {"zero", "estimate"}
            ``"zero"``: at rest at the operating point; ``"estimate"``: plus the free
            response that best fits ``data.y`` (as :meth:`TFModel.simulate`).

        Returns
        -------
        ndarray, shape (len(data),)
            Simulated output (output unit).

        Raises
        ------
        ValueError
            If the data is malformed.
        """
        u, y, ts = check_io(data)
        if initial not in ("zero", "estimate"):
            raise ValueError(f"initial must be 'zero' or 'estimate', got {initial!r}")
        b, a = zoh_filter(self.num, self.den, ts, self.L)
        out = self.y0 + lfilter(b, a, u - self.u0)
        return with_initial_state(out, a, y) if initial == "estimate" else out

    def predict(self, data, steps: int = 1) -> np.ndarray:
        """Equals :meth:`simulate` (an output-error model; see :meth:`TFModel.predict`).

        Parameters
        ----------
        data : labkit.data.Dataset
            Input ``u``, as for :meth:`simulate`.
        steps : int, default 1
            Prediction horizon (samples), ``>= 1``; it does not change the result.

        Returns
        -------
        ndarray, shape (len(data),)
            The free-run output of :meth:`simulate` (output unit).

        Raises
        ------
        ValueError
            If ``steps`` is not an integer ``>= 1`` or the data is malformed.
        """
        check_order("steps", steps, minimum=1)
        return self.simulate(data)

    def step_response(self, t) -> np.ndarray:
        """Response to this model's step ``du`` at ``t_step`` at times ``t`` (s), with y₀.

        Parameters
        ----------
        t : array_like
            Times (s), on the same clock as :attr:`t_step`.

        Returns
        -------
        ndarray, same shape as ``t``
            The analytic (continuous-time) step response ``y₀ + K·du·h(t − t_step − L)``
            (output unit); ``y₀`` before the step and the dead time.
        """
        t = np.asarray(t, float)
        return self.y0 + self.K * self.du * self._unit(t - self.t_step - self.L)

    def _unit(self, tau: np.ndarray) -> np.ndarray:
        if self.kind == "fopdt":
            return _unit_fopdt(tau, self.tau)
        return _unit_second(tau, self.wn, self.zeta)

    def __str__(self) -> str:
        yu, uu = self.units.get("y", ""), self.units.get("u", "")
        gain_unit = f" {yu}/{uu}" if yu and uu else ""
        if self.kind == "fopdt":
            head = (f"FOPDT step model: K = {self.K:.4g}{gain_unit}, tau = {self.tau:.4g} s, "
                    f"L = {self.L:.4g} s")
        else:
            head = (f"Second-order step model: K = {self.K:.4g}{gain_unit}, "
                    f"wn = {self.wn:.4g} rad/s, zeta = {self.zeta:.4g}"
                    + (f", L = {self.L:.4g} s" if "L" in self.params else ""))
        return (f"{head}\n  step of {self.du:.4g} {uu} at t = {self.t_step:g} s from "
                f"u0 = {self.u0:.4g}, y0 = {self.y0:.4g};  fit {self.fit_percent:.2f} %, "
                f"MSE {self.mse:.4g}")

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v:.5g}" for k, v in self.params.items())
        return f"StepModel({self.kind!r}, {inner})"


# ----------------------------------------------------------- analytic responses
def _unit_fopdt(tau: np.ndarray, T: float) -> np.ndarray:
    """Unit step response of 1/(Ts + 1), ``tau`` the time since the (delayed) step."""
    return np.where(tau > 0, -np.expm1(-np.maximum(tau, 0) / T), 0.0)


def _unit_second(tau: np.ndarray, wn: float, zeta: float) -> np.ndarray:
    """Unit step response of ωn²/(s² + 2ζωn s + ωn²), continuous across ζ = 1."""
    x = np.maximum(tau, 0.0)
    a = zeta * wn
    with np.errstate(over="ignore", invalid="ignore"):
        if zeta < 1:
            wd = wn * np.sqrt(1 - zeta ** 2)
            # (a/ωd) sin(ωd t) = a t · sinc(ωd t / π): no division by ωd → 0.
            h = 1 - np.exp(-a * x) * (np.cos(wd * x) + a * x * np.sinc(wd * x / np.pi))
        else:
            wd = wn * np.sqrt(zeta ** 2 - 1)
            arg = wd * x
            slow, fast = np.exp((-a + wd) * x), np.exp((-a - wd) * x)
            small = arg < 1e-3
            shc = np.where(small, 1 + arg ** 2 / 6,
                           (slow - fast) / (2 * np.where(small, 1.0, arg)))
            # e^{−at}(cosh + a t sinh(ωd t)/(ωd t)), written without overflowing exponents.
            h = 1 - (0.5 * (slow + fast) + a * x * np.where(small, np.exp(-a * x) * shc, shc))
    return np.where(tau > 0, h, 0.0)


# ------------------------------------------------------------------- the record
def step_record(data, u_step=None):
    """A single-step record, checked: where the step is and how large.

    Parameters
    ----------
    data : Dataset or (t, y)
        A recording whose input steps once, or a response to a step at ``t[0]``.
    u_step : float, optional
        The input step for a (t, y) pair (default 1); ignored for a Dataset.

    Returns
    -------
    tuple
        (t, y, k_step, t_step, u0, du, Ts, units): the time (s) and output arrays,
        the index and time (s) of the step, the input before it and the step size, the
        sample time (s) and the record's units.

    Raises
    ------
    ValueError
        If the record is malformed, too short, or its input does not step once.
    """
    if isinstance(data, tuple | list):
        if len(data) != 2:
            raise ValueError("data must be a Dataset or a (t, y) pair, got a sequence of "
                             f"{len(data)} items")
        t = np.asarray(data[0], float)
        y = np.asarray(data[1], float)
        if t.ndim != 1 or y.shape != t.shape:
            raise ValueError(f"data (t, y) must be two 1-D arrays of one length, got shapes "
                             f"{t.shape} and {y.shape}")

        class _TY:  # minimal Dataset-like view for the shared checks
            pass

        view = _TY()
        view.t, view.u, view.y = t, np.zeros_like(t), y
        _, y, ts = check_io(view, min_samples=5)
        du = 1.0 if u_step is None else check.finite("u_step", u_step)
        if du == 0:
            raise ValueError("u_step must be nonzero: a step of size 0 excites nothing")
        return t, y, 0, float(t[0]), 0.0, du, ts, {}
    u, y, ts = check_io(data, min_samples=5)
    t = np.asarray(data.t, float)
    span = float(np.max(u) - np.min(u))
    if span <= 1e-12 * max(1.0, float(np.max(np.abs(u)))):
        raise ValueError("data.u is constant: the record has no step (for a step applied "
                         "before the first sample pass (t, y) and u_step instead)")
    far = np.abs(u - u[0]) > 0.5 * span
    k = int(np.argmax(far))
    back = np.flatnonzero(~far[k:])
    if back.size:
        raise ValueError(f"data.u changes more than once (steps at t = {t[k]:g} s and near "
                         f"t = {t[k + back[0]]:g} s): slice one step out, e.g. "
                         "data.window(t_start, t_end)")
    u0 = float(np.median(u[:k]))
    du = float(np.median(u[k:])) - u0
    if u_step is not None:
        du = check.finite("u_step", u_step)
        if du == 0:
            raise ValueError("u_step must be nonzero: a step of size 0 excites nothing")
    if t.size - k < 4:
        raise ValueError(f"the step at t = {t[k]:g} s leaves only {t.size - k} samples "
                         "after it: record longer after the step")
    units = getattr(data, "units", {}) or {}
    return t, y, k, float(t[k]), u0, du, ts, {c: units[c] for c in ("u", "y") if c in units}


def step_levels(t, y, k, t_step):
    """Baseline, final value and the normalised response after the step.

    Parameters
    ----------
    t, y : numpy.ndarray
        The record (from :func:`step_record`).
    k, t_step : int, float
        Index and time (s) of the step.

    Returns
    -------
    tuple
        (y0, y_final, dy, tau, g): the baseline (mean before the step), the final
        value (mean of the last tenth), the step of the output, the time since the step
        (s) and the response normalised to go from 0 to 1.

    Raises
    ------
    ValueError
        If the output does not respond to the step (within its noise).
    """
    y0 = float(np.mean(y[:k])) if k > 0 else float(y[0])
    tail = max(1, (y.size - k) // 10)
    y_final = float(np.mean(y[-tail:]))
    dy = y_final - y0
    noise = float(np.std(np.diff(y))) / np.sqrt(2)
    if abs(dy) <= max(3 * noise, 1e-12 * max(1.0, abs(y0))):
        raise ValueError(f"data.y does not respond to the step: its final value differs from "
                         f"the baseline by {dy:.3g}, within the noise ({noise:.3g})")
    g = (y[k:] - y0) / dy
    return y0, y_final, dy, t[k:] - t_step, g


def _crossing(tt: np.ndarray, g: np.ndarray, level: float) -> float:
    """First time the normalised response reaches ``level`` (linear interpolation)."""
    idx = np.flatnonzero(g >= level)
    if idx.size == 0:
        return float(tt[-1])
    i = int(idx[0])
    if i == 0:
        return float(tt[0])
    g0, g1 = g[i - 1], g[i]
    return float(tt[i - 1] + (level - g0) / (g1 - g0) * (tt[i] - tt[i - 1]))


def _fit(residual, starts, lower, upper):
    best = None
    for x0 in starts:
        x0 = np.clip(np.asarray(x0, float), lower + 1e-12, upper - 1e-12)
        res = least_squares(residual, x0, bounds=(lower, upper), method="trf",
                            x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
        if best is None or res.cost < best.cost:
            best = res
    return best


# ------------------------------------------------------------------------ fits
def fit_fopdt(data, u_step: float | None = None) -> StepModel:
    """Fit a first-order-plus-dead-time model ``K e^{−Ls}/(τs + 1)`` to one step.

    Parameters
    ----------
    data : Dataset or (t, y)
        A step record. For a :class:`~labkit.data.Dataset` the step time is
        where ``u`` changes (it must change once) and the step size comes
        from ``u``; for a ``(t, y)`` pair (times in s, output) the step is at
        ``t[0]``.
    u_step : float, optional
        Step size in input units: overrides the size read from ``data.u``;
        for a ``(t, y)`` pair, default 1 (a unit step).

    Returns
    -------
    StepModel
        ``.K`` (output unit per input unit), ``.tau`` (s), ``.L`` (s), ``.tf()``,
        ``.simulate(data)``.

    Raises
    ------
    ValueError
        No step in ``u`` (constant), more than one step, a step too close to
        the end, an output that does not respond, or non-finite data.

    Notes
    -----
    Start values: ``K`` from the final value (mean of the last 10 % of
    samples) over the step size; with t₂₈ and t₆₃ the times (after the step)
    at which the response reaches 28.3 % and 63.2 % of its change,
    ``τ = 1.5 (t₆₃ − t₂₈)`` and ``L = t₆₃ − τ`` (the two-point method, exact
    for a FOPDT). Then all of (K, τ, L, y₀) by nonlinear least squares, with
    τ > 0 and L >= 0.
    """
    t, y, k, t_step, u0, du, ts, units = step_record(data, u_step)
    y0, _, dy, tt, g = step_levels(t, y, k, t_step)
    t28, t63 = _crossing(tt, g, 0.283), _crossing(tt, g, 0.632)
    tau0 = max(1.5 * (t63 - t28), ts)
    L0 = max(t63 - tau0, 0.0)
    rel = t - t_step
    span = float(t[-1] - t[0])

    def residual(x):
        K, tau, L, b = x
        return b + K * du * _unit_fopdt(rel - L, tau) - y

    lower = np.array([-np.inf, 1e-6 * ts, 0.0, -np.inf])
    upper = np.array([np.inf, 100 * span, span, np.inf])
    res = _fit(residual, [[dy / du, tau0, L0, y0]], lower, upper)
    K, tau, L, b = res.x
    return StepModel("fopdt", {"K": K, "tau": tau, "L": L}, u0=u0, y0=b, du=du,
                     t_step=t_step, Ts=ts, residuals=-residual(res.x), y_est=y, units=units,
                     result=res)


def fit_second_order(data, u_step: float | None = None, *, delay: bool = False) -> StepModel:
    """Fit ``K ωn² e^{−Ls}/(s² + 2ζωn s + ωn²)`` to one step.

    Parameters
    ----------
    data : Dataset or (t, y)
        A step record, as for :func:`fit_fopdt`.
    u_step : float, optional
        Step size in input units (see :func:`fit_fopdt`).
    delay : bool, default False
        Also fit a dead time L (s); otherwise L = 0.

    Returns
    -------
    StepModel
        ``.K`` (output unit per input unit), ``.wn`` (rad/s), ``.zeta`` (1),
        ``.L`` (s), ``.tf()``, ``.simulate(data)``.

    Raises
    ------
    ValueError
        As :func:`fit_fopdt`.

    Notes
    -----
    Start values: with an overshoot M_p (fraction) at peak time t_p,
    ``ζ = −ln M_p / √(π² + ln² M_p)`` and ``ωn = π / (t_p √(1 − ζ²))``;
    without, ζ = 1 and ``ωn = 2.146 / t₆₃`` (the critically damped 63 % time).
    A few damping ratios are tried as starts and the best fit kept, since
    the cost has separate valleys for under- and over-damped fits.
    """
    t, y, k, t_step, u0, du, ts, units = step_record(data, u_step)
    y0, _, dy, tt, g = step_levels(t, y, k, t_step)
    rel = t - t_step
    span = float(t[-1] - t[0])
    peak = int(np.argmax(g))
    overshoot = float(g[peak] - 1.0)
    t5 = _crossing(tt, g, 0.05)
    if overshoot > 0.02 and tt[peak] > 0:
        lm = np.log(overshoot)
        z0 = float(-lm / np.sqrt(np.pi ** 2 + lm ** 2))
        w0 = float(np.pi / (tt[peak] * np.sqrt(1 - z0 ** 2)))
        zetas = [z0, min(1.5 * z0, 0.95), 0.5 * z0]
    else:
        t63 = _crossing(tt, g, 0.632)
        w0 = 2.146 / max(t63, ts)
        zetas = [1.0, 0.7, 2.0]
    w0 = min(w0, np.pi / ts)
    delays = [0.0, 0.5 * t5] if delay else [None]
    starts = []
    for z in zetas:
        for L in delays:
            starts.append([dy / du, w0, z, y0] + ([] if L is None else [L]))

    def residual(x):
        K, wn, zeta, b = x[:4]
        L = x[4] if delay else 0.0
        return b + K * du * _unit_second(rel - L, wn, zeta) - y

    lower = [-np.inf, 1e-6 / span, 1e-4, -np.inf] + ([0.0] if delay else [])
    upper = [np.inf, 10 * np.pi / ts, 1e3, np.inf] + ([span] if delay else [])
    res = _fit(residual, starts, np.array(lower), np.array(upper))
    K, wn, zeta, b = res.x[:4]
    params = {"K": K, "wn": wn, "zeta": zeta}
    if delay:
        params["L"] = res.x[4]
    return StepModel("second_order", params, u0=u0, y0=b, du=du, t_step=t_step, Ts=ts,
                     residuals=-residual(res.x), y_est=y, units=units, result=res)
