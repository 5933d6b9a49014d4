"""Firmware-in-the-loop: the C++ core (firmware/core), compiled for the host with a
first-order plant (firmware/host/board_main.cpp), behind a pty, against the same host
(labkit.rig) tests as the VirtualRig, and with the board's fault injection (corrupted
bytes, an unplugged cable). Real time, so about 10 s in all; the 60 s soak is
tests/system/test_rig_soak.py."""

import math
import os
import shutil
import time

import control as ct
import numpy as np
import pytest

import labkit
import labkit.controllers
from labkit.data import load
from labkit.errors import RigError
from labkit.rig import connect
from labkit.rig import protocol as p
from labkit.rig.firmware import FirmwareRig, build
from labkit.tuning import relay_from_data, relay_test

pytestmark = pytest.mark.skipif(
    shutil.which("g++") is None or shutil.which("make") is None,
    reason="firmware-in-the-loop needs g++ and make to build firmware/host/board_main.cpp")

K, TAU = 33.0, 0.02  # the plant in board_main.cpp
TS = 1e-3
A = math.exp(-TS / TAU)
PLANT = ct.tf([K * (1 - A)], [1.0, -A], TS)  # exactly what board_main.cpp steps, per tick


@pytest.fixture(scope="module")
def executable():
    return build()


@pytest.fixture
def rig(executable):
    with FirmwareRig(executable) as board, connect(board.port) as rig:
        yield rig
    assert board.returncode == 0  # SIGTERM is a clean exit


def test_handshake_info_from_the_cpp_core(rig):
    assert (rig.info.major, rig.info.minor) == (p.PROTOCOL_MAJOR, p.PROTOCOL_MINOR) == (1, 5)
    assert rig.info.tick_hz == 1000
    assert rig.info.name == "labkit-fw-host" and rig.info.sensor == 0


def test_the_boards_pseudo_random_levels_are_the_hosts_bit_for_bit(rig):
    """The PRBS of a plan is drawn on the board (C++ xorshift32); the host computes the same
    levels (labkit.rig.plan) and checks every recorded sample against them."""
    from labkit.rig.plan import Plan, prbs_state

    data = rig.prbs_test(2.0, 0.5, offset=0.25, hold=0.01, seed=7, levels=2, decimation=2)
    plan = Plan(p.MODE_OPEN_LOOP, Plan.ticks_for(0.5, 1000, 2), 2, prbs_hold=10,
                prbs_seed=prbs_state(7), prbs_level=2.0, prbs_offset=0.25)
    np.testing.assert_array_equal(data.u, plan.targets()[::2].astype(float))
    assert set(np.unique(data.u)) == {-1.75, 2.25}
    assert data.sample_time == pytest.approx(2e-3) and len(data) == 251


def test_the_boards_multi_level_random_plan_is_the_hosts_bit_for_bit(rig):
    """Protocol 1.3: seven levels from 0 to 12 V, drawn in the C++ core's float32."""
    from labkit.rig.plan import Plan, prbs_state

    data = rig.prbs_test(6.0, 1.0, offset=6.0, hold=0.01, seed=11, levels=7)
    plan = Plan(p.MODE_OPEN_LOOP, Plan.ticks_for(1.0, 1000, 1), 1, prbs_hold=10,
                prbs_seed=prbs_state(11), prbs_level=6.0, prbs_offset=6.0, prbs_steps=7)
    np.testing.assert_array_equal(data.u, plan.targets().astype(float))
    assert set(np.unique(data.u)) == {0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0}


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
    rig.set_mode(p.MODE_OPEN_LOOP)
    rig.set_voltage(6.0)
    with rig.streaming(decimation=10):
        time.sleep(0.1)
        assert rig.flags & p.FLAG_WATCHDOG == 0
        rig.keepalive(False)
        deadline = time.monotonic() + 2.0  # the board trips at 200 ms; the host may lag
        while not rig.flags & p.FLAG_WATCHDOG and time.monotonic() < deadline:
            time.sleep(0.005)
        assert rig.flags & p.FLAG_WATCHDOG
    rig.keepalive(True)  # a STREAM off had no ACK to wait for while silent: feed it again
    with rig.streaming(decimation=10) as frames:
        late = list(frames.take(5))
    assert all(f.flags & p.FLAG_WATCHDOG and f.flags & p.FLAG_STOPPED and f.u == 0.0
               for f in late)
    with pytest.raises(RigError, match="watchdog"):
        rig.set_voltage(3.0)
    rig.clear_watchdog()
    rig.set_mode(p.MODE_OPEN_LOOP)
    rig.set_voltage(3.0)
    time.sleep(0.05)
    with rig.streaming() as frames:
        again = list(frames.take(5))
    assert all(f.flags & p.FLAG_WATCHDOG == 0 and f.u == 3.0 for f in again)


def test_closed_loop_test_tracks_reference(rig):
    pid = labkit.controllers.PID(0.05, 2.0, Ts=1e-3, u_min=-12, u_max=12)
    data = rig.closed_loop_test(pid, 150.0, 0.6, pre=0.05)
    late = data.window(0.45, 0.61)
    assert np.all(late.r == 150.0)
    assert abs(late.y.mean() - 150.0) < 1.0
    assert np.all(np.abs(data.u) <= 12)


def first_order_law(k: float, tau: float):
    """A two-state StateFeedbackLaw for the host board's first-order motor (K rad/s/V, τ s):
    state 1 is the speed (ZOH model, observer pole at −300 rad/s), state 0 is unused; the
    speed feedback and the integrator put the loop's poles at −60 ± 45j rad/s."""
    from labkit.analysis.state_space import observer_gain, place_poles
    from labkit.controllers import StateFeedbackLaw

    ts = 1e-3
    plant = ct.c2d(ct.ss(-1.0 / tau, k / tau, 1.0, 0.0), ts, "zoh")
    design = place_poles(plant, np.exp(np.array([-60 + 45j, -60 - 45j]) * ts), integral=True)
    gain = observer_gain(plant, [math.exp(-300.0 * ts)])
    return StateFeedbackLaw([[0.0, 0.0], [0.0, float(plant.A[0, 0])]], [0.0, float(plant.B[0, 0])],
                            [0.0, 1.0], [0.0, float(design.K[0])], design.ki,
                            [0.0, float(gain[0])], ts, u_min=-12.0, u_max=12.0)


def test_state_feedback_test_on_the_cpp_core_tracks_the_reference(rig):
    """The C++ core's StateFeedback<float> (protocol 1.5) runs the law the host downloads
    and tracks the reference on the host board's first-order motor (K = 33, τ = 20 ms)."""
    data = rig.state_feedback_test(first_order_law(33.0, 0.02), 150.0, 0.6, pre=0.05)
    assert rig.info.minor == p.STATE_FEEDBACK_MINOR
    late = data.window(0.45, 0.61)
    assert np.all(late.r == 150.0) and np.all(np.abs(data.u) <= 12)
    assert abs(late.y.mean() - 150.0) < 1.0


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


def test_relay_test_on_the_cpp_core_matches_the_same_relay_on_its_plant(rig):
    """A first-order lag has no phase crossover: a relay without hysteresis only chatters
    every other tick. That is the sampled plant's Nyquist point — G(z = −1) =
    −K(1 − a)/(1 + a), phase −180° only there, so "Tu" = 2 ticks — where the square wave is
    a pure sampled sinusoid of amplitude K(1 − a)d/(1 + a); no describing-function cycle,
    and relay_from_data says so. Hysteresis ε makes a real limit cycle,
    set by how long the output takes to cross the ±ε band. The board's relay (float) and
    ``relay_test`` on the exact per-tick plant (float64) then switch on the same ticks:
    the same Tu to the tick and Ku to rounding."""
    # From rest, like relay_test's simulation: the cycle's phase against the ticks (so its
    # exact peaks) depends on where it starts.
    data = rig.relay_test(1.0, 99.0, 0.4, hysteresis=5.0, bias=3.0)
    board = relay_from_data(data)
    assert board.oscillating and board.converged, board.message
    sim = relay_test(PLANT, amplitude=1.0, hysteresis=5.0, bias=3.0, setpoint=99.0, t_end=0.4)
    model = relay_from_data((sim.t, sim.y, sim.u), hysteresis=5.0)
    assert board.Tu == pytest.approx(model.Tu, abs=1e-9)
    assert board.Ku == pytest.approx(model.Ku, rel=1e-4)
    assert board.Tu > 10 * TS  # a real cycle, many ticks long

    chatter = rig.relay_test(1.0, 99.0, 0.2, hysteresis=0.0, bias=3.0)
    nyquist = relay_from_data(chatter)
    assert not nyquist.oscillating and nyquist.period == pytest.approx(2 * TS)
    assert nyquist.amplitude == pytest.approx(K * (1 - A) * 1.0 / (1 + A), rel=1e-3)


def test_one_percent_corruption_every_bad_frame_rejected_none_accepted(executable):
    """The board corrupts 1 % of the bytes it sends (seeded): every damaged frame must be
    rejected and counted, and every accepted one must be a true sample."""
    with connect("firmware", corrupt=0.01, seed=1, executable=executable) as rig:
        rig.set_mode(p.MODE_OPEN_LOOP)
        rig.set_voltage(6.0)
        with rig.streaming() as frames:
            got = list(frames.take(3000, timeout=5.0))
        lost, rejected = frames.lost, frames.rejected
    times = np.array([f.time_us for f in got], dtype=np.int64)
    y = np.array([f.y for f in got])
    steps = np.diff(times)
    # Plausible, each one: board time strictly increasing on the 1 ms grid, the input we
    # set, no flags, and the output of a first-order step response: finite, within
    # [0, K·6 V] and never falling.
    assert np.all(steps > 0) and np.all(steps % 1000 == 0)
    assert all(f.u == 6.0 and f.flags == 0 for f in got)
    assert np.all(np.isfinite(y)) and y.min() >= 0 and y.max() <= K * 6.0 * (1 + 1e-6)
    assert np.all(np.diff(y) >= 0)
    # Every damaged frame is counted: each is both rejected and a missing seq (a damaged
    # delimiter merges two frames into one rejected block; a byte turned into 0x00
    # splits one into two).
    missing_samples = int(steps.sum() // 1000) + 1 - len(got)
    assert rejected > 200 and missing_samples > 200
    assert missing_samples <= lost
    assert abs(rejected - lost) <= 0.1 * lost + 5, (rejected, lost)
    # And the stream resyncs at once: never more than a few samples in a row missing.
    assert steps.max() <= 10_000


def test_the_port_vanishes_mid_recording(executable, tmp_path):
    path = tmp_path / "cut.csv"
    with connect("firmware", unplug_after=1.0, executable=executable) as rig:
        board = rig.board
        with pytest.raises(RigError, match=r"unplugged.*cut short after \d+ of 5001"):
            rig.step_test(6.0, 5.0, path=path)
    assert board.returncode == 0
    data = load(path)
    assert 100 < len(data) < 1001
    assert data.sample_time == pytest.approx(1e-3)
    assert np.all(data.u[data.t > 0.2] == 6.0)


def test_bad_fault_options_are_refused():
    with pytest.raises(ValueError, match="corrupt must be a probability"):
        FirmwareRig(corrupt=1.5)
    with pytest.raises(ValueError, match="seed must be an integer"):
        FirmwareRig(seed=-1)
    with pytest.raises(ValueError, match="unplug_after must be >= 0"):
        FirmwareRig(unplug_after=-2.0)
