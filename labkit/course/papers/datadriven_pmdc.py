"""Data-driven modelling and GA-tuned PID of a PMDC motor (seed ``001``): eq. 6 against eq. 8,
the auto-tuned and GA-tuned PIDs of Tables 5 to 7.

Its tables follow :mod:`labkit.course.papers`' convention (the paper's value, labkit's, the
difference).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from ...controllers import PID
from ...models import DCMotor
from ...sim import closed_loop
from ...tuning import Objective, pid_objective
from .comparison import _GAINS, _QUANTITIES, _step_values, comparison

__all__ = ["EQ8", "EQ6", "eq6_vs_eq8", "DATADRIVEN_PID", "DATADRIVEN_GA_BOUNDS",
           "datadriven_itae_objective", "datadriven_ga_table", "DATADRIVEN_GA"]


EQ8 = {"gain b0": 1000.0, "a1": 11.0, "a0": 1010.0}
"""The data-driven paper's physical speed transfer function b0/(s² + a1 s + a0), its eq. 8."""


EQ6 = {"gain b0": 975.5, "a1": 11.14, "a0": 985.7}
"""The same paper's identified transfer function, its eq. 6."""


def eq6_vs_eq8(model) -> pd.DataFrame:
    """An identified two-pole model's coefficients beside eq. 8 (physical) and eq. 6 (paper).

    ``model`` is a fitted :class:`labkit.identify.TFModel` with no zeros (``.num``,
    monic ``.den``); errors are relative to eq. 8, in %.

    Parameters
    ----------
    model : labkit.identify.TFModel
        Two poles, no zeros: b0/(s² + a1 s + a0) (b0 = ``num[-1]``, a1, a0 = ``den[1:3]``).

    Returns
    -------
    pandas.DataFrame
        Index coefficient (gain b0, a1, a0); the eq. 8, eq. 6 and labkit values and the
        paper's and labkit's errors relative to eq. 8 (%).
    """
    ours = {"gain b0": model.num[-1], "a1": model.den[1], "a0": model.den[2]}
    rows = [(name, EQ8[name], EQ6[name], ours[name], 100 * (EQ6[name] - EQ8[name]) / EQ8[name],
             100 * (ours[name] - EQ8[name]) / EQ8[name]) for name in EQ8]
    return pd.DataFrame(rows, columns=["coefficient", "physical (eq. 8)", "paper (eq. 6)",
                                       "labkit", "paper error %", "labkit error %"]
                        ).set_index("coefficient")


DATADRIVEN_PID = {
    # 'Data-driven modelling and GA-tuned PID of a PMDC motor': Table 5 (MATLAB auto-tuning),
    # Table 6 (GA, 50 individuals, 25 generations, ITAE, best ITAE 0.3102) and Table 7
    # (performance of both). Its N is the derivative filter coefficient (rad/s).
    "auto-tuned": {"kp": 8.45, "ki": 27.51, "kd": 0.56, "N": 64550.57, "rise_time": 2.001,
                   "settling_time": 1.889, "overshoot": 1.822},
    "GA (ITAE)": {"kp": 95.007, "ki": 119.972, "kd": 8.219, "N": 63988.0, "itae": 0.3102,
                  "rise_time": 2.000, "settling_time": 1.042, "overshoot": 1.335},
}
"""Paper values: gains, filter N (rad/s), ITAE (s²), rise and settling (s), overshoot (%)."""


DATADRIVEN_GA_BOUNDS = ((0.0, 100.0), (0.0, 120.0), (0.0, 10.0))
"""labkit's search box for (kp, ki, kd): the paper gives none; this one holds its answer."""


def datadriven_itae_objective() -> Objective:
    """The paper's GA cost: ITAE of a unit step over 10 s at 0.01 s, PID filtered at N = 63 988.

    The plant is its eq. 8 motor, ``DCMotor.preset("datadriven_pmdc")``.

    Returns
    -------
    Objective
        Columns (kp, ki, kd) of a continuous PID with the paper's derivative filter.
    """
    motor = DCMotor.preset("datadriven_pmdc").speed_tf()
    template = PID(0.0, 0.0, 0.0, N=DATADRIVEN_PID["GA (ITAE)"]["N"])
    return pid_objective(motor, np.arange(1000) * 0.01, cost="itae", template=template)


def datadriven_ga_table(ga_x: Sequence[float], t_end: float = 2.0,
                        n: int = 200001) -> pd.DataFrame:
    """Tables 5-7 of the data-driven paper beside labkit: its gains simulated, and labkit's GA.

    Parameters
    ----------
    ga_x : (kp, ki, kd)
        The gains labkit's GA found for :func:`datadriven_itae_objective` in
        :data:`DATADRIVEN_GA_BOUNDS`.
    t_end, n : float, int
        The step test for rise, settling and overshoot (s, samples): 10 µs by
        default, because these loops rise in well under a millisecond.

    Returns
    -------
    pandas.DataFrame
        :func:`comparison` rows: the auto-tuned (Table 5) and GA (Table 6) gains
        simulated by labkit, and labkit's own GA (also its gains), each against
        the paper's Table 6/7 values. ITAE is the objective's value (10 s at
        0.01 s, as the paper). The paper's times cannot come from this plant with a
        unit step, which is why the differences are huge (see notebook 05).
    """
    motor = DCMotor.preset("datadriven_pmdc").speed_tf()
    itae = datadriven_itae_objective()
    t = np.linspace(0.0, t_end, n)
    auto, paper_ga = DATADRIVEN_PID["auto-tuned"], DATADRIVEN_PID["GA (ITAE)"]
    cases = {"auto-tuned (Table 5 gains)": ((auto["kp"], auto["ki"], auto["kd"]), auto["N"]),
             "GA (Table 6 gains)": ((paper_ga["kp"], paper_ga["ki"], paper_ga["kd"]),
                                    paper_ga["N"]),
             "labkit GA, same set-up": (tuple(ga_x), paper_ga["N"])}
    ours = {}
    for name, (gains, N) in cases.items():
        m = closed_loop(motor, PID(*gains, N=N), t).metrics()
        ours[name] = {**_step_values(m), **dict(zip(_GAINS, gains, strict=True)),
                      "itae": float(itae(np.array([gains]))[0])}
    paper = {"auto-tuned (Table 5 gains)": auto, "GA (Table 6 gains)": paper_ga,
             "labkit GA, same set-up": paper_ga}
    quantities = {"itae": "ITAE", **_QUANTITIES}
    table = comparison(paper, ours, quantities)
    gains_lines = comparison({"labkit GA, same set-up": paper_ga}, ours, _GAINS)
    return pd.concat([gains_lines, table]).loc[list(cases)]


DATADRIVEN_GA = {"population": 50, "generations": 25, "seed": 1}
"""labkit's GA on the data-driven paper's set-up (its population and generations)."""
