"""First-principles against data-driven models of a 12 V PMDC motor on an Arduino (seed
``002``): Table 1's linear row, eqs. 8 and 9 as printed, the nonlinear model's claim.

Its tables follow :mod:`labkit.course.papers`' convention (the paper's value, labkit's, the
difference).
"""

from __future__ import annotations

import control as ct
import numpy as np
import pandas as pd

from ...controllers import PID
from ...metrics import step_metrics
from .comparison import _step_values, comparison

__all__ = ["TABLE1_002", "EQ8_002", "EQ9_002", "NONLINEAR_FASTER_PERCENT", "table1_linear_row",
           "eq9_as_printed"]


TABLE1_002 = {
    # 'First principles vs data driven models of a PMDC motor', Table 1: PID gains tuned with
    # MATLAB's tuner on each model, and the rise and settling times (s) of each loop.
    "Simscape model": {"kp": 1.664, "ki": 1.287, "kd": -0.26, "rise_time": 1.84,
                       "settling_time": 6.65},
    "linear model": {"kp": 0.00035999, "ki": 0.071998, "kd": 0.0, "rise_time": 2.13,
                     "settling_time": 3.82},
    "non-linear model": {"kp": 0.04148351828, "ki": 0.12313, "kd": 0.0, "rise_time": 1.51,
                         "settling_time": 2.7},
}
"""Paper 002's Table 1 (its three models, their PIDs, rise and settling times in s)."""


EQ8_002 = ([4.953], [1.0, -0.5655, -0.07807])
"""Paper 002's eq. 8, the identified linear model: 4.953 / (1 − 0.5655 z⁻¹ − 0.07807 z⁻²)."""


EQ9_002 = ([0.04978706836, 0.3967, -0.1197], [1.0, -0.9134, -0.9859])
"""Paper 002's eq. 9, the linear block of its Hammerstein–Wiener model, as printed."""


NONLINEAR_FASTER_PERCENT = 30.0
"""Paper 002: "settling time and raise time of non-linear data driven model is 30 % faster"."""


def table1_linear_row(sample_times=(1e-3, 5e-3, 1e-2)) -> pd.DataFrame:
    """Table 1's linear row: eq. 8 under the paper's PI, simulated at each sample time.

    The paper states neither eq. 8's sample time nor how its PI was discretised; here eq. 8
    is taken at each ``Ts`` with the PI by Tustin (python-control), a unit step, 20 s.

    Parameters
    ----------
    sample_times : sequence of float
        Sample times (s) to try.

    Returns
    -------
    pandas.DataFrame
        :func:`comparison` of rise and settling time, one row per sample time.
    """
    gains = TABLE1_002["linear model"]
    paper, ours = {}, {}
    for ts in sample_times:
        num, den = EQ8_002
        plant = ct.tf(num + [0.0] * (len(den) - len(num)), den, dt=ts)
        pi = ct.sample_system(PID(gains["kp"], gains["ki"]).tf(), ts, "tustin")
        t = np.arange(0.0, 20.0, ts)
        _, y = ct.step_response(ct.feedback(pi * plant, 1), t)
        row = f"eq. 8 + PI, Ts = {1e3 * ts:g} ms"
        paper[row] = {k: gains[k] for k in ("rise_time", "settling_time")}
        ours[row] = _step_values(step_metrics(t, np.ravel(y), r=1.0))
    return comparison(paper, ours, {"rise_time": "rise time (s)",
                                    "settling_time": "settling time (s)"})


def eq9_as_printed() -> dict[str, object]:
    """What paper 002's eq. 9 (its Hammerstein–Wiener model's linear block) is as printed.

    Returns
    -------
    dict
        ``poles`` (roots in z), ``unstable`` (any |pole| >= 1) and ``dc_gain`` (its value at
        z = 1).
    """
    num, den = EQ9_002
    poles = np.roots(den)
    return {"poles": poles, "unstable": bool(np.any(np.abs(poles) >= 1)),
            "dc_gain": float(np.sum(num) / np.sum(den))}
