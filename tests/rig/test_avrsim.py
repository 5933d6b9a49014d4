"""AVR-in-the-loop: the Arduino sketch itself (firmware/sketch/labkit_rig, the Uno build by
``make -C firmware sketch-uno``) in a simulated ATmega328P at 16 MHz (simavr,
firmware/sim/avr_board.c) behind a pty, paced to the wall clock, with a first-order motor
on its PWM pins 6/5 and the tachometer on A0; the host (labkit.rig.Rig) talks to it as to
a real board. Real time, about 10 s in all.

The measurement is what the sketch computes from its 10-bit ADC (5 V / 1023 × 100 rad/s/V,
about 0.49 rad/s a count), and the motor sees the duty of Arduino's fast PWM, high for
pwm + 1 of 256 counts with pwm = round(|u| / 12 V × 255): so K·u is checked through that
duty and to within one ADC count."""

import math
import os

import numpy as np
import pytest

import labkit
import labkit.controllers
from labkit.errors import RigError
from labkit.rig import Rig, connect
from labkit.rig import protocol as p
from labkit.rig.avrsim import AvrSimRig, build, missing_tools

pytestmark = pytest.mark.skipif(
    bool(missing_tools()), reason="AVR-in-the-loop: " + "; ".join(missing_tools()))

K, TAU = 33.0, 0.02          # the motor in avr_board.c (as in board_main.cpp)
SUPPLY_V = 12.0              # the sketch's SUPPLY_V
RAD_S_PER_COUNT = 5.0 / 1023.0 * 100.0  # the sketch's ADC_V_PER_COUNT × TACH_RAD_S_PER_V


def motor_volts(u: float) -> float:
    """The H-bridge output for a commanded u ≥ 0, V: the sketch's PWM value, as Arduino's
    Timer0 fast PWM turns it into a duty (analogWrite 255 is a steady high)."""
    pwm = int(min(abs(u) / SUPPLY_V, 1.0) * 255.0 + 0.5)
    duty = 0.0 if pwm == 0 else 1.0 if pwm == 255 else (pwm + 1) / 256
    return SUPPLY_V * duty


@pytest.fixture(scope="module")
def executables():
    return build()


@pytest.fixture
def board_and_rig(executables):
    with AvrSimRig(*executables) as board, Rig(board.port, board=board) as rig:
        yield board, rig
    assert board.returncode == 0, board.log  # SIGTERM is a clean exit


@pytest.fixture
def rig(board_and_rig):
    return board_and_rig[1]


def test_handshake_info_from_the_real_sketch(rig):
    assert (rig.info.major, rig.info.minor) == (p.PROTOCOL_MAJOR, p.PROTOCOL_MINOR) == (1, 5)
    assert rig.info.tick_hz == 1000
    assert rig.info.name == "labkit-uno" and rig.info.sensor == 0


def test_connect_avr_sim_starts_and_stops_the_simulated_uno(executables):
    with connect("avr-sim") as rig:
        assert rig.info.name == "labkit-uno"
        board = rig.board
    assert board.returncode == 0, board.log


def test_two_seconds_at_1khz_every_frame_on_the_1ms_grid(board_and_rig):
    board, rig = board_and_rig
    rig.set_mode(p.MODE_OPEN_LOOP)
    rig.set_voltage(3.0)
    with rig.streaming(decimation=1) as frames:
        got = list(frames.take(2000, timeout=5.0))
        lost, rejected = frames.lost, frames.rejected
    times = np.array([f.time_us for f in got], dtype=np.int64)
    # Every board frame arrived, by seq (the PONGs to the keep-alive PINGs take seqs between
    # SAMPLEs), none corrupt, and no SAMPLE was dropped on the board (nor a tick skipped):
    assert (lost, rejected) == (0, 0)
    # Board time comes from micros() (4 µs steps) taken as the Timer1 tick interrupt enters:
    # each step is 1000 µs to the tick's entry latency, and the whole run exactly 1 ms a tick.
    steps = np.diff(times)
    assert np.all(np.abs(steps - 1000) <= 12), np.unique(steps)
    assert abs((times[-1] - times[0]) - 1000 * (len(got) - 1)) <= 12
    assert all(f.u == 3.0 and f.flags == 0 for f in got)
    rig.close()
    board.stop()
    s = board.stats
    # The interrupt controller's view: Timer1 ticks at 1 kHz; a real ATmega328P's 2-byte
    # receive buffer would never have overrun (the receive interrupt is never masked long).
    assert s["tick_hz"] == pytest.approx(1000.0, abs=1.0)
    assert 990 <= s["tick_min_us"] and s["tick_max_us"] <= 1010, s
    assert s["rx_overruns_on_real_uart"] == 0 and s["tx_overflowed"] == 0, s


def test_step_test_rises_toward_k_u_through_the_pwm_duty(rig):
    data = rig.step_test(6.0, 0.4, pre=0.1)
    assert len(data) == 401 and data.sample_time == pytest.approx(1e-3)
    assert np.all(np.isfinite(data.y))  # no row lost on the link (NaN)
    before, after = data.window(0, 0.09), data.window(0.3, 0.41)
    assert np.all(before.u == 0) and np.all(before.y == 0) and np.all(after.u == 6.0)
    assert np.all(np.diff(data.window(0.1, 0.41).y) >= 0)
    final = K * motor_volts(6.0)  # 199.5 rad/s: 6.05 V on the motor, not 6 V
    assert abs(after.y.mean() - final) <= RAD_S_PER_COUNT
    # One time constant after the step the first-order motor is at 63 % (±1 tick, ±1 count).
    k0 = int(np.argmax(data.u > 0))
    at_tau = data.y[k0 + int(TAU * 1000) - 1: k0 + int(TAU * 1000) + 3]
    assert at_tau.min() - RAD_S_PER_COUNT <= (1 - math.exp(-1)) * final <= \
        at_tau.max() + RAD_S_PER_COUNT


def test_the_sine_sweep_is_drawn_bit_for_bit_by_the_atmega(rig):
    """The host checks every SAMPLE's u against the plan's float32 targets exactly, so a
    sweep the AVR's soft-float arithmetic drew differently would fail the recording."""
    from labkit.rig import experiments as ex

    e = ex.sine_sweep(2.0, 200.0, 0.5, amplitude=3.0, offset=6.0, pre=0.05)
    data = rig.run(e)
    assert len(data) == 501
    np.testing.assert_array_equal(data.u.astype(np.float32), e.plan(1000).targets())


def test_on_board_pid_tracks_the_reference(rig):
    pid = labkit.controllers.PID(0.05, 2.0, Ts=1e-3, u_min=-12, u_max=12)
    data = rig.closed_loop_test(pid, 150.0, 0.6, pre=0.05)
    assert np.all(np.isfinite(data.y))  # no row lost on the link (NaN)
    late = data.window(0.45, 0.61)
    assert np.all(late.r == 150.0)
    # PWM steps of 12/255 V move the speed by 1.6 rad/s: the integrator dithers across them.
    assert abs(late.y.mean() - 150.0) < 1.0
    assert np.all(np.abs(data.u) <= 12)


def test_on_board_state_feedback_tracks_the_reference(rig):
    """Protocol 1.5 on the AVR: the sketch's StateFeedback<float> (soft float) runs the law
    the host downloads, an observer on the first-order motor's ZOH model with an integrator,
    within its 1 ms tick."""
    import control as ct

    from labkit.analysis.state_space import observer_gain, place_poles
    from labkit.controllers import StateFeedbackLaw

    plant = ct.c2d(ct.ss(-1.0 / TAU, K / TAU, 1.0, 0.0), 1e-3, "zoh")
    design = place_poles(plant, np.exp(np.array([-60 + 45j, -60 - 45j]) * 1e-3), integral=True)
    gain = observer_gain(plant, [math.exp(-0.3)])
    law = StateFeedbackLaw([[0.0, 0.0], [0.0, float(plant.A[0, 0])]],
                           [0.0, float(plant.B[0, 0])], [0.0, 1.0], [0.0, float(design.K[0])],
                           design.ki, [0.0, float(gain[0])], 1e-3, u_min=-12.0, u_max=12.0)
    data = rig.state_feedback_test(law, 150.0, 0.6, pre=0.05)
    assert np.all(np.isfinite(data.y))  # no row lost on the link (NaN)
    late = data.window(0.45, 0.61)
    assert np.all(late.r == 150.0)
    assert abs(late.y.mean() - 150.0) < 1.0
    assert np.all(np.abs(data.u) <= 12)


def test_watchdog_stops_the_motor_within_250_ms_of_board_time(rig):
    rig.set_mode(p.MODE_OPEN_LOOP)
    rig.set_voltage(6.0)
    with rig.streaming(decimation=1) as frames:
        list(frames.take(50))
        rig.keepalive(False)
        # The last host frame: its ACK's seq falls between two SAMPLEs, so the board
        # received it between the ticks stamped just before and after.
        last = rig.command(p.SetVoltage(volts=6.0))
        window = list(frames.take(300, timeout=3.0))
    rig.keepalive(True)
    before = [f for f in window if (last.seq - f.seq) % 0x10000 < 0x8000 and f.seq != last.seq]
    t_last = before[-1].time_us if before else window[0].time_us - 1000
    tripped = [f for f in window if f.flags & p.FLAG_WATCHDOG]
    assert tripped, "the watchdog never latched"
    first = tripped[0]
    assert 200_000 <= (first.time_us - t_last) <= 250_000, first.time_us - t_last
    assert all(f.u == 0.0 and f.flags & p.FLAG_STOPPED for f in tripped)
    assert all(f.u == 6.0 for f in window if f.time_us < first.time_us and f.seq > last.seq)
    with pytest.raises(RigError, match="watchdog"):
        rig.set_voltage(3.0)
    rig.clear_watchdog()
    rig.set_mode(p.MODE_OPEN_LOOP)
    rig.set_voltage(3.0)


def test_clean_exit_when_the_host_closes_the_pty(executables):
    board = AvrSimRig(*executables).start()
    proc = board.process
    os.close(board._slave)
    board._slave = None
    assert proc.wait(timeout=5.0) == 0
    board.stop()
    assert board.stats["sim_s"] >= 0
