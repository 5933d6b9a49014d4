"""labkit.course.papers.slide_imc (seed 003): the linear slide's prerolling-friction result
and notebook 08's runs."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.course.papers import slide_imc
from labkit.sim import Response


def _first_order_tracking(t: np.ndarray, r: np.ndarray, tau: float) -> Response:
    """y follows each reference change as 1 − exp(−t/τ) from where it was."""
    y = np.zeros_like(t)
    for k in range(1, t.size):
        dt = t[k] - t[k - 1]
        y[k] = r[k - 1] + (y[k - 1] - r[k - 1]) * np.exp(-dt / tau)
    return Response(t, r, y, np.zeros_like(t))


def test_imc_prerolling_table_compares_the_pid_with_the_papers_08_s():
    t = np.arange(0, 2.0, 1e-3)
    r = np.ones_like(t)
    table = slide_imc.imc_prerolling_table(_first_order_tracking(t, r, 0.25),
                                        _first_order_tracking(t, r, 0.01))
    pid = table.loc["PID alone"].iloc[0]
    assert pid["paper"] == 0.8
    assert pid["labkit"] == pytest.approx(0.25 * np.log(20), abs=2e-3)  # 5 % band
    assert table.loc["PID + IMC"].iloc[0]["relative"] == "paper gives none"
