"""labkit.course.papers.datadriven_pmdc: eq. 6 against eq. 8, and Tables 5 to 7."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from labkit.course.papers.datadriven_pmdc import (
    DATADRIVEN_GA_BOUNDS,
    DATADRIVEN_PID,
    EQ6,
    EQ8,
    datadriven_ga_table,
    datadriven_itae_objective,
    eq6_vs_eq8,
)
from labkit.models import DCMotor


def test_eq8_is_the_motor_preset_the_tables_use():
    tf = DCMotor.preset("datadriven_pmdc").speed_tf()
    num, den = np.ravel(tf.num[0][0]), np.ravel(tf.den[0][0])
    num, den = num / den[0], den / den[0]
    assert num[-1] == pytest.approx(EQ8["gain b0"], rel=1e-3)
    assert den[1:] == pytest.approx([EQ8["a1"], EQ8["a0"]], rel=1e-3)


def test_eq6_vs_eq8_gives_each_coefficients_error_relative_to_the_physical_model():
    model = SimpleNamespace(num=np.array([990.0]), den=np.array([1.0, 11.0, 1030.2]))
    table = eq6_vs_eq8(model)
    assert list(table.index) == ["gain b0", "a1", "a0"]
    assert table.loc["gain b0", "labkit error %"] == pytest.approx(-1.0)
    assert table.loc["a1", "labkit error %"] == pytest.approx(0.0)
    assert table.loc["a0", "labkit error %"] == pytest.approx(2.0)
    # the paper's own error: eq. 6 against eq. 8
    assert table.loc["a0", "paper error %"] == pytest.approx(100 * (EQ6["a0"] - 1010) / 1010)


def test_the_itae_objective_at_the_papers_ga_gains_is_far_below_the_itae_it_prints():
    """The paper's 0.3102 cannot come from its own plant and cost: labkit's is ~0.007
    (notebook 05 says so with this number)."""
    ga = DATADRIVEN_PID["GA (ITAE)"]
    itae = datadriven_itae_objective()(np.array([[ga["kp"], ga["ki"], ga["kd"]],
                                                 [0.0, 0.0, 0.0]]))
    assert 0.001 < itae[0] < 0.03 < ga["itae"]
    assert not np.isfinite(itae[1]) or itae[1] > 1.0     # no control: the error stays
    assert all(lo <= ga[k] <= hi for (lo, hi), k in zip(DATADRIVEN_GA_BOUNDS, "kp ki kd".split(),
                                                       strict=True))


def test_the_ga_table_holds_both_papers_rows_and_labkits():
    ga = DATADRIVEN_PID["GA (ITAE)"]
    table = datadriven_ga_table((ga["kp"], ga["ki"], ga["kd"]), n=20001)
    rows = list(dict.fromkeys(table.index.get_level_values(0)))
    assert rows == ["auto-tuned (Table 5 gains)", "GA (Table 6 gains)", "labkit GA, same set-up"]
    ours = table.loc[("labkit GA, same set-up", "kp")]
    assert ours["labkit"] == ga["kp"] and ours["relative"] == "+0.00 %"
    # the same gains simulated twice give the same numbers
    for q in ("ITAE", "overshoot (%)"):
        assert table.loc[("GA (Table 6 gains)", q)]["labkit"] == \
            table.loc[("labkit GA, same set-up", q)]["labkit"]
    # this plant rises in well under the paper's 2 s (the notebook's point)
    assert table.loc[("GA (Table 6 gains)", "rise time (s)")]["labkit"] < 0.01
