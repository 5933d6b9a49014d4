"""Enhanced nonlinear PID tuned by harmony search for a lead-screw servomechanism (seed
``000``): Table 2 (model MSEs), Table 3 (cascade gains), Table 4 and the "40 % faster" claim,
the tuned cascades.

Its tables follow :mod:`labkit.course.papers`' convention (the paper's value, labkit's, the
difference).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from ..._base.computed_once import computed_once
from ...controllers import Cascade, default_template
from ...metrics import step_metrics
from ...models import LeadScrewServo
from ...sim import Response
from ...tuning import cascade_objective, harmony_search
from .comparison import _QUANTITIES, _step_values, comparison

__all__ = ["TABLE2_LEADSCREW", "leadscrew_table2", "TABLE3_LEADSCREW", "TABLE4_LEADSCREW",
           "NPID_FASTER_PERCENT", "SEQUENCE_STEPS", "CASCADE_HS", "CASCADE_T", "tuned_cascades",
           "table3_cascades", "sequence_reference", "move_settling_times", "npid_faster",
           "leadscrew_table4"]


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


def table3_cascades() -> dict[str, Cascade]:
    """The paper's Table 3 gains as labkit cascades (:func:`labkit.controllers.default_template`).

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
