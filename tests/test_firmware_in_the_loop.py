"""Firmware-in-the-loop: the C++ core (firmware/core), compiled for the host with a
first-order plant (firmware/host/board_main.cpp), behind a pty, against the same host
(labkit.rig) tests as the VirtualRig. Real time, so about 8 s in all."""

import os
import queue
import shutil
import time

import numpy as np
import pytest

import labkit
from labkit.rig import RigError, connect
from labkit.rig import protocol as p
from labkit.rig.firmware import FirmwareRig, build

pytestmark = pytest.mark.skipif(
    shutil.which("g++") is None or shutil.which("make") is None,
    reason="firmware-in-the-loop needs g++ and make to build firmware/host/board_main.cpp")

K, TAU = 33.0, 0.02  # the plant in board_main.cpp


@pytest.fixture(scope="module")
def executable():
    return build()


@pytest.fixture
def rig(executable):
    with FirmwareRig(executable) as board, connect(board.port) as rig:
        yield rig
    assert board.returncode == 0  # SIGTERM is a clean exit


def test_handshake_info_from_the_cpp_core(rig):
    assert (rig.info.major, rig.info.minor) == (1, 0) and rig.info.tick_hz == 1000
    assert rig.info.name == "labkit-fw-host" and rig.info.sensor == 0


def test_stream_one_khz_for_2_s_loses_nothing(rig):
    rig._samples = queue.Queue()
    rig.stream(True)
    t0 = time.monotonic()
    frames = list(rig.samples(2000))
    elapsed = time.monotonic() - t0
    assert rig.lost == 0 and rig.rejected == 0
    assert np.all(np.diff([f.time_us for f in frames]) == 1000)
    assert 1.8 < elapsed < 2.3, f"{len(frames) / elapsed:.0f} frames/s"


def test_step_test_rises_toward_k_u(rig):
    data = rig.step_test(6.0, 0.4, pre=0.1)
    assert len(data) == 401 and data.sample_time == pytest.approx(1e-3)
    before, after = data.window(0, 0.09), data.window(0.3, 0.41)
    assert np.all(before.u == 0) and np.all(before.y == 0) and np.all(after.u == 6.0)
    assert np.all(np.diff(data.window(0.1, 0.41).y) >= 0)
    assert after.y.mean() == pytest.approx(K * 6.0, rel=0.01)
    # one time constant after the step the first-order plant is at 63 %
    k0 = int(np.argmax(data.u > 0))
    assert data.y[k0 + int(TAU * 1000) + 1] == pytest.approx(0.632 * K * 6.0, rel=0.05)


def test_watchdog_latches_when_the_host_goes_silent(rig):
    rig._samples = queue.Queue()
    rig.set_mode(p.MODE_OPEN_LOOP)
    rig.set_voltage(6.0)
    rig.stream(True, decimation=10)
    time.sleep(0.1)
    assert rig.flags & p.FLAG_WATCHDOG == 0
    rig.keepalive(False)
    time.sleep(0.3)
    assert rig.flags & p.FLAG_WATCHDOG
    rig._samples = queue.Queue()
    late = list(rig.samples(5))
    assert all(f.flags & p.FLAG_WATCHDOG and f.flags & p.FLAG_STOPPED and f.u == 0.0
               for f in late)
    rig.keepalive(True)
    with pytest.raises(RigError, match="watchdog"):
        rig.set_voltage(3.0)
    rig.clear_watchdog()
    rig.set_mode(p.MODE_OPEN_LOOP)
    rig.set_voltage(3.0)
    time.sleep(0.05)
    rig._samples = queue.Queue()
    again = list(rig.samples(5))
    assert all(f.flags & p.FLAG_WATCHDOG == 0 and f.u == 3.0 for f in again)


def test_closed_loop_test_tracks_reference(rig):
    pid = labkit.PID(0.05, 2.0, Ts=1e-3, u_min=-12, u_max=12)
    data = rig.closed_loop_test(pid, 150.0, 0.6, pre=0.05)
    late = data.window(0.45, 0.61)
    assert np.all(late.r == 150.0)
    assert abs(late.y.mean() - 150.0) < 1.0
    assert np.all(np.abs(data.u) <= 12)


def test_connect_firmware_and_clean_exit_when_the_pty_closes(executable):
    with connect("firmware") as rig:
        assert rig.info.name == "labkit-fw-host"
        board = rig.board
    assert not board.running
    # Closing the pty (the host side) alone also ends the board cleanly (EIO).
    board = FirmwareRig(executable).start()
    proc = board.process
    time.sleep(0.05)
    os.close(board._slave)
    board._slave = None
    assert proc.wait(timeout=2.0) == 0
    board.stop()
