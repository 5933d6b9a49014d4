"""labkit.course.papers: the paper tables' shared pieces, on small inputs (no tuner runs).

The full tables, with labkit's tuned loops, are checked in ``tests/test_report.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import COLUMNS
from labkit.course.papers import comparison, npid_leadscrew, slide_imc
from labkit.sim import Response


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


def test_table3_cascades_carry_the_papers_gains():
    cascades = npid_leadscrew.table3_cascades()
    for kind, values in npid_leadscrew.TABLE3_LEADSCREW.items():
        assert tuple(values) == COLUMNS[kind]
        assert cascades[kind].kind == kind
        assert list(cascades[kind].params()) == list(values.values())


def _first_order_tracking(t: np.ndarray, r: np.ndarray, tau: float) -> Response:
    """y follows each reference change as 1 − exp(−t/τ) from where it was."""
    y = np.zeros_like(t)
    for k in range(1, t.size):
        dt = t[k] - t[k - 1]
        y[k] = r[k - 1] + (y[k - 1] - r[k - 1]) * np.exp(-dt / tau)
    return Response(t, r, y, np.zeros_like(t))


def test_move_settling_times_measure_each_move_from_its_reference_change():
    t = np.arange(0, 12.0, 1e-3)
    r = npid_leadscrew.sequence_reference(t)
    assert r[0] == 3.0 and r[t.searchsorted(3.5)] == 7.0 and r[-1] == 5.0
    times = npid_leadscrew.move_settling_times(_first_order_tracking(t, r, 0.1))
    # A first-order lag settles to 2 % of any move after τ·ln 50 ≈ 0.391 s.
    assert times == pytest.approx(np.full(4, 0.1 * np.log(50)), abs=2e-3)
    slow = _first_order_tracking(t, r, 0.2)
    faster = npid_leadscrew.npid_faster(slow, _first_order_tracking(t, r, 0.1))
    assert faster == pytest.approx(50.0, abs=0.5)


def test_imc_prerolling_table_compares_the_pid_with_the_papers_08_s():
    t = np.arange(0, 2.0, 1e-3)
    r = np.ones_like(t)
    table = slide_imc.imc_prerolling_table(_first_order_tracking(t, r, 0.25),
                                        _first_order_tracking(t, r, 0.01))
    pid = table.loc["PID alone"].iloc[0]
    assert pid["paper"] == 0.8
    assert pid["labkit"] == pytest.approx(0.25 * np.log(20), abs=2e-3)  # 5 % band
    assert table.loc["PID + IMC"].iloc[0]["relative"] == "paper gives none"
