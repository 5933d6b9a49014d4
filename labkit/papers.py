"""Tables of the source papers, reproduced by labkit beside the paper's own numbers.

Each ``*_table`` / ``table_*`` function returns a :class:`pandas.DataFrame` with, per
row and quantity, the paper's value, labkit's, and the difference, so notebooks,
tests and ``make report`` all show the same numbers computed in one place. Where
labkit's side comes from an optimiser run or a simulation the notebook shows anyway,
the function takes that result as an argument; the set-up it was run with (plant,
objective, bounds, reference) is defined here too, so the notebook and the report
cannot drift apart.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from .cascade import Cascade, default_template
from .controllers import PID
from .metrics import StepMetrics, step_metrics
from .models import DCMotor
from .sim import Response, closed_loop
from .tuning import Objective, pid_objective

__all__ = ["TABLE_IV_SEDC", "table_iv_sedc", "comparison", "EQ6", "EQ8", "eq6_vs_eq8",
           "TABLE2_LEADSCREW", "leadscrew_table2",
           "TABLE_IV_GA_BOUNDS", "table_iv_ga_objective", "table_iv_ga",
           "DATADRIVEN_PID", "DATADRIVEN_GA_BOUNDS", "datadriven_itae_objective",
           "datadriven_ga_table",
           "TABLE3_LEADSCREW", "TABLE4_LEADSCREW", "NPID_FASTER_PERCENT", "SEQUENCE_STEPS",
           "table3_cascades", "sequence_reference", "move_settling_times", "npid_faster",
           "leadscrew_table4",
           "PREROLLING_PID_SECONDS", "imc_prerolling_table"]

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

    ``relative`` is the difference as a percentage of the paper's value, or, for
    quantities already in percent (overshoot), in percentage points (pp).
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
    ours = {row: _step_values(closed_loop(motor, PID(v["kp"], v["ki"]), t).metrics())
            for row, v in paper.items()}
    return comparison(paper, ours)


def _step_values(m: StepMetrics, **extra) -> dict[str, float]:
    """The papers' step quantities (rise, settling, overshoot, peak, IAE, ITAE) of ``m``."""
    return {"rise_time": m.rise_time, "settling_time": m.settling_time,
            "overshoot": m.overshoot, "peak": m.peak, "iae": m.iae, "itae": m.itae, **extra}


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


# --- GA-tuning paper (separately excited motor): Table IV, GA (IAE) row -------------------------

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


# --- data-driven PMDC paper: Tables 5-7 (auto-tuned and GA-tuned PID) ---------------------------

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


# --- NPID lead-screw paper: Tables 3 and 4, the "40 % faster" claim -----------------------------

TABLE3_LEADSCREW = {
    # 'Enhanced NPID by harmony search for a one-stage lead-screw servomechanism', Table 3:
    # position loop (no integral) and speed loop, values in labkit's COLUMNS order.
    "PID": {"outer_kp": 26.1677, "outer_kd": 1.7924, "inner_kp": 47.4250,
            "inner_ki": 23.0674, "inner_kd": 0.7043},
    "NPID": {"outer_kp": 10.45, "outer_kd": 0.0045, "outer_w1": 0.67, "outer_w3": 0.93,
             "inner_kp": 50.56, "inner_ki": 0.0067, "inner_kd": 5.054, "inner_w1": 0.96,
             "inner_w2": 0.034, "inner_w3": 0.0456},
}
"""The paper's harmony-search gains (its own identified model, its own units)."""

TABLE4_LEADSCREW = {
    "PID": {"identified model": {"rise_time": 2.6625, "settling_time": 3.3963,
                                 "overshoot": 1.1772},
            "experimental setup": {"rise_time": 1.9810, "settling_time": 3.6529,
                                   "overshoot": 0.7861}},
    "NPID": {"identified model": {"rise_time": 1.5492, "settling_time": 2.4466,
                                  "overshoot": 0.6991},
             "experimental setup": {"rise_time": 1.2958, "settling_time": 2.1295,
                                    "overshoot": 1.2964}},
}
"""The paper's Table 4: 7-inch step, rise and settling time (s), overshoot (%)."""

NPID_FASTER_PERCENT = 40.0
"""The paper's claim: NPID about 40 % faster than PID on a sequence of position references."""

SEQUENCE_STEPS = ((0.0, 3.0), (3.0, 7.0), (6.0, 2.0), (9.0, 5.0))
"""labkit's sequence test: (time of the change (s), new position (in)); the paper shows a
figure, not its references."""


def table3_cascades() -> dict[str, Cascade]:
    """The paper's Table 3 gains as labkit cascades (:func:`labkit.cascade.default_template`)."""
    return {kind: default_template(kind).with_params(list(values.values()))
            for kind, values in TABLE3_LEADSCREW.items()}


def sequence_reference(t: np.ndarray, steps=SEQUENCE_STEPS) -> np.ndarray:
    """The piecewise-constant position reference (in) of ``steps`` at times ``t`` (s)."""
    r = np.zeros_like(np.asarray(t, dtype=float))
    for start, level in steps:
        r[t >= start] = level
    return r


def move_settling_times(response: Response, steps=SEQUENCE_STEPS) -> np.ndarray:
    """Settling time (s, 2 % of the move) of each move of a sequence, from its reference change."""
    t, y, r = response.t, response.y, response.r
    ends = [start for start, _ in steps[1:]] + [t[-1] + 1.0]
    before = [0.0] + [level for _, level in steps[:-1]]
    out = []
    for (start, level), end, y0 in zip(steps, ends, before, strict=True):
        window = (t >= start) & (t < end)
        out.append(step_metrics(t[window], y[window], r[window], y0=y0,
                                y_final=level).settling_time)
    return np.array(out)


def npid_faster(pid: Response, npid: Response, steps=SEQUENCE_STEPS) -> float:
    """How much faster (%) the NPID settles than the PID, on the mean move settling time."""
    return 100.0 * (1.0 - move_settling_times(npid, steps).mean()
                    / move_settling_times(pid, steps).mean())


def leadscrew_table4(runs: Mapping[str, tuple[str, Response]],
                     sequence: tuple[Response, Response] | None = None) -> pd.DataFrame:
    """The paper's Table 4 (and its "40 % faster") beside labkit's cascades.

    Parameters
    ----------
    runs : mapping of row name → (kind, response)
        7-inch step responses; ``kind`` ("PID" or "NPID") picks the paper row
        (identified model) each is compared with.
    sequence : (PID response, NPID response), optional
        Runs on :func:`sequence_reference`; adds the "NPID faster than PID (%)" line.

    Returns
    -------
    pandas.DataFrame
        :func:`comparison` against the paper's identified-model values, plus the
        column ``paper, experimental`` (its rig's values; NaN where none).
    """
    paper = {name: TABLE4_LEADSCREW[kind]["identified model"] for name, (kind, _) in runs.items()}
    ours = {name: _step_values(resp.metrics()) for name, (_, resp) in runs.items()}
    quantities = {**_QUANTITIES, "faster": "NPID faster than PID (%)"}
    quantities.pop("peak")
    if sequence is not None:
        paper["sequence of references"] = {"faster": NPID_FASTER_PERCENT}
        ours["sequence of references"] = {"faster": npid_faster(*sequence)}
    table = comparison(paper, ours, quantities)
    experimental = {(name, quantities[k]): v for name, (kind, _) in runs.items()
                    for k, v in TABLE4_LEADSCREW[kind]["experimental setup"].items()}
    table["paper, experimental"] = [experimental.get(i, np.nan) for i in table.index]
    return table


# --- linear-slide IMC paper: the prerolling-friction result -------------------------------------

PREROLLING_PID_SECONDS = 0.8
"""The slide paper: its PID "needs around 0.8 s" to overcome the prerolling friction; its IMC
compensates "almost immediately" (no number)."""


def imc_prerolling_table(pid: Response, imc: Response, band: float = 0.05) -> pd.DataFrame:
    """The slide paper's prerolling result beside labkit: time to overcome the friction.

    Parameters
    ----------
    pid, imc : Response
        The small position step (inside the prerolling regime) under PID alone and
        under PID + IMC.
    band : float
        Settling band (fraction of the step) that counts as "overcome".

    Returns
    -------
    pandas.DataFrame
        :func:`comparison` of the settling time; the paper gives a number for
        the PID only.
    """
    name = f"time to overcome friction: settling to {100 * band:g} % (s)"
    paper = {"PID alone": {"settling_time": PREROLLING_PID_SECONDS},
             "PID + IMC": {"settling_time": np.nan}}
    ours = {row: _step_values(resp.metrics(settling_band=band))
            for row, resp in (("PID alone", pid), ("PID + IMC", imc))}
    return comparison(paper, ours, {"settling_time": name})
