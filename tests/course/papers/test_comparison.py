"""labkit.course.papers.comparison: the paper-against-labkit table every reproduction returns."""

from __future__ import annotations

import numpy as np

from labkit.course.papers import comparison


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
