"""labkit.course.papers.arduino_pmdc (seed 002): first-principles against data-driven models of
a 12 V PMDC motor — Table 1's linear row, eq. 9 as printed, the "30 % faster" claim."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.controllers import PID
from labkit.course.papers import arduino_pmdc as paper


def test_eq9_as_printed_has_a_pole_outside_the_unit_circle():
    """z² − 0.9134 z − 0.9859: roots (0.9134 ± √(0.9134² + 4·0.9859))/2, one of them ≈ 1.51 —
    the printed linear block is unstable, whatever its Hammerstein–Wiener fit was."""
    got = paper.eq9_as_printed()
    root = math.sqrt(0.9134 ** 2 + 4 * 0.9859)
    np.testing.assert_allclose(np.sort(got["poles"].real), [(0.9134 - root) / 2,
                                                            (0.9134 + root) / 2], rtol=1e-12)
    assert got["unstable"] is True and np.max(np.abs(got["poles"])) > 1.5
    num, den = paper.EQ9_002
    assert got["dc_gain"] == pytest.approx((0.04978706836 + 0.3967 - 0.1197)
                                           / (1 - 0.9134 - 0.9859), rel=1e-12)


def test_the_30_percent_claim_is_table_1s_own_linear_and_nonlinear_rows():
    linear, nonlinear = paper.TABLE1_002["linear model"], paper.TABLE1_002["non-linear model"]
    for key in ("rise_time", "settling_time"):
        faster = 100 * (1 - nonlinear[key] / linear[key])
        assert faster == pytest.approx(paper.NONLINEAR_FASTER_PERCENT, abs=1.0), key


def test_table_1s_linear_row_is_eq8_under_the_papers_pi_at_each_sample_time():
    table = paper.table1_linear_row()
    rows = [f"eq. 8 + PI, Ts = {ms} ms" for ms in (1, 5, 10)]
    assert list(table.index) == [(r, q) for r in rows
                                 for q in ("rise time (s)", "settling time (s)")]
    assert (table.xs("rise time (s)", level="quantity")["paper"] == 2.13).all()
    assert (table.xs("settling time (s)", level="quantity")["paper"] == 3.82).all()
    # eq. 8 is stated without its sample time: at each one tried the paper's PI gives the
    # paper's times within 4 % (3.4 % at 1 ms, 1.1 % at 10 ms).
    assert (table["difference"].abs() / table["paper"] < 0.04).all(), table
    # An independent look at one: python-control's own 10–90 % rise time of the same loop.
    num, den = paper.EQ8_002
    gains = paper.TABLE1_002["linear model"]
    plant = ct.tf(num + [0.0, 0.0], den, dt=0.01)
    pi = ct.sample_system(PID(gains["kp"], gains["ki"]).tf(), 0.01, "tustin")
    info = ct.step_info(ct.feedback(pi * plant, 1), T=np.arange(0.0, 20.0, 0.01))
    assert table.loc[(rows[2], "rise time (s)"), "labkit"] == pytest.approx(info["RiseTime"],
                                                                           abs=0.011)
