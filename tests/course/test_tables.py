"""labkit.course.tables: tables printed the same way in the notebooks, the report and nbval's
checked cells (a digit more or less would fail a checked cell)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from labkit.course.tables import format_table, show


@pytest.fixture
def table():
    return pd.DataFrame({"x": [1234.5678, 0.000123456, np.nan, np.inf], "n": [1, 2, 3, 4],
                         "name": ["a", "b", "c", "d"]},
                        index=pd.Index(["r1", "r2", "r3", "r4"], name="row"))


def test_every_float_gets_the_significant_digits_asked_for(table):
    assert format_table(table, digits=3).splitlines() == [
        "           x  n name",
        "row                 ",
        "r1  1.23e+03  1    a",
        "r2  0.000123  2    b",
        "r3       NaN  3    c",
        "r4       inf  4    d"]
    four = format_table(table)                       # four by default
    assert "1235" in four and "0.0001235" in four and "1234.5678" not in four


def test_show_prints_a_table_with_its_index_and_rows_without(table, capsys):
    show(table)
    assert capsys.readouterr().out == format_table(table) + "\n"
    show([{"kp": 0.123456, "tuning": "ZN"}, {"kp": 2.0, "tuning": "SIMC"}], digits=2)
    assert capsys.readouterr().out.splitlines() == [
        "  kp tuning", "0.12     ZN", "   2   SIMC"]
