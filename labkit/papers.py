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

import control as ct
import numpy as np
import pandas as pd

from ._computed_once import computed_once
from .controllers import IMC, PID, Cascade, default_template
from .controllers.imc import SPEED_CROSSOVER, speed_pi
from .dataset import Dataset
from .identify import (
    FrequencyResponseEstimate,
    arx,
    estimate_frequency_response,
    fit_frequency_response,
)
from .metrics import StepMetrics, step_metrics
from .models import DCMotor, LeadScrewServo, LinearSlide
from .rig.virtual import VirtualRig
from .sim import Response, SlideResponse, closed_loop, simulate_slide
from .sources import RecordedSource, Source, response_of
from .tuning import (
    Objective,
    OptimResult,
    ReactionCurve,
    cascade_objective,
    eq20_score,
    ga,
    harmony_search,
    pid_objective,
    ultimate_gain,
)

__all__ = ["TABLE1_002", "EQ8_002", "EQ9_002", "NONLINEAR_FASTER_PERCENT", "table1_linear_row",
           "eq9_as_printed", "LAB_TUNING_T", "LAB_TUNING_BOUNDS", "LAB_SPEED", "tune_on_lab",
           "TABLE_IV_SEDC", "table_iv_sedc", "comparison", "EQ6", "EQ8", "eq6_vs_eq8",
           "TABLE2_LEADSCREW", "leadscrew_table2",
           "TABLE_IV_GA_BOUNDS", "table_iv_ga_objective", "table_iv_ga",
           "DATADRIVEN_PID", "DATADRIVEN_GA_BOUNDS", "datadriven_itae_objective",
           "datadriven_ga_table",
           "TABLE3_LEADSCREW", "TABLE4_LEADSCREW", "NPID_FASTER_PERCENT", "SEQUENCE_STEPS",
           "table3_cascades", "sequence_reference", "move_settling_times", "npid_faster",
           "leadscrew_table4",
           "PREROLLING_PID_SECONDS", "imc_prerolling_table",
           "table_iv_loops", "delayed_pmdc", "TUNING_T", "TUNING_BOUNDS", "tuning_template",
           "zn_rule_runs", "reaction_curve_pis", "HS_ITAE", "GA_ITAE", "hs_and_ga",
           "tunings_table", "BETAS",
           "beta_sweep", "beta_table", "SLIDE_RATE", "LOAD_AT", "LOAD_TORQUE", "SMALL_STEP",
           "FAIR_PI", "slide_controllers", "slide_load_runs", "slide_step_runs",
           "load_recovery_table",
           "CASCADE_HS", "CASCADE_T", "tuned_cascades", "DATADRIVEN_GA", "TABLE_IV_GA",
           "SWEEP_FIT", "rig_frequency_response"]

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

    Returns
    -------
    pandas.DataFrame
        Index (row, quantity label); columns ``paper``, ``labkit``, ``difference``
        (labkit − paper) and ``relative`` (text).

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


TABLE2_LEADSCREW = {"second-order model": 0.1973, "nonlinear ARX model": 0.05912}
"""The NPID paper's Table 2: mean square error of each identified model of the table speed."""


def leadscrew_table2(second, nonlinear, validation) -> pd.DataFrame:
    """The NPID paper's Table 2 beside labkit's: validation MSE of two models, and their ratio.

    ``second`` and ``nonlinear`` are fitted labkit models (a second-order model and a NARX
    model); ``validation`` the data they are scored on: free run from the same initial
    conditions (``compare``'s default — the NARX from its first measured samples, the
    second-order model from its least-squares initial state; the slice starts mid-motion).
    The absolute numbers are in our data's unit, (in/s)²; the paper states none, so compare
    the ratios.

    Parameters
    ----------
    second : labkit.identify model
        The fitted second-order model (anything with ``compare(data)["mse"]``).
    nonlinear : labkit.identify.NARXModel
        The fitted nonlinear ARX model.
    validation : labkit.data.Dataset
        Data the models are scored on (free-run simulation), not used in the fits.

    Returns
    -------
    pandas.DataFrame
        Rows per model plus ``"ratio second/NARX"``; columns the paper's MSE and labkit's
        MSE ((in/s)²).
    """
    ours = {"second-order model": second.compare(validation)["mse"],
            "nonlinear ARX model": nonlinear.compare(validation)["mse"]}
    table = pd.DataFrame({"paper MSE": TABLE2_LEADSCREW, "labkit MSE (in/s)²": ours})
    ratio = [d["second-order model"] / d["nonlinear ARX model"] for d in (TABLE2_LEADSCREW, ours)]
    table.loc["ratio second/NARX"] = ratio
    return table


# --- first-principles vs data-driven paper (002): Table 1 -------------------------------------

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


CASCADE_HS = {"memory_size": 10, "improvisations": 400, "batch": 100, "seed": 7}
"""Notebook 07's harmony search over a cascade's parameters: 410 simulations in 5 batched
calls (the cascade simulator's cost is per call, not per candidate)."""
CASCADE_T = np.arange(0, 4.0, 1e-3)
"""The cascade tuning record: a 7-inch move over 4 s at 1 ms."""


@computed_once(shown_only=("progress",))
def tuned_cascades(*, progress: bool = False) -> dict[str, Cascade]:
    """PID and NPID cascades tuned by harmony search with the paper's eq. 20 (β = 0.7).

    Each searches all its parameters (5 or 10) on the 7-inch move over :data:`CASCADE_T`,
    with :data:`CASCADE_HS`: notebook 07's runs, which the report regenerates.

    Parameters
    ----------
    progress : bool
        Show the searches' progress bars.

    Returns
    -------
    dict of str → Cascade
        ``{"PID": …, "NPID": …}``.
    """
    servo, tuned = LeadScrewServo(), {}
    for kind in ("PID", "NPID"):
        objective = cascade_objective(servo, CASCADE_T, 7.0, cost="eq20", beta=0.7, kind=kind)
        result = harmony_search(objective, objective.bounds, **CASCADE_HS, progress=progress)
        tuned[kind] = default_template(kind).with_params(result.x)
    return tuned


DATADRIVEN_GA = {"population": 50, "generations": 25, "seed": 1}
"""labkit's GA on the data-driven paper's set-up (its population and generations)."""
TABLE_IV_GA = {"seed": 3}
"""labkit's GA on the GA paper's PI/IAE problem (the default 50 × 25)."""


def table3_cascades() -> dict[str, Cascade]:
    """The paper's Table 3 gains as labkit cascades (:func:`labkit.cascade.default_template`).

    Returns
    -------
    dict of str to Cascade
        ``"PID"`` and ``"NPID"``: the default templates with the gains of
        :data:`TABLE3_LEADSCREW`.
    """
    return {kind: default_template(kind).with_params(list(values.values()))
            for kind, values in TABLE3_LEADSCREW.items()}


def sequence_reference(t: np.ndarray, steps=SEQUENCE_STEPS) -> np.ndarray:
    """The piecewise-constant position reference (in) of ``steps`` at times ``t`` (s).

    Parameters
    ----------
    t : numpy.ndarray
        Times (s).
    steps : sequence of (float, float)
        (time of the change (s), new position (in)), in time order; the reference is
        0 before the first change.

    Returns
    -------
    numpy.ndarray
        The reference (in), of ``t``'s shape.
    """
    r = np.zeros_like(np.asarray(t, dtype=float))
    for start, level in steps:
        r[t >= start] = level
    return r


def move_settling_times(response: Response, steps=SEQUENCE_STEPS) -> np.ndarray:
    """Settling time (s, 2 % of the move) of each move of a sequence, from its reference change.

    Parameters
    ----------
    response : Response
        A run on :func:`sequence_reference` of ``steps`` (position in inches).
    steps : sequence of (float, float)
        The sequence's (time of the change (s), new position (in)).

    Returns
    -------
    numpy.ndarray, shape (len(steps),)
        Per move, the 2 % settling time (s) measured from its change, within the window
        up to the next change (``inf`` if it does not settle there).
    """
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
    """How much faster (%) the NPID settles than the PID, on the mean move settling time.

    Parameters
    ----------
    pid, npid : Response
        Runs of the PID and NPID cascades on :func:`sequence_reference` of ``steps``.
    steps : sequence of (float, float)
        The sequence's (time of the change (s), new position (in)).

    Returns
    -------
    float
        100·(1 − mean NPID settling / mean PID settling), in %; positive when the NPID
        is faster.
    """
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


# --- the tuning lessons' problem (notebooks 04, 05, 06 and the report) ---------------------------

def delayed_pmdc(delay: float = 0.01, pade_order: int = 5) -> ct.TransferFunction:
    """The data-driven paper's motor 1000/(s² + 11s + 1010) behind a measurement delay.

    Notebooks 04–06 tune this plant: the 10 ms delay (a Padé approximation of order
    ``pade_order``) gives Ziegler–Nichols a Ku to work with; without it the second-order
    speed loop has none.

    Parameters
    ----------
    delay : float
        The measurement delay (s).
    pade_order : int
        Order of its Padé approximation.

    Returns
    -------
    control.TransferFunction
    """
    return DCMotor.preset("datadriven_pmdc").speed_tf() * ct.tf(*ct.pade(delay, pade_order))


TUNING_T = np.arange(2000) * 1e-3
"""The optimisers' record in notebooks 05 and 06: a unit step over 2 s at 1 ms."""
TUNING_BOUNDS = ((0.0, 2.0), (0.0, 100.0), (0.0, 0.1))
"""Search bounds (kp, ki, kd) on :func:`delayed_pmdc` in notebooks 05 and 06."""


HS_ITAE = {"memory_size": 10, "improvisations": 1240, "seed": 4}
"""Notebook 06's harmony search on ITAE: 1250 simulations."""
GA_ITAE = {"population": 50, "generations": 24, "seed": 4}
"""Notebook 06's GA on ITAE, on about the same budget as :data:`HS_ITAE`."""


def tuning_template() -> PID:
    """The PID structure the optimisers tune: derivative filtered at N = 100 rad/s.

    Returns
    -------
    PID
        Continuous, unlimited, all gains zero.
    """
    return PID(0, 0, 0, N=100.0)


_RULE_LABELS = {"classic": "ZN classic", "paper": "ZN, GA paper's Table II",
                "tyreus-luyben": "Tyreus–Luyben"}


def zn_rule_runs(t=None) -> tuple[pd.DataFrame, list[Response]]:
    """Each closed-loop rule's PI and PID on :func:`delayed_pmdc`, from the model's Ku, Tu.

    Parameters
    ----------
    t : array_like, optional
        Time grid (s) of the unit step; default 0–3 s at 1 ms.

    Returns
    -------
    table : pandas.DataFrame
        Index (rule, kind); kp, ki, kd, overshoot (%), settling (s), IAE (empty for an
        unstable loop).
    runs : list of Response
        The six step responses, in table order.
    """
    t = np.linspace(0, 3, 3001) if t is None else t
    plant = delayed_pmdc()
    ku = ultimate_gain(DCMotor.preset("datadriven_pmdc").speed_tf(), delay=0.01)
    rows, runs = [], []
    for rule in ("classic", "paper", "tyreus-luyben"):
        for kind in ("PI", "PID"):
            g = ku.ziegler_nichols(kind=kind, rule=rule)
            resp = closed_loop(plant, g.pid(N=100.0), t, label=f"{_RULE_LABELS[rule]} {kind}")
            runs.append(resp)
            metrics = resp.metrics().row("overshoot", "settling_time", "iae", time_unit="s") \
                if resp.stable else {}    # an unstable loop has no metrics: NaN in the table
            rows.append({"rule": rule, "kind": kind, "kp": g.kp, "ki": g.ki, "kd": g.kd,
                         **metrics})
    return pd.DataFrame(rows).set_index(["rule", "kind"]), runs


def reaction_curve_pis(curve: ReactionCurve, lab: Source | None = None
                       ) -> tuple[pd.DataFrame, list[Response]]:
    """The open-loop Ziegler–Nichols and SIMC PIs of a reaction curve, run on the rig.

    Each PI runs on the board of ``lab`` (:meth:`labkit.sources.Source.closed_loop`): its
    PID at the 1 kHz tick on the tachometer, output 0–12 V, a 200 rad/s step at t = 0 for
    0.4 s (notebook 04 and the report).

    Parameters
    ----------
    curve : ReactionCurve
        From :func:`labkit.tuning.reaction_curve` of a recorded step.
    lab : Source, optional
        Where to run them; the shipped recordings' virtual board (offline) by default.

    Returns
    -------
    table : pandas.DataFrame
        One row per tuning: kp, ki, rise (ms), settling (ms), overshoot (%).
    runs : list of Response
        The recorded loops from the step on.
    """
    lab = lab or RecordedSource()
    rows, runs = {}, []
    for name, g in {"open-loop ZN PI": curve.ziegler_nichols("PI"),
                    "SIMC PI": curve.simc()}.items():
        pid = PID(g.kp, g.ki, Ts=1e-3, u_min=0.0, u_max=12.0)
        resp = response_of(lab.closed_loop(pid, 200.0, 0.4), label=name)
        runs.append(resp)
        rows[name] = {"kp": g.kp, "ki": g.ki, **resp.metrics().row()}
    return pd.DataFrame(rows).T.rename_axis("tuning"), runs


LAB_TUNING_T = np.arange(400) * 1e-3
"""Time grid of the lab-motor tuning (s): 0.4 s at the board's 1 ms tick."""
LAB_TUNING_BOUNDS = [(0.0, 1.0), (0.0, 100.0)]
"""Search box of the lab-motor PI: kp in V·s/rad, ki in V/rad."""
LAB_SPEED = 200.0
"""The lab-motor tuning's step (rad/s)."""


def tune_on_lab(lab: Source, method: str = "ga", *, saturation_weights=(0.0, 1.0),
                seed: int = 1) -> tuple[pd.DataFrame, list[Response]]:
    """Tune the lab motor's PI on a model identified from ``lab``, then run it on ``lab``.

    An ARX(2,2,1) model from the first 70 % of ``lab.prbs()``; a PI (the board's: 1 ms,
    0–12 V) minimising ITAE of a 200 rad/s step over 0.4 s plus ``w`` × the fraction of
    the time the output sits at a limit, by the GA or harmony search, once per weight
    ``w``; each result predicted on the model and run on the rig (``lab.closed_loop``).
    Notebooks 05 (GA) and 06 (HS).

    Parameters
    ----------
    lab : Source
        Where to measure and run (:func:`labkit.source`); it must run experiments.
    method : {"ga", "hs"}
        The optimiser.
    saturation_weights : sequence of float
        The weights of the time at a limit to tune with (0: ITAE alone).
    seed : int
        The optimiser's seed.

    Returns
    -------
    table : pandas.DataFrame
        One row per weight: kp, ki, rise and settling (to a 5 % band) predicted and on the rig
        (ms), their ratio, the rig's overshoot (%) and its ripple over the last 0.2 s (rad/s).
    runs : list of Response
        The rig's loops from the step on.

    Raises
    ------
    ValueError
        For an unknown ``method``, or a source that cannot run new gains.
    """
    if method not in ("ga", "hs"):
        raise ValueError(f"tune_on_lab: method must be 'ga' or 'hs', got {method!r}")
    if not lab.runs_experiments:
        raise ValueError(f"tune_on_lab: {lab!r} cannot run new gains; use a rig or "
                         "'recorded'")
    model = arx(lab.prbs().split(0.7)[0], na=2, nb=2, nk=1)
    template = PID(0, 0, Ts=1e-3, u_min=0.0, u_max=12.0)
    search = ga if method == "ga" else harmony_search
    rows, runs = {}, []
    for weight in saturation_weights:
        objective = pid_objective(model, LAB_TUNING_T, r=LAB_SPEED, cost="itae",
                                  structure="PI", template=template, saturation_weight=weight)
        pid = template.with_gains(*search(objective, LAB_TUNING_BOUNDS, seed=seed).x, 0.0)
        # A 5 % band: the tachometer's quantised, noisy reading wanders across a 2 % band
        # (±4 rad/s) by itself, which would make the rig's settling time a matter of luck.
        predicted = closed_loop(model, pid, LAB_TUNING_T, r=LAB_SPEED).metrics(
            settling_band=0.05)
        measured = lab.closed_loop(pid, LAB_SPEED, LAB_TUNING_T[-1])
        run = response_of(measured, label=f"{method.upper()} PI, weight {weight:g}")
        runs.append(run)
        achieved = run.metrics(settling_band=0.05)
        rows[f"ITAE + {weight:g} × time at a limit"] = {
            "kp (V·s/rad)": pid.kp, "ki (V/rad)": pid.ki,
            "rise on model (ms)": 1e3 * predicted.rise_time,
            "rise on rig (ms)": 1e3 * achieved.rise_time,
            "settling to 5 % on model (ms)": 1e3 * predicted.settling_time,
            "settling to 5 % on rig (ms)": 1e3 * achieved.settling_time,
            "settling rig / model": achieved.settling_time / predicted.settling_time,
            "overshoot on rig (%)": achieved.overshoot,
            "ripple on rig, last 0.2 s (rad/s)": float(np.ptp(measured.y[measured.t >= 0.2]))}
    return pd.DataFrame(rows).T.rename_axis("cost"), runs


@computed_once(shown_only=("progress",))
def hs_and_ga(*, progress: bool = False) -> tuple[OptimResult, OptimResult]:
    """Harmony search and the GA minimising ITAE on :func:`delayed_pmdc`, on about one budget.

    Harmony search with :data:`HS_ITAE` (1250 simulations), the GA with :data:`GA_ITAE`
    (1250), both in :data:`TUNING_BOUNDS` over :data:`TUNING_T`: notebook 06's searches.

    Parameters
    ----------
    progress : bool
        Show the harmony search's progress bar.

    Returns
    -------
    (OptimResult, OptimResult)
        Harmony search's and the GA's results.
    """
    itae = pid_objective(delayed_pmdc(), TUNING_T, cost="itae", template=tuning_template())
    hs = harmony_search(itae, TUNING_BOUNDS, **HS_ITAE, progress=progress)
    return hs, ga(itae, TUNING_BOUNDS, **GA_ITAE)


def tunings_table(candidates: Mapping[str, tuple[Sequence[float], int]]
                  ) -> tuple[pd.DataFrame, list[Response]]:
    """Gain sets on :func:`delayed_pmdc` side by side: gains, step metrics, ITAE, simulations.

    Parameters
    ----------
    candidates : mapping of name → ((kp, ki, kd), simulations used to find them)

    Returns
    -------
    table : pandas.DataFrame
        One row per candidate: kp, ki, kd, rise (ms), settling (ms), overshoot (%), ITAE,
        simulations.
    runs : list of Response
        Their unit steps over :data:`TUNING_T`.
    """
    rows, runs = {}, []
    for name, (x, evaluations) in candidates.items():
        resp = closed_loop(delayed_pmdc(), tuning_template().with_gains(*x), TUNING_T,
                           label=name)
        runs.append(resp)
        rows[name] = {"kp": x[0], "ki": x[1], "kd": x[2],
                      **resp.metrics().row("rise_time", "settling_time", "overshoot", "itae"),
                      "simulations": evaluations}
    return pd.DataFrame(rows).T.rename_axis("tuning"), runs


BETAS = np.round(np.linspace(0.1, 0.9, 9), 2)
"""The weights β of eq. 20 that notebook 06 sweeps."""


@computed_once()
def beta_sweep(betas=BETAS, seed: int = 5) -> dict[float, tuple[OptimResult, Response]]:
    """One harmony search per β of eq. 20 on :func:`delayed_pmdc`, and its optimum's step.

    Parameters
    ----------
    betas : sequence of float
        The weights β.
    seed : int
        The harmony searches' seed (memory 10, 1240 improvisations each).

    Returns
    -------
    dict of float → (OptimResult, Response)
    """
    out = {}
    for beta in betas:
        objective = pid_objective(delayed_pmdc(), TUNING_T, cost="eq20", beta=beta,
                                  template=tuning_template())
        res = harmony_search(objective, TUNING_BOUNDS, memory_size=10, improvisations=1240,
                             seed=seed)
        out[float(beta)] = (res, closed_loop(delayed_pmdc(), tuning_template().with_gains(*res.x),
                                             TUNING_T, label=f"β = {beta:.1f}"))
    return out


def beta_table(sweep: Mapping[float, tuple[OptimResult, Response]]) -> pd.DataFrame:
    """What eq. 20's β trades: per β the optimum's gains, its step metrics and f.

    Parameters
    ----------
    sweep : the result of :func:`beta_sweep`

    Returns
    -------
    pandas.DataFrame
        Index β; kp, ki, kd, overshoot (%), rise (ms), settling (ms), ts − tr (ms), f (eq. 20).
    """
    rows = {}
    for beta, (res, resp) in sweep.items():
        m = resp.metrics()
        rows[beta] = {"kp": res.x[0], "ki": res.x[1], "kd": res.x[2],
                      **m.row("overshoot", "rise_time", "settling_time"),
                      "ts − tr (ms)": 1e3 * (m.settling_time - m.rise_time),
                      "f (eq. 20)": eq20_score(m, beta)}
    return pd.DataFrame(rows).T.rename_axis("β")


# --- the lab rig's frequency response (notebook 01a and the report) ------------------------------

#: The fit of notebook 01a: two poles and a known delay (the hold's and the filter's half samples
#: plus the lag of the electrical pole the sweep does not reach).
SWEEP_FIT = {"poles": 2, "delay": 1.5e-3}


def rig_frequency_response(sweep: Dataset, board: VirtualRig | None = None
                           ) -> tuple[FrequencyResponseEstimate, ct.TransferFunction,
                                      pd.DataFrame]:
    """The sine sweep's frequency response, the two-pole fit, and the fit beside the physics.

    Parameters
    ----------
    sweep : Dataset
        A sine-sweep recording (``labkit.source(...).sine_sweep()``); lost samples filled.
    board : VirtualRig, optional
        Whose motor and tachometer give the physical values; the shipped recordings' board
        by default.

    Returns
    -------
    estimate : FrequencyResponseEstimate
        Welch's estimate, 2 s segments.
    fit : control.TransferFunction
        B(s)/A(s) fitted with :data:`SWEEP_FIT` (without the delay).
    table : pandas.DataFrame
        Mechanical pole, filter pole and DC gain: fitted, physical and the difference (%).
    """
    board = board or VirtualRig()
    estimate = estimate_frequency_response(sweep, segment=2.0)
    fit = fit_frequency_response(estimate, SWEEP_FIT["poles"], delay=SWEEP_FIT["delay"])
    motor = board.motor.linear().speed_tf()
    found = np.sort(-ct.poles(fit).real)
    physical = {"mechanical pole (rad/s)": (found[0], float(np.min(-ct.poles(motor).real))),
                "RC filter pole (rad/s)": (found[1], 1 / board.tachometer.rc_time_constant),
                "DC gain ((rad/s)/V)": (float(ct.dcgain(fit)), float(ct.dcgain(motor)))}
    table = pd.DataFrame({"fitted": {k: v[0] for k, v in physical.items()},
                          "physical": {k: v[1] for k, v in physical.items()},
                          "difference (%)": {k: 100 * (v[0] / v[1] - 1)
                                             for k, v in physical.items()}})
    return estimate, fit, table


# --- the IMC lesson's runs (notebook 08 and the report) ------------------------------------------

SLIDE_RATE = 3300
"""Simulation grid of the slide runs (Hz): ten steps per 330 Hz controller tick."""
LOAD_AT, LOAD_TORQUE = 0.5, 0.05
"""The load step of notebook 08: when (s) and how large (N·m)."""
SMALL_STEP = 1e-4
"""The prerolling step of notebook 08: 0.1 mrad of roller angle (1 µm of table travel)."""


FAIR_PI = "PI, conventional integral"
"""The fair baseline of notebook 08: the speed PI with its integral corner at ω_c/5."""


def slide_controllers(slide: LinearSlide) -> dict[str, IMC]:
    """The paper's pair and the fair baseline for ``slide`` (its J and Km known to the model).

    Parameters
    ----------
    slide : LinearSlide
        The plant whose inertia J (kg·m²) and torque constant Km (N·m/A) the IMC's
        model takes.

    Returns
    -------
    dict of str to IMC
        ``"PID alone"`` and ``"PID + IMC"``: the paper's kind of speed PI, with its slow
        integral (corner 5 rad/s), without and with the compensation; :data:`FAIR_PI` and
        ``FAIR_PI + " + IMC"``: the same with a conventional integral (corner ω_c/5,
        :func:`labkit.imc.speed_pi`).
    """
    fair = speed_pi(slide.J, slide.Km, IMC.Ts, corner=SPEED_CROSSOVER / 5)
    return {"PID alone": IMC(J=slide.J, Km=slide.Km, enabled=False),
            "PID + IMC": IMC(J=slide.J, Km=slide.Km, enabled=True),
            FAIR_PI: IMC(J=slide.J, Km=slide.Km, pid=fair, enabled=False),
            f"{FAIR_PI} + IMC": IMC(J=slide.J, Km=slide.Km, pid=fair, enabled=True)}


def slide_load_runs(slide: LinearSlide | None = None) -> dict[str, SlideResponse]:
    """Both controllers holding position while :data:`LOAD_TORQUE` appears at :data:`LOAD_AT`.

    Parameters
    ----------
    slide : LinearSlide, optional
        Default ``LinearSlide()``.

    Returns
    -------
    dict of str → SlideResponse
        2 s at :data:`SLIDE_RATE`, one per controller of :func:`slide_controllers`.
    """
    slide = LinearSlide() if slide is None else slide
    t = np.arange(0, 2.0, 1 / SLIDE_RATE)
    load = np.where(t >= LOAD_AT, LOAD_TORQUE, 0.0)
    return {name: simulate_slide(slide, c, t, 0.0, disturbance=load, label=name)
            for name, c in slide_controllers(slide).items()}


def slide_step_runs(slide: LinearSlide | None = None) -> dict[str, SlideResponse]:
    """Both controllers on a :data:`SMALL_STEP` inside the prerolling regime (1.5 s).

    Parameters
    ----------
    slide : LinearSlide, optional
        Default ``LinearSlide()``.

    Returns
    -------
    dict of str → SlideResponse
    """
    slide = LinearSlide() if slide is None else slide
    t = np.arange(0, 1.5, 1 / SLIDE_RATE)
    step = np.full(t.size, SMALL_STEP)
    return {name: simulate_slide(slide, c, t, step, label=name)
            for name, c in slide_controllers(slide).items()}


def load_recovery_table(runs: Mapping[str, SlideResponse]) -> pd.DataFrame:
    """Per controller: the load step's peak error (µrad), recovery to ±20 µrad (s) and the
    final torque estimate (N·m), from :func:`slide_load_runs`.

    Parameters
    ----------
    runs : mapping of str to SlideResponse
        Runs holding position 0 with the load step at :data:`LOAD_AT`, as from
        :func:`slide_load_runs`.

    Returns
    -------
    pandas.DataFrame
        One row per controller; columns peak error (µrad), recovery time (s) and final
        torque estimate τ̂ (N·m).
    """
    return pd.DataFrame({name: {"peak error (µrad)": 1e6 * np.max(np.abs(r.y[r.t >= LOAD_AT])),
                                "recovery to ±20 µrad (s)": r.recovery_time(after=LOAD_AT),
                                "final torque estimate (N·m)": r.tau_hat[-1]}
                         for name, r in runs.items()}).T
