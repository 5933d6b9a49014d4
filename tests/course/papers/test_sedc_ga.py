"""labkit.course.papers.sedc_ga: Table IV of the GA-tuned separately excited motor paper."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.course.papers.sedc_ga import (
    TABLE_IV_GA_BOUNDS,
    TABLE_IV_SEDC,
    table_iv_ga,
    table_iv_ga_objective,
    table_iv_loops,
    table_iv_sedc,
)


def _relative(table, row, quantity) -> float:
    line = table.loc[(row, quantity)]
    return float(line["labkit"] - line["paper"]) / abs(float(line["paper"]))


@pytest.mark.parametrize("row", ["conventional", "tuned", "GA (IAE)"])
def test_table_iv_is_reproduced_row_by_row(row):
    table = table_iv_sedc(rows=(row,))
    assert abs(_relative(table, row, "rise time (s)")) < 0.03
    assert abs(_relative(table, row, "peak")) < 0.01
    line = table.loc[(row, "overshoot (%)")]
    assert abs(line["labkit"] - line["paper"]) < 1.0                # percentage points
    if row == "GA (IAE)":
        assert table.loc[(row, "settling time (s)")]["relative"] == "paper gives none"
    else:
        assert abs(_relative(table, row, "settling time (s)")) < 0.01


def test_an_unknown_row_is_named():
    with pytest.raises(KeyError, match="PID"):
        table_iv_sedc(rows=("PID",))


def test_the_two_loops_settle_at_the_unit_step_and_are_labelled_with_their_gains():
    loops = table_iv_loops()
    assert [r.label for r in loops] == ["conventional: kp=100, ki=100",
                                        "tuned: kp=2.182, ki=35.81"]
    for r in loops:
        assert r.y[-1] == pytest.approx(1.0, abs=0.01)            # PI: no offset
    # the conventional loop is the faster and the more oscillatory one (the paper's point)
    conv, tuned = (r.metrics() for r in loops)
    assert conv.rise_time < tuned.rise_time and conv.overshoot > tuned.overshoot


def test_the_ga_objective_ranks_the_papers_ga_gains_above_its_tuned_ones():
    cost = table_iv_ga_objective()
    ga, tuned = (TABLE_IV_SEDC[k] for k in ("GA (IAE)", "tuned"))
    iae = cost(np.array([[ga["kp"], ga["ki"]], [tuned["kp"], tuned["ki"]]]))
    assert np.all(np.isfinite(iae)) and iae[0] < iae[1]
    box = zip(TABLE_IV_GA_BOUNDS, ("kp", "ki"), strict=True)
    assert all(lo <= ga[k] <= hi for (lo, hi), k in box)


def test_table_iv_ga_simulates_the_papers_gains_and_labkits_side_by_side():
    ga = TABLE_IV_SEDC["GA (IAE)"]
    table = table_iv_ga((ga["kp"], ga["ki"]))
    same = "paper's gains, simulated"
    assert set(table.index.get_level_values(0)) == {same, "labkit GA"}
    # the same gains twice: the same simulated numbers, and gains 0 % from the paper's
    for quantity in ("rise time (s)", "overshoot (%)", "peak"):
        assert table.loc[(same, quantity)]["labkit"] == table.loc[("labkit GA", quantity)]["labkit"]
    assert table.loc[("labkit GA", "kp")]["relative"] == "+0.00 %"
    iae = table.loc[(same, "IAE")]
    assert np.isnan(iae["paper"]) and iae["labkit"] == pytest.approx(
        float(table_iv_ga_objective()(np.array([[ga["kp"], ga["ki"]]]))[0]), rel=1e-6)
