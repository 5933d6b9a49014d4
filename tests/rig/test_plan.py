"""labkit.rig.plan: the plans the board runs on its own clock, and the targets it must apply."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import PID
from labkit.rig import experiments as ex
from labkit.rig import protocol as p
from labkit.rig.plan import Plan, float32_gain_problem, prbs_state, prbs_target, xorshift32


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


# ------------------------------------------------------------------ the board's random levels
def test_xorshift32_is_marsaglias_13_17_5_on_32_bits():
    assert xorshift32(1) == 270369                 # 1 ^ 1<<13 = 8193; ^ >>17; ^ <<5
    assert xorshift32(0) == 0                      # why a plan's state must not be 0
    state, ref = 0x2545F491, np.uint32(0x2545F491)
    with np.errstate(over="ignore"):
        for _ in range(1000):                      # against numpy's wrapping uint32
            ref ^= ref << np.uint32(13)
            ref ^= ref >> np.uint32(17)
            ref ^= ref << np.uint32(5)
            state = xorshift32(state)
            assert 0 < state <= 0xFFFFFFFF and state == int(ref)


def test_a_random_target_is_the_top_bit_or_the_level_index_in_float32():
    low, high = prbs_target(0x7FFFFFFF, 6.0, 1.0), prbs_target(0x80000000, 6.0, 1.0)
    assert (low, high) == (-5.0, 7.0) and low.dtype == np.float32
    # five levels from −5 to 7 V, index ⌊draw·5/2³²⌋
    draws = [0, (1 << 32) // 5 + 1, 2 * (1 << 32) // 5 + 1, 0xFFFFFFFF]
    assert [float(prbs_target(d, 6.0, 1.0, 5)) for d in draws] == [-5.0, -2.0, 1.0, 7.0]
    third = prbs_target(0, 1.0, 0.0, 3) + np.float32(1.0) * np.float32(2.0) / np.float32(2.0)
    assert third == prbs_target((1 << 32) // 3 + 1, 1.0, 0.0, 3)


@pytest.mark.parametrize("seed, state", [
    (0, 0x9E3779B9), (0x9E3779B9, 0x9E3779B9), (5, 5 ^ 0x9E3779B9),
    ((1 << 32) + 5, 5 ^ 0x9E3779B9), (-1, 0xFFFFFFFF ^ 0x9E3779B9)])
def test_any_seed_gives_a_valid_nonzero_state_from_its_low_32_bits(seed, state):
    assert prbs_state(seed) == state


# ------------------------------------------------------------------ plans from steps
def test_the_rows_run_from_t_0_to_the_duration_inclusive():
    assert Plan.ticks_for(1.0, 1000, 1) == 1001
    assert Plan.ticks_for(1.0, 1000, 3) == 3 * 333 + 1      # 334 rows: 0 … 0.999 s
    plan = Plan(p.MODE_OPEN_LOOP, Plan.ticks_for(0.02, 1000, 4), 4, ((0, 1.0),))
    assert plan.ticks == 21 and plan.rows == 6              # ticks 0, 4, …, 20


def test_steps_before_the_start_replace_the_initial_target_and_steps_past_the_end_are_left_out():
    plan = Plan.from_steps(p.MODE_OPEN_LOOP, 0.01, 1000,
                           [(-1.0, 2.0), (0.003, 5.0), (0.011, 9.0), (5.0, 9.0)], initial=0.0)
    assert plan.levels == ((0, 2.0), (3, 5.0))
    np.testing.assert_array_equal(plan.targets(), [2.0] * 3 + [5.0] * 8)
    assert plan.targets().dtype == np.float32
    frames = plan.frames()
    assert isinstance(frames[0], p.SetPlan) and frames[0].levels == 2
    assert [(f.index, f.at, f.value) for f in frames[1:]] == [(0, 0, 2.0), (1, 3, 5.0)]
    assert plan.describe(1000) == ("open-loop voltage: voltage 2 at 0 s, 5 at 0.003 s; "
                                   "0.011 s on the board's clock")


@pytest.mark.parametrize("kwargs, says", [
    ({"mode": p.MODE_OFF}, "mode must be open loop, PID, relay or state feedback, got 0"),
    ({"ticks": 0}, r"the experiment must last 1 … 2³²−1 board ticks, got 0"),
    ({"decimation": 0}, "decimation must be 1 … 65535 ticks, got 0"),
    ({"levels": ()}, "a plan holds 1 … 16 levels.*got 0"),
    ({"levels": tuple((i, 1.0) for i in range(17))}, "a plan holds 1 … 16 levels.*got 17"),
    ({"levels": ((1, 1.0),)}, "the first level must start at tick 0, got 1"),
    ({"levels": ((0, 1.0), (5, 2.0), (3, 1.0))}, "level 2 at tick 3 is out of order"),
    ({"levels": ((0, 1.0), (10, 2.0))}, r"level 1 at tick 10 is out of order or past the end "
                                        r"\(10 ticks\)"),
    ({"levels": ((0, float("nan")),)}, "level 0 = nan is not a finite 32-bit float"),
    ({"levels": ((0, 1e39),)}, "level 0 = 1e[+]?39 is not a finite 32-bit float"),
    ({"prbs_hold": 5, "prbs_seed": 0}, "prbs_seed must be a 32-bit state ≠ 0"),
    ({"prbs_hold": 5, "prbs_seed": 1, "levels": ((0, 1.0),)},
     "give levels or a pseudo-random target, not both"),
    ({"prbs_hold": 70000, "prbs_seed": 1},
     "a random level must be held 1 … 65535 ticks, got 70000"),
    ({"prbs_hold": 5, "prbs_seed": 1, "prbs_level": 3e38, "prbs_offset": 3e38},
     "prbs_offset ± prbs_level = 6e[+]?38 is not a finite 32-bit float"),
])
def test_a_plan_the_board_cannot_run_is_refused_naming_what(kwargs, says):
    settings = {"mode": p.MODE_OPEN_LOOP, "ticks": 10, "levels": ((0, 1.0),), **kwargs}
    if settings.get("prbs_hold") and "levels" not in kwargs:
        settings["levels"] = ()
    with pytest.raises(ValueError, match=f"Plan: {says}"):
        Plan(**settings)


def test_the_random_plan_says_what_it_draws():
    plan = Plan(p.MODE_OPEN_LOOP, 100, prbs_hold=10, prbs_seed=prbs_state(2), prbs_level=6.0,
                prbs_offset=6.0, prbs_steps=7)
    assert plan.describe(1000) == ("open-loop voltage: random (7 levels) 6 ± 6 held 0.01 s, "
                                   "0.1 s on the board's clock")
    targets = plan.targets()
    assert set(np.unique(targets)) <= {0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0}
    assert np.all(targets.reshape(10, 10) == targets[::10, None])    # held 10 ticks each


# ------------------------------------------------------------------ float32 gains
@pytest.mark.parametrize("gains, says", [
    ((1.0, 2.0, 1e-3, 100.0), None),
    ((1.0, 2.0, 0.0, None), None),
    ((float("inf"), 0.0, 0.0, None), "kp = inf does not fit the board's 32-bit float"),
    ((1.0, 0.0, 0.0, float("nan")), "N = nan does not fit"),
    ((1.0, 0.0, 3e38, None), "kd/Ts overflows the board's 32-bit float"),
    ((1.0, 0.0, 1.0, 1e-40), "1/N overflows"),
    ((1.0, 3e38, 0.0, None), None),                 # ki·Ts = 3e35: fits
])
def test_the_float32_gain_check_names_the_coefficient_that_overflows(gains, says):
    problem = float32_gain_problem(*gains, tick_hz=1000)
    if says is None:
        assert problem is None
    else:
        assert problem is not None and problem.startswith(says), problem
