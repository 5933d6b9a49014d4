"""Printing tables the same way everywhere: notebooks, the report and nbval's checked cells."""

from __future__ import annotations

import pandas as pd

__all__ = ["show", "format_table"]


def format_table(table: pd.DataFrame, digits: int = 4) -> str:
    """The table as text, every float to ``digits`` significant digits.

    Parameters
    ----------
    table : pandas.DataFrame
        The table to format (index included).
    digits : int
        Significant digits of every float.

    Returns
    -------
    str
        ``table.to_string()`` with that float format.
    """
    return table.to_string(float_format=lambda x: f"{x:.{digits}g}")


def show(table: pd.DataFrame, digits: int = 4) -> None:
    """Print :func:`format_table` of ``table`` (what the notebooks' checked cells print).

    Parameters
    ----------
    table : pandas.DataFrame
        The table to print.
    digits : int
        Significant digits of every float.
    """
    print(format_table(table, digits))
