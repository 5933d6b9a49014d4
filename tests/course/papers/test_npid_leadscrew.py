"""labkit.course.papers.npid_leadscrew (seed 000): the lead-screw NPID paper's tables on small
inputs (no tuner runs; the report's Table 4 with labkit's tuned cascades is in
tests/test_report.py)."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import COLUMNS
from labkit.course.papers import npid_leadscrew
from labkit.sim import Response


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
