"""labkit.rig.offline.run_offline: an experiment on the virtual board's firmware, tick after
tick in this process — the recording a host would make, the same on every run."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import PID
from labkit.data import load
from labkit.errors import RigError
from labkit.models import Tachometer
from labkit.rig import experiments as ex
from labkit.rig.offline import OFFLINE_PORT, run_offline
from labkit.rig.virtual import VirtualRig


def test_a_step_is_the_plan_applied_tick_for_tick_and_the_same_on_every_run():
    step = ex.step(6.0, 0.3, pre=0.05)
    data = run_offline(step)
    plan = step.plan(1000)
    assert len(data) == plan.rows == 301 and data.sample_time == pytest.approx(1e-3)
    np.testing.assert_array_equal(data.u, plan.targets())          # 0 V, then 6 V at 50 ms
    np.testing.assert_allclose(data.t, np.arange(301) * 1e-3)
    assert data.y[0] == pytest.approx(0.0, abs=3.0) and data.y[-1] > 150  # from rest, turning
    again = run_offline(step)
    np.testing.assert_array_equal(again.y, data.y)                 # to the bit
    other = run_offline(step, board=VirtualRig(seed=1))            # other noise, same input
    np.testing.assert_array_equal(other.u, data.u)
    assert not np.array_equal(other.y, data.y)
    assert np.max(np.abs(other.y - data.y)) < 10                   # a few ADC steps of noise


def test_the_header_is_a_rigs_with_the_offline_port():
    data = run_offline(ex.relay(duration=0.2))
    assert data.rig["port"] == OFFLINE_PORT == "offline" and data.rig["baud"] is None
    assert data.rig["experiment"] == ex.relay(duration=0.2).settings
    assert data.rig["relay"] == {"amplitude": 3.0, "hysteresis": 3.0, "bias": 6.0,
                                 "reference": 200.0}
    assert data.rig["board"]["motor"] == "lab_pmdc_12v" and data.rig["board"]["seed"] == 0
    assert data.meta == {"lost_frames": 0, "lost_rows": []}
    assert "run offline by labkit.rig.offline.run_offline" in data.source
    assert set(np.unique(data.u)) == {3.0, 9.0} and np.all(data.r == 200.0)


def test_the_closed_loop_runs_the_boards_pid_on_a_noise_free_tachometer():
    """With no ADC noise the loop settles on the reference but for a quantisation step."""
    quiet = VirtualRig(tachometer=Tachometer(bidirectional=True, noise_rms=0.0))
    pid = PID(0.05, 2.0, Ts=1e-3, u_min=0.0, u_max=12.0)
    data = run_offline(ex.closed_loop(pid, 200.0, 0.5, pre=0.05), board=quiet)
    assert np.all(data.r[data.t < 0.05 - 1e-9] == 0.0) and np.all(data.r[data.t >= 0.05] == 200)
    assert np.all((data.u >= 0.0) & (data.u <= 12.0))
    late = data.window(0.4, 0.5)
    assert np.max(np.abs(late.y - 200.0)) <= 2 * quiet.tachometer.resolution


def test_the_file_and_the_live_hook_get_every_row(tmp_path):
    rows, finished = [], []

    class Live:
        def __call__(self, t, u, y, r):
            rows.append((t, u, y, r))

        def finish(self):
            finished.append(True)

    path = tmp_path / "prbs.csv"
    data = run_offline(ex.prbs(2.0, 0.2, hold=0.01, offset=6.0), path=path, live=Live())
    assert finished == [True] and len(rows) == len(data) == 201
    np.testing.assert_array_equal(np.array(rows)[:, 1], data.u)
    on_disk = load(path)
    np.testing.assert_allclose(on_disk.y, data.y, rtol=1e-9)
    assert on_disk.rig["port"] == "offline" and on_disk.meta["lost_frames"] == 0


def test_an_interrupted_run_leaves_a_file_of_whole_rows(tmp_path):
    """Ctrl-C in the middle (raised from the live hook at row 120): the file holds the rows
    before it, and loads."""
    def live(t, u, y, r):
        if round(t * 1000) == 120:
            raise KeyboardInterrupt

    path = tmp_path / "cut.csv"
    with pytest.raises(KeyboardInterrupt):
        run_offline(ex.step(duration=0.5), path=path, live=live)
    cut = load(path)
    assert len(cut) == 121 and cut.t[-1] == pytest.approx(0.12)


def test_an_older_board_or_a_setting_the_board_refuses_is_a_rig_error():
    with pytest.raises(RigError, match=r"prbs_test needs protocol 1\.3; the virtual board was "
                                       r"made to speak 1\.2"):
        run_offline(ex.prbs(duration=0.1), board=VirtualRig(minor=2))
    # The builders check their settings; one made by hand with a negative amplitude reaches
    # the board, which refuses it as the firmware does.
    settings = {**ex.relay(duration=0.1).settings, "amplitude": -1.0}
    forged = ex.Experiment("relay", settings, "a relay of −1 V")
    with pytest.raises(RigError, match=r"the virtual board refused SetRelay \(status 1\): "
                                       r"SetRelay\(.*amplitude=-1\.0"):
        run_offline(forged)
