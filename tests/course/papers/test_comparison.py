"""labkit.course.papers.comparison: the paper-against-labkit table every reproduction returns."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.course.papers import comparison
from labkit.metrics import step_metrics


def test_comparison_reports_percent_quantities_in_points_and_missing_paper_values():
    paper = {"a": {"overshoot": 10.0, "rise_time": 2.0, "kp": np.nan}}
    ours = {"a": {"overshoot": 12.5, "rise_time": 1.0, "kp": 3.0}}
    table = comparison.comparison(paper, ours, {"kp": "kp", "rise_time": "rise (s)",
                                            "overshoot": "overshoot (%)"})
    assert list(table.index) == [("a", "kp"), ("a", "rise (s)"), ("a", "overshoot (%)")]
    assert list(table["relative"]) == ["paper gives none", "-50.00 %", "+2.50 pp"]
    assert table.loc[("a", "rise (s)"), "difference"] == -1.0
    assert np.isnan(table.loc[("a", "kp"), "difference"])


def test_comparison_defaults_to_the_step_quantities():
    values = {"rise_time": 1.0, "settling_time": 2.0, "overshoot": 3.0, "peak": 4.0, "kp": 5.0}
    table = comparison.comparison({"r": values}, {"r": values})
    assert [q for _, q in table.index] == ["rise time (s)", "settling time (s)",
                                           "overshoot (%)", "peak"]
    assert (table["difference"] == 0).all()


def test_a_quantity_the_paper_row_lacks_is_left_out_and_one_labkit_lacks_is_an_error():
    table = comparison.comparison({"a": {"kp": 2.0}}, {"a": {"kp": 3.0, "ki": 1.0}},
                                  {"ki": "ki", "kp": "kp"})
    assert list(table.index) == [("a", "kp")] and table.loc[("a", "kp"), "relative"] == \
        "+50.00 %"
    with pytest.raises(KeyError, match="ki"):
        comparison.comparison({"a": {"ki": 1.0}}, {"a": {"kp": 1.0}}, {"ki": "ki"})
    with pytest.raises(KeyError, match="b"):
        comparison.comparison({"b": {"kp": 1.0}}, {"a": {"kp": 1.0}}, {"kp": "kp"})


def test_a_paper_value_of_zero_has_a_difference_but_no_percentage():
    """Paper 002's Table 1 prints kd = 0: a percentage of it is undefined (it once divided by
    zero); in percentage points it is fine."""
    table = comparison.comparison({"a": {"kd": 0.0, "overshoot": 0.0}},
                                  {"a": {"kd": 0.25, "overshoot": 1.5}},
                                  {"kd": "kd", "overshoot": "overshoot (%)"})
    assert table["difference"].tolist() == [0.25, 1.5]
    assert table["relative"].tolist() == ["paper gives 0", "+1.50 pp"]


def test_the_step_quantities_of_a_first_order_lag_are_its_closed_forms():
    """1 − e^(−t/τ): rise 10–90 % τ·ln 9, settling to 2 % τ·ln 50, no overshoot, peak 1,
    IAE τ, ITAE τ²."""
    tau, t = 0.1, np.linspace(0.0, 2.0, 20001)
    values = comparison._step_values(step_metrics(t, 1 - np.exp(-t / tau), r=1.0), kp=3.0)
    assert values["rise_time"] == pytest.approx(tau * np.log(9), rel=1e-6)
    assert values["settling_time"] == pytest.approx(tau * np.log(50), rel=1e-6)
    assert values["overshoot"] == pytest.approx(0.0, abs=1e-9)
    assert values["peak"] == pytest.approx(1.0, rel=1e-6)
    assert values["iae"] == pytest.approx(tau, rel=1e-6)
    assert values["itae"] == pytest.approx(tau ** 2, rel=1e-6)
    assert values["kp"] == 3.0
