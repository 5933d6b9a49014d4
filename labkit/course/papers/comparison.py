"""The paper-against-labkit table every reproduction returns: one row per case, the paper's
value, labkit's and the difference per quantity.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from ...metrics import StepMetrics

__all__ = ["comparison"]


_QUANTITIES = {"rise_time": "rise time (s)", "settling_time": "settling time (s)",
               "overshoot": "overshoot (%)", "peak": "peak"}
"""The step-response quantities of the papers' tables: key → row label (with unit)."""


_GAINS = {"kp": "kp", "ki": "ki", "kd": "kd"}


# Quantities that are themselves percentages: their difference is reported in points.
_PERCENT_KEYS = {"overshoot", "faster"}


def comparison(paper: Mapping[str, Mapping], ours: Mapping[str, Mapping],
               quantities: Mapping[str, str] | None = None) -> pd.DataFrame:
    """Long table: one line per (row, quantity) with paper, labkit and their difference.

    Parameters
    ----------
    paper, ours : mapping of row → {quantity key → value}
        The paper's values and labkit's, with the same row names. A quantity
        appears for a row when the paper's row has that key (NaN: the paper
        prints none, so only labkit's value is shown).
    quantities : mapping of key → label, optional
        Which quantities, in order, and their row labels with units; default
        rise time, settling time, overshoot and peak.

    Returns
    -------
    pandas.DataFrame
        Index (row, quantity label); columns ``paper``, ``labkit``, ``difference``
        (labkit − paper) and ``relative`` (text): the difference as a percentage of the
        paper's value, or, for quantities already in percent (overshoot), in percentage
        points (pp); "paper gives 0" where a percentage of the paper's value is undefined.

    Raises
    ------
    KeyError
        If ``ours`` lacks a row or quantity that the paper's row has.
    """
    quantities = _QUANTITIES if quantities is None else quantities
    lines = []
    for row, values in paper.items():
        for key, name in quantities.items():
            if key not in values:
                continue
            p, o = values[key], ours[row][key]
            diff = o - p
            if not np.isfinite(p):
                rel = "paper gives none"
            elif key in _PERCENT_KEYS:
                rel = f"{diff:+.2f} pp"
            elif p == 0:
                rel = "paper gives 0"
            else:
                rel = f"{100.0 * diff / p:+.2f} %"
            lines.append({"row": row, "quantity": name, "paper": p, "labkit": o,
                          "difference": diff, "relative": rel})
    return pd.DataFrame(lines).set_index(["row", "quantity"])


def _step_values(m: StepMetrics, **extra) -> dict[str, float]:
    """The papers' step quantities (rise, settling, overshoot, peak, IAE, ITAE) of ``m``."""
    return {"rise_time": m.rise_time, "settling_time": m.settling_time,
            "overshoot": m.overshoot, "peak": m.peak, "iae": m.iae, "itae": m.itae, **extra}
