"""GA-tuned PID speed control of a separately excited DC motor (seed ``004``): Table I's motor,
the conventional and the tuned loop of Table IV, the GA (IAE) row of Table IV.

Its tables follow :mod:`labkit.course.papers`' convention (the paper's value, labkit's, the
difference).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from ...controllers import PID
from ...models import DCMotor
from ...sim import Response, closed_loop
from ...tuning import Objective, pid_objective
from .comparison import _QUANTITIES, _step_values, comparison

__all__ = ["TABLE_IV_SEDC", "table_iv_sedc", "table_iv_loops", "TABLE_IV_GA_BOUNDS",
           "table_iv_ga_objective", "table_iv_ga", "TABLE_IV_GA"]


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


def table_iv_sedc(rows=("conventional", "tuned"), t_end: float = 3.0,
                  n: int = 30001) -> pd.DataFrame:
    """Reproduce Table IV of the separately-excited-motor paper.

    Each row is a continuous PI loop (unity feedback, unit speed step) around
    the ``"separately_excited"`` preset, simulated exactly on a 0.1 ms grid.
    The "GA (IAE)" row can be asked for too; the paper gives no settling time
    for it.

    Parameters
    ----------
    rows : sequence of str
        Keys of :data:`TABLE_IV_SEDC` to reproduce, in order.
    t_end : float
        Length of the simulated step (s).
    n : int
        Samples on ``[0, t_end]`` (0.1 ms by default).

    Returns
    -------
    pandas.DataFrame
        :func:`comparison` of rise time, settling time, overshoot and peak per row.
    """
    motor = DCMotor.preset("separately_excited")
    t = np.linspace(0.0, t_end, n)
    paper = {row: TABLE_IV_SEDC[row] for row in rows}
    ours = {row: _step_values(closed_loop(motor, PID(v["kp"], v["ki"]), t).metrics())
            for row, v in paper.items()}
    return comparison(paper, ours)


def table_iv_loops(t=None) -> list[Response]:
    """The two loops of Table IV (conventional and tuned PI) on the separately excited motor.

    Parameters
    ----------
    t : array_like, optional
        Time grid (s); default 0–0.6 s at 0.1 ms, long enough for both to settle.

    Returns
    -------
    list of Response
        Unit speed steps, labelled with their gains (notebook 01 and the report plot them).
    """
    sedc = DCMotor.preset("separately_excited")
    t = np.linspace(0, 0.6, 6001) if t is None else t
    return [closed_loop(sedc, PID(v["kp"], v["ki"]), t, label=f"{row}: kp={v['kp']:g}, "
                                                            f"ki={v['ki']:g}")
            for row, v in TABLE_IV_SEDC.items() if row != "GA (IAE)"]


TABLE_IV_GA_BOUNDS = ((0.0, 100.0), (0.0, 100.0))
"""The GA paper's search box for (kp, ki) of its PI: "gains in (0, 100)"."""


def table_iv_ga_objective(t_end: float = 1.0, n: int = 10001) -> Objective:
    """The GA paper's cost: IAE of a unit speed step of a PI loop on its motor, for ``ga``.

    Parameters
    ----------
    t_end : float
        Length of the step test (s).
    n : int
        Samples on ``[0, t_end]`` (0.1 ms by default).

    Returns
    -------
    Objective
        Columns (kp, ki) of a continuous PI on the motor's speed transfer function.
    """
    sedc = DCMotor.preset("separately_excited").speed_tf()
    return pid_objective(sedc, np.linspace(0.0, t_end, n), cost="iae", structure="PI")


def table_iv_ga(ga_x: Sequence[float], t_end: float = 1.0, n: int = 10001) -> pd.DataFrame:
    """Table IV's "GA (IAE)" row beside labkit: the paper's gains simulated, and labkit's GA.

    Parameters
    ----------
    ga_x : (kp, ki)
        The PI gains labkit's GA found for :func:`table_iv_ga_objective` (same
        ``t_end``, ``n``) in :data:`TABLE_IV_GA_BOUNDS`.
    t_end, n : float, int
        The simulated step test (s, samples).

    Returns
    -------
    pandas.DataFrame
        :func:`comparison` rows ``"paper's gains, simulated"`` (rise, settling,
        overshoot, peak, IAE) and ``"labkit GA"`` (also kp, ki), each against the
        paper's row; the paper prints no settling time and no IAE.
    """
    motor = DCMotor.preset("separately_excited")
    t = np.linspace(0.0, t_end, n)
    row = TABLE_IV_SEDC["GA (IAE)"]
    gains = {"paper's gains, simulated": (row["kp"], row["ki"]), "labkit GA": tuple(ga_x)}
    response = {**{k: row[k] for k in _QUANTITIES}, "iae": np.nan}
    paper = {"paper's gains, simulated": response,
             "labkit GA": {"kp": row["kp"], "ki": row["ki"], **response}}
    ours = {name: _step_values(closed_loop(motor, PID(kp, ki), t).metrics(), kp=kp, ki=ki)
            for name, (kp, ki) in gains.items()}
    return comparison(paper, ours, {"kp": "kp", "ki": "ki", **_QUANTITIES, "iae": "IAE"})


TABLE_IV_GA = {"seed": 3}
"""labkit's GA on the GA paper's PI/IAE problem (the default 50 × 25)."""
