"""Step-response metrics and integral error costs.

Conventions (:func:`step_metrics`)
----------------------------------
* Times are measured from ``t[0]``, the instant of the step.
* The step runs from the initial value ``y0`` (default ``y[0]``) to the final
  value ``y_final`` (default ``y[-1]``: simulate long enough to settle, or pass
  the known value, e.g. the closed loop's DC gain). Every level below is a
  fraction of the step size ``y_final − y0``, so steps down and steps that do
  not start at zero are handled like steps up from zero.
* Rise time: from the first crossing of 10 % to the first crossing of 90 % of
  the step, each crossing linearly interpolated between samples.
* Settling time: the time after which the response stays within ±2 % of the
  step size around ``y_final``; the last exit from the band is interpolated.
* Overshoot (%): how far the response goes beyond ``y_final`` in the step's
  direction, as a percentage of the step size (0 if it never does). Peak is
  the value at that extreme and peak time its time; undershoot (%) is how far
  it first goes the wrong way (non-minimum-phase plants).
* Steady-state error: ``r_final − y_final`` (needs ``r``).
* IAE = ∫|e| dt, ISE = ∫e² dt, ITAE = ∫t·|e| dt over the record, trapezoidal
  rule, with e = r − y (or ``y_final − y`` when no ``r`` is given).

Differences from ``control.step_info``
--------------------------------------
``step_info`` takes the first *sample* at or above 10 % and 90 % and the first
sample after the last one outside the band, with no interpolation, so its
rise and settling times can be up to one sample later or earlier than these;
with a fine grid the two agree to within one sample. ``step_info`` measures
the settling band and overshoot relative to ``|y_final|`` and reports the peak
as ``max |y|``; for a step that starts from zero these are the same as here.
It also raises ``IndexError`` on a response that never reaches 90 %; here
that gives ``rise_time = inf``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from . import _validate as check

__all__ = ["StepMetrics", "MetricsError", "step_metrics", "integral_errors"]


class MetricsError(ValueError):
    """Raised when step metrics are not defined for a response."""


@dataclass(frozen=True)
class StepMetrics:
    """Step-response metrics; times in s, percentages in %, values in y's unit."""

    rise_time: float
    settling_time: float
    overshoot: float
    undershoot: float
    peak: float
    peak_time: float
    y_final: float
    steady_state_error: float
    iae: float
    ise: float
    itae: float

    def as_dict(self) -> dict[str, float]:
        """Field name → value."""
        return asdict(self)

    def __str__(self) -> str:
        return (f"rise {self.rise_time:.4g} s, settling {self.settling_time:.4g} s, "
                f"overshoot {self.overshoot:.3g} %, peak {self.peak:.4g}, "
                f"steady-state error {self.steady_state_error:.3g}")


def step_metrics(t, y, r=None, *, y_final: float | None = None, y0: float | None = None,
                 settling_band: float = 0.02,
                 rise_limits: tuple[float, float] = (0.1, 0.9)) -> StepMetrics:
    """Rise, settling, overshoot, peak, steady-state error and IAE/ISE/ITAE of a step response.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times (s), strictly increasing; the step happens at ``t[0]``.
    y : array_like, shape (n,)
        Measured or simulated output.
    r : float or array_like, shape (n,), optional
        Reference; needed for the steady-state error and used for e = r − y.
    y_final, y0 : float, optional
        Final and initial values of the step (defaults: last and first sample).
    settling_band : float
        Half-width of the settling band as a fraction of the step size (0.02 = 2 %).
    rise_limits : (float, float)
        Lower and upper rise-time levels as fractions of the step (10–90 %).

    Returns
    -------
    StepMetrics

    Raises
    ------
    MetricsError
        If the response has no step (``y_final == y0``).
    ValueError
        If the inputs are malformed (lengths, non-finite values, time order).

    See the module docstring for the exact conventions.
    """
    t = check.time_vector(t)
    y = check.signal("y", y, t.size)
    yf = float(y[-1]) if y_final is None else check.finite("y_final", y_final)
    yi = float(y[0]) if y0 is None else check.finite("y0", y0)
    span = yf - yi
    if abs(span) <= 1e-12 * max(1.0, abs(yf), abs(yi)):
        raise MetricsError(
            f"the response has no step: it starts and ends at {yf:g}, so rise time, "
            "settling time and overshoot are undefined")
    lo, hi = rise_limits
    if not 0 <= lo < hi <= 1:
        raise ValueError(f"rise_limits must satisfy 0 <= low < high <= 1, got {rise_limits}")
    tau = t - t[0]
    z = (y - yi) / span  # the step normalised to go from 0 to 1

    rise = _first_crossing(tau, z, hi) - _first_crossing(tau, z, lo)
    settling = _settling_time(tau, z, settling_band)
    k_peak = int(np.argmax(z))
    overshoot = max(0.0, 100.0 * (z[k_peak] - 1.0))
    undershoot = max(0.0, -100.0 * float(z.min()))

    if r is None:
        e = yf - y
        sse = math.nan
    else:
        r = check.signal("r", r, t.size)
        e = r - y
        sse = float(r[-1] - yf)
    costs = integral_errors(tau, e)
    return StepMetrics(
        rise_time=float(rise), settling_time=float(settling), overshoot=overshoot,
        undershoot=undershoot, peak=float(y[k_peak]), peak_time=float(tau[k_peak]),
        y_final=yf, steady_state_error=sse,
        iae=float(costs["iae"]), ise=float(costs["ise"]), itae=float(costs["itae"]),
    )


def integral_errors(t, e) -> dict[str, np.ndarray]:
    """IAE, ISE and ITAE of error signals along the last axis (trapezoidal rule).

    Parameters
    ----------
    t : array_like, shape (n,)
        Times (s); ITAE weights by ``t − t[0]``.
    e : array_like, shape (..., n)
        Errors r − y; leading axes are batched (one row per candidate).

    Returns
    -------
    dict
        ``{"iae": ..., "ise": ..., "itae": ...}``, each of shape ``e.shape[:-1]``.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    tau = t - t[0]
    ae = np.abs(e)
    return {
        "iae": np.trapezoid(ae, tau, axis=-1),
        "ise": np.trapezoid(e * e, tau, axis=-1),
        "itae": np.trapezoid(tau * ae, tau, axis=-1),
    }


def _first_crossing(t: np.ndarray, z: np.ndarray, level: float) -> float:
    """Interpolated time at which ``z`` first reaches ``level`` (inf if never)."""
    above = np.flatnonzero(z >= level)
    if above.size == 0:
        return math.inf
    k = int(above[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - z[k - 1]) / (z[k] - z[k - 1]) * (t[k] - t[k - 1]))


def _settling_time(t: np.ndarray, z: np.ndarray, band: float) -> float:
    """Interpolated time of the last exit from the band |z − 1| <= band (inf if never settles)."""
    outside = np.flatnonzero(np.abs(z - 1.0) > band)
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1])
    if k == z.size - 1:
        return math.inf
    edge = 1.0 + band * np.sign(z[k] - 1.0)
    return float(t[k] + (z[k] - edge) / (z[k] - z[k + 1]) * (t[k + 1] - t[k]))
