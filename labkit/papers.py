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

__all__ = ["TABLE_IV_SEDC", "table_iv_sedc", "comparison", "EQ6", "EQ8", "eq6_vs_eq8",
           "TABLE2_LEADSCREW", "leadscrew_table2"]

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


EQ8 = {"gain b0": 1000.0, "a1": 11.0, "a0": 1010.0}
"""The data-driven paper's physical speed transfer function b0/(s² + a1 s + a0), its eq. 8."""
EQ6 = {"gain b0": 975.5, "a1": 11.14, "a0": 985.7}
"""The same paper's identified transfer function, its eq. 6."""


def eq6_vs_eq8(model) -> pd.DataFrame:
    """An identified two-pole model's coefficients beside eq. 8 (physical) and eq. 6 (paper).

    ``model`` is a fitted :class:`labkit.identify.TFModel` with no zeros (``.num``,
    monic ``.den``); errors are relative to eq. 8, in %.
    """
    ours = {"gain b0": model.num[-1], "a1": model.den[1], "a0": model.den[2]}
    rows = [(name, EQ8[name], EQ6[name], ours[name], 100 * (EQ6[name] - EQ8[name]) / EQ8[name],
             100 * (ours[name] - EQ8[name]) / EQ8[name]) for name in EQ8]
    return pd.DataFrame(rows, columns=["coefficient", "physical (eq. 8)", "paper (eq. 6)",
                                       "labkit", "paper error %", "labkit error %"]
                        ).set_index("coefficient")


TABLE2_LEADSCREW = {"second-order model": 0.1973, "nonlinear ARX model": 0.05912}
"""The NPID paper's Table 2: mean square error of each identified model of the table speed."""


def leadscrew_table2(second, nonlinear, validation) -> pd.DataFrame:
    """The NPID paper's Table 2 beside labkit's: validation MSE of two models, and their ratio.

    ``second`` and ``nonlinear`` are fitted labkit models (a second-order model and a NARX
    model); ``validation`` the data they are scored on (free run). The absolute numbers are
    in our data's unit, (in/s)²; the paper states none, so compare the ratios.
    """
    ours = {"second-order model": second.compare(validation)["mse"],
            "nonlinear ARX model": nonlinear.compare(validation)["mse"]}
    table = pd.DataFrame({"paper MSE": TABLE2_LEADSCREW, "labkit MSE (in/s)²": ours})
    ratio = [d["second-order model"] / d["nonlinear ARX model"] for d in (TABLE2_LEADSCREW, ours)]
    table.loc["ratio second/NARX"] = ratio
    return table
