"""labkit.rig.plan: the plans the board runs on its own clock, and the targets it must apply."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import PID
from labkit.rig import experiments as ex


def test_the_multi_level_plan_is_the_firmware_tests_sequence():
    """The host's levels for the seed firmware/test/test_core.cpp uses (5 levels, -6.5 … 5.5 V:
    indices 4, 2, 1, 0, 4), and a plan refuses a level count the board cannot draw."""
    from labkit.rig import protocol as p
    from labkit.rig.plan import Plan

    plan = Plan(p.MODE_OPEN_LOOP, 50, prbs_hold=10, prbs_seed=0x2545F491, prbs_level=6.0,
                prbs_offset=-0.5, prbs_steps=5)
    np.testing.assert_array_equal(plan.targets()[::10], [5.5, -0.5, -3.5, -6.5, 5.5])
    assert plan.frames()[0].levels == 5 and "5 levels" in plan.describe(1000)
    binary = Plan(p.MODE_OPEN_LOOP, 50, prbs_hold=10, prbs_seed=0x2545F491, prbs_level=6.0,
                  prbs_offset=-0.5)
    assert binary.frames()[0].levels == 0  # a 1.2 board's binary plan, unchanged
    np.testing.assert_array_equal(binary.targets()[::10], [5.5, 5.5, -6.5, -6.5, 5.5])
    with pytest.raises(ValueError, match="2 … 16 levels, got prbs_steps = 17"):
        Plan(p.MODE_OPEN_LOOP, 50, prbs_hold=10, prbs_seed=1, prbs_steps=17)


def test_reference_steps_land_on_ticks_and_two_at_one_time_are_refused():
    """Steps in any order; of two that land on one tick the later counts; two at the same
    time to different targets are a mistake, named (the larger one used to win)."""
    from labkit.rig import protocol as p
    from labkit.rig.plan import Plan

    plan = Plan.from_steps(p.MODE_PID, 0.01, 1000, [(0.0052, 3.0), (0.002, 1.0), (0.0049, 2.0)],
                           initial=0.0)
    assert plan.levels == ((0, 0.0), (2, 1.0), (5, 3.0))
    with pytest.raises(ValueError, match="two steps at t = 0.5 s, to 100 and to 0"):
        ex.closed_loop(PID(1.0, 1.0, Ts=1e-3), [(0.5, 100.0), (0.5, 0.0)], 1.0).plan(1000)
