"""The host (labkit.rig) against the VirtualRig, through the real pyserial/pty path.

The 5 s stream test stands in for the 60 s soak, which is a benchmark, not a unit test.
"""

import queue
import time

import numpy as np
import pytest

import labkit
from labkit.data import load
from labkit.rig import RigError, VirtualRig, connect
from labkit.rig import protocol as p


def test_handshake_and_info():
    with connect("virtual", speed=5) as rig:
        assert rig.info.major == 1 and rig.info.tick_hz == 1000
        assert rig.info.name == "labkit-virtual"


def test_stream_one_khz_for_5_s_loses_nothing():
    with connect("virtual", speed=1) as rig:
        rig._samples = queue.Queue()
        rig.stream(True)
        t0 = time.monotonic()
        frames = list(rig.samples(5000))
        elapsed = time.monotonic() - t0
        assert rig.lost == 0 and rig.rejected == 0
        times = np.array([f.time_us for f in frames])
        assert np.all(np.diff(times) == 1000)
        assert 4.5 < elapsed < 5.6, f"{len(frames) / elapsed:.0f} frames/s"


def test_corruption_is_rejected_and_counted_stream_continues():
    with connect("virtual", speed=4, corrupt=0.01, seed=3) as rig:
        rig._samples = queue.Queue()
        rig.stream(True)
        frames = list(rig.samples(4000))
        assert rig.rejected > 100
        assert rig.lost >= rig.rejected * 0.9  # a rejected frame is a missing seq
        assert all(abs(f.u) <= 12 and f.flags < 8 for f in frames)
        assert frames[-1].time_us > frames[0].time_us


def test_watchdog_fires_and_latches_when_host_goes_silent():
    with connect("virtual", speed=1) as rig:
        board = rig.board
        rig.set_mode(p.MODE_OPEN_LOOP)
        rig.set_voltage(6.0)
        time.sleep(0.3)
        assert board.applied == 6.0 and not board.watchdog_latched
        rig.keepalive(False)
        time.sleep(0.45)
        assert board.watchdog_latched and board.applied == 0.0
        latency = board.watchdog_tripped_at - board.last_command_at
        assert 0.2 <= latency < 0.25
        rig.keepalive(True)
        with pytest.raises(RigError, match="watchdog"):
            rig.set_voltage(3.0)
        with pytest.raises(RigError, match="watchdog"):
            rig.set_mode(p.MODE_OPEN_LOOP)
        rig.clear_watchdog()
        rig.set_mode(p.MODE_OPEN_LOOP)
        rig.set_voltage(3.0)
        time.sleep(0.05)
        assert board.applied == 3.0 and not board.watchdog_latched


def test_unplug_mid_recording_keeps_partial_file(tmp_path):
    path = tmp_path / "cut.csv"
    with connect("virtual", speed=2, unplug_after=0.5) as rig:
        with pytest.raises(RigError, match="unplugged"):
            rig.step_test(6.0, 10.0, path=path)
    data = load(path)
    assert 200 < len(data) < 2000
    assert data.sample_time == pytest.approx(1e-3)


def test_version_mismatch_names_the_firmware():
    with pytest.raises(RigError, match=r"protocol 2\.0.*firmware/"):
        connect("virtual", major=2, timeout=1.0)


def test_exit_always_stops_the_motor():
    with pytest.raises(RuntimeError, match="boom"):
        with connect("virtual", speed=2) as rig:
            board = rig.board
            board.stop = lambda: None  # keep the board alive to look at it afterwards
            rig.set_mode(p.MODE_OPEN_LOOP)
            rig.set_voltage(8.0)
            time.sleep(0.05)
            assert board.applied == 8.0
            raise RuntimeError("boom")
    time.sleep(0.01)
    assert board.mode == p.MODE_OFF and board.voltage == 0.0
    VirtualRig.stop(board)


def test_step_test_rises_after_the_step(tmp_path):
    path = tmp_path / "step.csv"
    with connect("virtual", speed=5) as rig:
        data = rig.step_test(6.0, 0.4, path=path, pre=0.1)
    assert len(data) == 401 and data.sample_time == pytest.approx(1e-3)
    before, after = data.window(0, 0.09), data.window(0.3, 0.41)
    assert np.all(before.u == 0) and np.all(after.u == 6.0)
    assert abs(before.y.mean()) < 5 and after.y.mean() > 150
    assert len(load(path)) == len(data)


def test_closed_loop_test_tracks_reference():
    pid = labkit.PID(0.05, 2.0, u_min=-12, u_max=12)
    with connect("virtual", speed=5) as rig:
        data = rig.closed_loop_test(pid, 200.0, 0.6, pre=0.05)
    late = data.window(0.45, 0.61)
    assert np.all(late.r == 200.0)
    assert abs(late.y.mean() - 200) < 10


def test_prbs_and_auto_without_board(monkeypatch):
    with connect("virtual", speed=5) as rig:
        data = rig.prbs_test(6.0, 0.3, hold=0.02, seed=1)
    assert set(np.unique(data.u)) <= {-6.0, 6.0} and len(np.unique(data.u)) == 2
    from serial.tools import list_ports
    monkeypatch.setattr(list_ports, "comports", lambda: [])
    with pytest.raises(RigError, match=r"Arduino \(VID 2341\).*CH340.*FTDI"):
        connect("auto")


def test_a_live_callback_sees_every_sample_and_is_finished(tmp_path):
    """The ``live=`` hook of every experiment: called per row, then ``finish()``."""
    from labkit.rig import connect

    class Recorder:
        def __init__(self):
            self.rows, self.finished = [], False

        def __call__(self, t, u, y, r):
            self.rows.append((t, u, y, r))

        def finish(self):
            self.finished = True

    rec = Recorder()
    with connect("virtual", speed=5.0) as rig:
        data = rig.step_test(3.0, 0.3, live=rec)
    assert rec.finished
    assert len(rec.rows) == len(data)
    np.testing.assert_allclose(np.array(rec.rows)[:, 2], data.y)
