"""Tables of the source papers, reproduced by labkit beside the paper's own numbers.

Each ``table_*`` function returns a :class:`pandas.DataFrame` with, per row and
quantity, the paper's value, labkit's, and the difference, so notebooks, tests
and ``make report`` all show the same numbers computed in one place.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .controllers import PID
from .models import DCMotor
from .sim import closed_loop

__all__ = ["TABLE_IV_SEDC", "table_iv_sedc", "comparison"]

TABLE_IV_SEDC = {
    # 'GA-tuned PID speed control of a separately excited DC motor', Table IV.
    # The paper labels the rows PID, but none has a derivative gain: they are PI loops.
    "conventional": {"kp": 100.0, "ki": 100.0, "rise_time": 0.00542, "settling_time": 0.121,
                     "overshoot": 59.2, "peak": 1.59},
    "tuned": {"kp": 2.182, "ki": 35.81, "rise_time": 0.0663, "settling_time": 0.257,
              "overshoot": 10.5, "peak": 1.11},
    "GA (IAE)": {"kp": 5.0, "ki": 80.0, "rise_time": 0.03357, "settling_time": np.nan,
                 "overshoot": 19.88, "peak": 1.2},
}
"""Paper values: gains, rise and settling time (s), overshoot (%), peak (rad/s for a unit step)."""

_QUANTITIES = {"rise_time": "rise time (s)", "settling_time": "settling time (s)",
               "overshoot": "overshoot (%)", "peak": "peak"}


def comparison(paper: dict[str, dict], ours: dict[str, dict]) -> pd.DataFrame:
    """Long table: one line per (row, quantity) with paper, labkit and their difference.

    ``relative`` is the difference as a percentage of the paper's value, or, for
    quantities already in percent (overshoot), in percentage points (pp).
    """
    lines = []
    for row, values in paper.items():
        for key, name in _QUANTITIES.items():
            if key not in values:
                continue
            p, o = values[key], ours[row][key]
            diff = o - p
            if not np.isfinite(p):
                rel = "paper gives none"
            elif key == "overshoot":
                rel = f"{diff:+.2f} pp"
            else:
                rel = f"{100.0 * diff / p:+.2f} %"
            lines.append({"row": row, "quantity": name, "paper": p, "labkit": o,
                          "difference": diff, "relative": rel})
    return pd.DataFrame(lines).set_index(["row", "quantity"])


def table_iv_sedc(rows=("conventional", "tuned"), t_end: float = 3.0,
                  n: int = 30001) -> pd.DataFrame:
    """Reproduce Table IV of the separately-excited-motor paper.

    Each row is a continuous PI loop (unity feedback, unit speed step) around
    the ``"separately_excited"`` preset, simulated exactly on a 0.1 ms grid.
    The "GA (IAE)" row can be asked for too; the paper gives no settling time
    for it.
    """
    motor = DCMotor.preset("separately_excited")
    t = np.linspace(0.0, t_end, n)
    paper = {row: TABLE_IV_SEDC[row] for row in rows}
    ours = {}
    for row, values in paper.items():
        m = closed_loop(motor, PID(values["kp"], values["ki"]), t).metrics()
        ours[row] = {"rise_time": m.rise_time, "settling_time": m.settling_time,
                     "overshoot": m.overshoot, "peak": m.peak}
    return comparison(paper, ours)
