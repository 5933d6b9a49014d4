"""labkit.rig.recording: rows placed by board time, the file written as they come, the plan
checked sample by sample (the host's and the offline board's recordings)."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.data import load
from labkit.errors import RigError
from labkit.rig import experiments as ex
from labkit.rig import protocol as p
from labkit.rig.plan import Plan
from labkit.rig.recording import PlanCheck, Recording


def test_recording_rows_follow_board_time_across_gaps_wraps_and_resets():
    """The row placement behind every recording, fed frames directly."""
    from labkit.rig.recording import Recording

    def sample(us, y):
        return p.Sample(time_us=us & 0xFFFFFFFF, u=1.0, y=float(y), r=0.0)

    rec = Recording(6, 1e-3, {})
    start = (1 << 32) - 2000  # the board clock wraps at 2**32 µs in the middle
    for k in (0, 1, 3, 4):    # the sample at k = 2 is lost
        rec.add(sample(start + 1000 * k, y=k))
    rec.add(sample(start + 1000 * 4, y=99))  # a repeat of the last one changes nothing
    rec.add(sample(start + 1000 * 5, y=5))
    assert rec.full and rec.lost_rows == [2]
    np.testing.assert_array_equal(rec.rows[:, 2], [0, 1, np.nan, 3, 4, 5])
    np.testing.assert_allclose(rec.rows[:, 0], np.arange(6) * 1e-3)
    reset = Recording(10, 1e-3, {})
    reset.add(sample(5_000_000, y=0))
    with pytest.raises(RigError, match="clock went back from 5000000 to 10000 µs.*reset"):
        reset.add(sample(10_000, y=1))  # a rebooted board starts its clock again
    stalled = Recording(10, 1e-3, {})
    stalled.add(sample(0, y=0))
    with pytest.raises(RigError, match="clock jumped by 2 s.*reset"):
        stalled.add(sample(2_000_000, y=1))


def _sample(k: int, u: float = 6.0, y: float | None = None, r: float = 0.0, flags: int = 0,
            start: int = 0) -> p.Sample:
    return p.Sample(time_us=start + 1000 * k, u=u, y=float(k if y is None else y), r=r,
                    flags=flags)


def _header(n_seconds: float = 0.009) -> tuple[Plan, dict]:
    step = ex.step(6.0, n_seconds, pre=0.0)
    plan = step.plan(1000)
    return plan, step.header(plan, 1000, {"port": "test", "baud": None, "protocol": "1.4"},
                             "tests/rig/test_recording.py")


def test_samples_lost_at_the_end_are_rows_too_and_the_file_says_which(tmp_path):
    """Rows lost in the middle and at the end are NaN in the dataset, and the file's header,
    rewritten when it closes, names them; the warning says where and what to do."""
    plan, header = _header()
    path = tmp_path / "lossy.csv"
    rec = Recording(plan.rows, 1e-3, header, path=path)
    for k in (0, 1, 2, 4, 5, 6):                   # 3 lost on the link, 7–9 never came
        assert rec.add(_sample(k)) == k
    rec.finish_lost()
    rec.close()
    assert rec.full and rec.lost_rows == [3, 7, 8, 9]
    data = rec.dataset()
    assert np.isnan(data.y[[3, 7, 8, 9]]).all() and data.y[6] == 6.0
    assert data.meta == {"lost_frames": 4, "lost_rows": [3, 7, 8, 9]}
    on_disk = load(path)
    assert on_disk.meta == data.meta and len(on_disk) == 10
    np.testing.assert_array_equal(on_disk.y, data.y)
    message = rec.lost_message(path)
    assert message.startswith("4 of 10 samples were lost on the link during the recording "
                              "(at t = 0.003, 0.007, 0.008, 0.009 s)")
    assert f"in {path}" in message and "data.fill_missing()" in message


def test_the_warning_names_the_first_five_lost_samples_only():
    rec = Recording(20, 1e-3, {})
    rec.add(_sample(0))
    rec.add(_sample(19))                           # 1 … 18 lost
    assert rec.lost_rows == list(range(1, 19))
    assert "(at t = 0.001, 0.002, 0.003, 0.004, 0.005, … s)" in rec.lost_message(None)
    assert rec.add(_sample(25)) is None            # past the end: nothing


def test_a_recording_cut_short_says_how_far_it_got(tmp_path):
    plan, header = _header()
    path = tmp_path / "cut.csv"
    rec = Recording(plan.rows, 1e-3, header, path=path)
    for k in range(4):
        rec.add(_sample(k))
    rec.close()
    assert rec.cut_short(path) == (f"recording cut short after 4 of 10 samples; the 4 whole "
                                   f"rows written are in {path}")
    assert len(load(path)) == 4
    assert Recording(10, 1e-3, {}).cut_short(None) == "recording cut short after 0 of 10 samples"


def test_a_failing_live_plot_costs_neither_the_row_nor_the_close(tmp_path):
    """The row is the recording's though the plot raised; ``close`` never raises, even when
    the plot's ``finish`` does, and the file is finished."""
    plan, header = _header()

    class Broken:
        def __call__(self, t, u, y, r):
            raise RuntimeError("the plot is broken")

        def finish(self):
            raise RuntimeError("and so is its end")

    path = tmp_path / "plot.csv"
    rec = Recording(plan.rows, 1e-3, header, path=path, live=Broken())
    for k in range(2):
        with pytest.raises(RuntimeError, match="the plot is broken"):
            rec.add(_sample(k))
    assert rec.k == 2 and rec.rows[1, 2] == 1.0
    rec.close()
    assert len(load(path)) == 2


def test_a_clock_wrapped_between_the_plans_start_and_the_first_sample_received_counts_once():
    """The plan started 500 µs before the board's 2³² µs clock wraps and its first sample was
    lost: the next one, 1 ms on (time 500 µs after the wrap), is row 1, not past the end."""
    rec = Recording(4, 1e-3, {})
    rec.origin_us = (1 << 32) - 500                # the plan's tick 0, from its PLAN_EVENT
    assert rec.add(p.Sample(time_us=500, u=6.0, y=1.0, r=0.0)) == 1
    assert rec.add(p.Sample(time_us=1500, u=6.0, y=2.0, r=0.0)) == 2
    assert rec.lost_rows == [0] and rec.rows[1:3, 2].tolist() == [1.0, 2.0]


# ------------------------------------------------------------------ the plan check
def test_the_plan_check_names_the_first_sample_off_the_plan():
    plan, _ = _header()                            # 6 V from tick 0, 10 ticks
    check = PlanCheck(plan)
    check.see(0, _sample(0, u=6.0))
    check.see(None, _sample(1, u=-1.0))            # a row that was not placed: not checked
    check.raise_if_not_applied("x.csv")            # nothing wrong yet
    check.see(2, _sample(2, u=5.0))
    check.see(3, _sample(3, u=4.0))                # only the first mismatch is kept
    with pytest.raises(RigError, match=r"did not apply the experiment's plan: at plan tick 2 "
                                       r"it had voltage 5 where the plan says 6 \(the "
                                       r"recording is in x.csv\).*firmware"):
        check.raise_if_not_applied("x.csv")


def test_a_saturated_sample_may_be_short_of_the_plan_but_not_beyond_it_or_reversed():
    plan = Plan(p.MODE_OPEN_LOOP, 10, levels=((0, 20.0),))            # more than the 12 V
    for u, ok in ((12.0, True), (20.0, True), (21.0, False), (-12.0, False)):
        check = PlanCheck(plan)
        check.see(0, _sample(0, u=u, flags=p.FLAG_SATURATED))
        assert (check.first_wrong is None) == ok, u
    check = PlanCheck(plan)
    check.see(0, _sample(0, u=12.0))                                   # not flagged: wrong
    assert check.first_wrong == (0, 12.0, 20.0)


def test_with_the_boards_pid_the_reference_is_checked_not_the_voltage():
    plan = Plan.from_steps(p.MODE_PID, 0.009, 1000, [(0.005, 200.0)], initial=0.0,
                           decimation=2)
    check = PlanCheck(plan)
    for row in range(plan.rows):                   # rows at ticks 0, 2, 4, 6, 8
        check.see(row, _sample(row, u=3.0 * row, r=200.0 if 2 * row >= 5 else 0.0))
    assert check.first_wrong is None
    late = PlanCheck(plan)
    late.see(2, _sample(2, r=0.0))                 # tick 4: 0, as planned
    late.see(3, _sample(3, r=0.0))                 # tick 6: should be 200
    with pytest.raises(RigError, match="at plan tick 6 it had reference 0 where the plan says "
                                       "200"):
        late.raise_if_not_applied(None)
