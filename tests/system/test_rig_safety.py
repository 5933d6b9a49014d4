"""The motor-off guarantee and the recording's honesty, tried as a careless user would.

Every exit path of an experiment — two Ctrl-C a few ms apart, an exception in the live
plot, a full disk, the interpreter's exit with a Rig left open, a process killed outright
— must leave the board at 0 V within 250 ms. Each scenario runs in a student's process
(``tests/rig_exit_paths.py``) against a board this test owns and watches: the virtual
board's and the host-built firmware's logs of every change of the applied voltage, on the
same monotonic clock the student's process stamps its events with.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import labkit
import labkit.controllers
from conftest import busy_processes, eventually
from labkit.data import load
from labkit.errors import DatasetError, RigError
from labkit.rig import connect
from labkit.rig import protocol as p
from labkit.rig.firmware import FirmwareRig, build
from labkit.rig.virtual import VirtualRig
from labkit.tuning import reaction_curve

SCRIPT = Path(__file__).resolve().parents[1] / "rig_exit_paths.py"
MOTOR_OFF_WITHIN = 0.25  # s: the promise (watchdog 200 ms + one keep-alive period)


@pytest.fixture(params=["virtual", "firmware"])
def board(request):
    if request.param == "virtual":
        b = VirtualRig().start()
    else:
        try:
            build()
        except RuntimeError as exc:
            pytest.skip(f"cannot build the host firmware: {exc}")
        b = FirmwareRig(log_output=True).start()
    yield b
    b.stop()


def run_student(scenario: str, port: str, folder: Path, *, kill_when_running=False,
                with_its_children=False):
    """Run one scenario; returns (result dict or None, the time it was killed or None).
    ``with_its_children``: the kill takes the student's whole process group (its rig's
    keep-alive too), as the OOM killer or a frozen laptop might."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, str(SCRIPT), scenario, port, str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=with_its_children)
    killed_at = None
    if kill_when_running:
        line = proc.stdout.readline()
        assert line.strip() == "RUNNING", proc.stderr.read()
        killed_at = time.monotonic()
        if with_its_children:
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            proc.kill()
    out, err = proc.communicate(timeout=120)
    lines = [json.loads(x) for x in out.splitlines() if x.startswith("{")]
    if not kill_when_running and scenario not in ("exit", "os-exit"):
        assert proc.returncode == 0, err
    return (lines[-1] if lines else None), killed_at, err


def assert_motor_off_soon_after(log, event: float, *, quiet_for: float = 0.5) -> float:
    """The board applied 6 V just before ``event`` and 0 V within MOTOR_OFF_WITHIN s after,
    and nothing else for ``quiet_for`` s. Returns the delay (s)."""
    before = [u for t, u in log if t <= event]
    assert before and before[-1] == 6.0, f"the motor was not at 6 V at the event: {log[-5:]}"
    after = [(t, u) for t, u in log if t > event]
    assert after, "the board never stopped the motor"
    t_off, u_off = after[0]
    assert u_off == 0.0, after[:3]
    delay = t_off - event
    assert delay <= MOTOR_OFF_WITHIN, f"0 V only {delay * 1e3:.0f} ms after the event"
    later = [(t, u) for t, u in after[1:] if t < t_off + quiet_for]
    assert not later, f"the motor came back on: {later[:3]}"
    print(f"0 V {delay * 1e3:.1f} ms after the event")  # shown with pytest -s
    return delay


def _at_6_volts(rig):
    """The rig's motor on at 6 V in open loop; returns its (virtual) board."""
    rig.set_mode(p.MODE_OPEN_LOOP)
    rig.set_voltage(6.0)
    assert eventually(lambda: rig.board.applied == 6.0)
    return rig.board


def wait_for_log(board, since: float, seconds: float = 0.6):
    time.sleep(seconds)
    return [(t, u) for t, u in board.output_log if t >= since - 5.0]


def test_two_ctrl_c_a_few_ms_apart_stop_the_motor(board, tmp_path):
    start = time.monotonic()
    result, _, err = run_student("ctrl-c-twice", board.port, tmp_path)
    assert result["seen"] == ["KeyboardInterrupt"] * 3, err
    log = wait_for_log(board, start)
    for event in result["events"]:  # the 0.5, 2 and 6 ms gaps
        assert_motor_off_soon_after(log, event)


# The board's watchdog fires 200 ms after the last PING (175–200 ms after an event); the
# keep-alive's STOP, sent when its host dies, comes within a few ms.
BY_THE_WATCHDOG = 0.1  # s


def test_a_killed_process_stops_the_motor_at_once(board, tmp_path):
    """SIGKILL to the student's process: its keep-alive finds its host gone and sends STOP."""
    start = time.monotonic()
    _, killed_at, _ = run_student("wait-to-be-killed", board.port, tmp_path,
                                  kill_when_running=True)
    delay = assert_motor_off_soon_after(wait_for_log(board, start), killed_at)
    assert delay < BY_THE_WATCHDOG, "the keep-alive sent no STOP: the watchdog stopped it"


def test_a_process_killed_with_its_keepalive_stops_the_motor_by_the_watchdog(board, tmp_path):
    start = time.monotonic()
    _, killed_at, _ = run_student("wait-to-be-killed", board.port, tmp_path,
                                  kill_when_running=True, with_its_children=True)
    delay = assert_motor_off_soon_after(wait_for_log(board, start), killed_at)
    assert delay >= BY_THE_WATCHDOG  # nothing sent STOP: this was the board's watchdog


def test_os_exit_with_the_motor_on_stops_it_at_once(board, tmp_path):
    """os._exit: no atexit, no clean-up in the student's process; its keep-alive's STOP."""
    start = time.monotonic()
    result, _, _ = run_student("os-exit", board.port, tmp_path)
    delay = assert_motor_off_soon_after(wait_for_log(board, start), result["events"][0])
    assert delay < BY_THE_WATCHDOG


def test_interpreter_exit_with_a_rig_left_open_stops_the_motor(tmp_path):
    with VirtualRig() as board:
        start = time.monotonic()
        result, _, _ = run_student("exit", board.port, tmp_path)
        delay = assert_motor_off_soon_after(wait_for_log(board, start), result["events"][0])
    assert delay < 0.1  # atexit sent STOP; the watchdog was not needed


def test_an_exception_in_the_live_plot_stops_the_motor(tmp_path):
    with VirtualRig() as board:
        start = time.monotonic()
        result, _, _ = run_student("live-raises", board.port, tmp_path)
        assert result["seen"] == ["the plot failed"]
        assert_motor_off_soon_after(wait_for_log(board, start), result["events"][0])


def test_a_full_disk_stops_the_motor_and_keeps_whole_rows(tmp_path):
    with VirtualRig() as board:
        start = time.monotonic()
        result, _, err = run_student("disk-full", board.port, tmp_path)
        assert result is not None, err
        message = result["seen"][0]
        assert "disk full" in message and "motor was stopped" in message, message
        log = wait_for_log(board, start)
    on = [t for t, u in log if u == 6.0]
    off = [t for t, u in log if u == 0.0 and on and t > on[0]]
    assert on and off and off[0] <= result["events"][0] + MOTOR_OFF_WITHIN
    data = load(result["path"])  # only whole rows reached the file, and it loads
    assert 100 < len(data) < 3001
    assert f"the {len(data)} whole rows written" in message
    assert np.isfinite(data.y).all() and data.t[-1] == pytest.approx((len(data) - 1) * 1e-3)


# ------------------------------------------------------------ the board's clock
def test_a_slow_host_cannot_delay_the_step(tmp_path):
    """The failure of notebook 09 on a busy laptop: a live plot that takes 150 ms a call
    held the host back, and the step arrived after the recording had ended. The board now
    applies the step at its own tick; the host only lags in reading."""
    calls = []

    def slow_live(t, u, y, r):
        calls.append(t)
        if len(calls) in (1, 50, 100):
            time.sleep(0.15)

    with connect("virtual") as rig:
        data = rig.step_test(6.0, 0.5, pre=0.1, live=slow_live, path=tmp_path / "s.csv")
    assert len(calls) == len(data) == 501
    k = int(np.flatnonzero(data.u)[0])
    assert data.t[k] == pytest.approx(0.1)             # at the tick the plan says
    assert np.all(data.u[:k] == 0) and np.all(data.u[k:] == 6.0)
    assert data.y[-50:].mean() > 150                   # and the motor answered
    assert data.rig["plan"].startswith("open-loop voltage: voltage 0 at 0 s, 6 at 0.1 s")


def test_a_board_that_does_not_apply_the_plan_is_caught(tmp_path, monkeypatch):
    """A recording must be what the motor did: a board that applies another voltage than
    the plan (here: a host plan patched to differ from what is sent) raises."""
    from labkit.rig.recording import PlanCheck

    real = PlanCheck.__init__

    def lying(self, plan):
        real(self, plan)
        self.targets = self.targets + np.float32(1.0)
    monkeypatch.setattr(PlanCheck, "__init__", lying)
    with connect("virtual", speed=5) as rig:
        with pytest.raises(RigError, match=r"did not apply the experiment's plan.*s\.csv"):
            rig.step_test(3.0, 0.1, path=tmp_path / "s.csv")
    assert len(load(tmp_path / "s.csv")) == 101  # kept


def test_plans_are_refused_while_one_runs_and_stop_ends_them():
    with connect("virtual", speed=2) as rig:
        plan = labkit.rig.plan.Plan(p.MODE_OPEN_LOOP, 5000, 1, ((0, 2.0),))
        for frame in plan.frames():
            rig.command(frame)
        rig.keepalive(True)
        rig.command(p.RunPlan())
        assert eventually(lambda: rig.board.applied == 2.0)
        with pytest.raises(RigError, match="running an experiment plan"):
            rig.set_voltage(5.0)
        rig.stop()
        assert eventually(lambda: rig.board.applied == 0.0 and rig.board.mode == p.MODE_OFF)
        assert rig.board.plan_state == p.PLAN_ABORTED


# ------------------------------------------------------------ non-finite commands
@pytest.mark.parametrize("gains", [dict(kp=1, ki=10, kd=0.01, N=1e-40),
                                   dict(kp=1, ki=10, kd=3e38, N=None)])
def test_gains_that_overflow_the_boards_float_are_refused(gains):
    pid = labkit.controllers.PID(**gains, Ts=1e-3, u_min=-12, u_max=12)
    with connect("virtual", speed=5) as rig:
        with pytest.raises(ValueError, match="overflows the board's 32-bit float"):
            rig.closed_loop_test(pid, 100.0, 0.1)
        with pytest.raises(RigError, match="rejected"):  # the board's own check, too
            rig.command(p.SetGains(kp=pid.kp, ki=pid.ki, kd=pid.kd, N=pid.N or 0.0,
                                   u_min=-12.0, u_max=12.0, anti_windup=1))
        assert rig.board.applied == 0.0


def test_gains_that_overflow_are_refused_by_the_firmware_too():
    try:
        build()
    except RuntimeError as exc:
        pytest.skip(f"cannot build the host firmware: {exc}")
    with connect("firmware") as rig:
        for kd, n in ((0.01, 1e-40), (3e38, 0.0)):
            with pytest.raises(RigError, match="rejected"):
                rig.command(p.SetGains(kp=1.0, ki=10.0, kd=kd, N=n, u_min=-12.0, u_max=12.0,
                                       anti_windup=1))


def test_extreme_finite_gains_never_put_nan_on_the_firmwares_bridge():
    """Gains the board accepts but whose float law overflows (kp·e = inf, ki·Ts·e = −inf):
    the board applies a limit (or 0 V for a NaN), never NaN, and restarts the law at rest
    each time its state overflows — so it still follows the reference's sign.
    (The virtual board's float64 cannot overflow with float32 inputs; the C++ core's
    own fuzz test, firmware/test, covers random gain sets.)"""
    try:
        build()
    except RuntimeError as exc:
        pytest.skip(f"cannot build the host firmware: {exc}")
    pid = labkit.controllers.PID(3e38, -3e38, 0.0, Ts=1e-3, u_min=-12, u_max=12, anti_windup="none")
    with connect("firmware") as rig:
        data = rig.closed_loop_test(pid, [(0.0, 3e30), (0.05, -3e30)], 0.1)
    assert np.isfinite(data.u).all() and np.all(np.abs(data.u) <= 12)
    assert set(np.unique(data.u)) == {-12.0, 12.0}  # not stuck at the first limit


def test_a_non_finite_state_feedback_law_is_refused_by_both_boards():
    """Protocol 1.5, as SET_GAINS: a model or gains the law cannot use are refused (status 1),
    by the virtual board and the C++ core alike, and mode 4 stays refused without them."""
    bad = (p.SetStateModel(ad00=float("nan"), ad11=0.9, bd1=1.0, c1=1.0),
           p.SetStateGains(k0=0.0, k1=0.1, ki=float("inf"), u_min=-12.0, u_max=12.0),
           p.SetStateGains(k0=0.0, k1=0.1, ki=1.0, u_min=12.0, u_max=-12.0))
    ports = [("virtual", {"speed": 5})]
    try:
        build()
        ports.append(("firmware", {}))
    except RuntimeError:
        pass  # the virtual board alone
    for port, options in ports:
        with connect(port, **options) as rig:
            for frame in bad:
                with pytest.raises(RigError, match="rejected"):
                    rig.command(frame)
            with pytest.raises(RigError, match="rejected"):
                rig.set_mode(p.MODE_STATE_FEEDBACK)


def test_extreme_finite_state_feedback_never_puts_nan_on_the_firmwares_bridge():
    """A law the board accepts whose float arithmetic overflows (3e38 everywhere): the board
    applies a limit or 0 V, never NaN, and restarts the law at rest when its state overflows."""
    try:
        build()
    except RuntimeError as exc:
        pytest.skip(f"cannot build the host firmware: {exc}")
    big = 3e38
    law = labkit.controllers.StateFeedbackLaw([[big, big], [big, big]], [big, big], [big, big],
                                              [big, -big], big, [big, big], 1e-3,
                                              u_min=-12.0, u_max=12.0, anti_windup="none")
    with connect("firmware") as rig:
        data = rig.state_feedback_test(law, [(0.0, 3e30), (0.05, -3e30)], 0.1)
    assert np.isfinite(data.u).all() and np.all(np.abs(data.u) <= 12)


# ------------------------------------------------------------ the link
def test_a_second_connect_to_the_same_port_is_refused_clearly():
    with VirtualRig(speed=5) as board, connect(board.port) as rig:
        with pytest.raises(RigError, match="already in use.*Close that one first"):
            connect(board.port)
        assert rig.step_test(3.0, 0.05, pre=0.01).u[-1] == 3.0  # the first is unharmed


def test_a_board_reporting_a_zero_tick_rate_is_refused():
    with pytest.raises(RigError, match="tick of 0 Hz.*firmware"):
        connect("virtual", tick_hz=0, timeout=1.0)


def test_a_repeated_sequence_number_is_not_65535_lost_frames():
    with connect("virtual", speed=5) as rig:
        lost, last = rig.lost, rig._last_seq
        rig._dispatch(p.Pong(seq=last, token=1))          # the same seq again
        rig._dispatch(p.Pong(seq=(last - 5) & 0xFFFF))    # from behind
        assert rig.lost == lost and rig.duplicates == 1


@pytest.mark.parametrize("corrupt", [0.1, 0.3])
def test_connect_through_a_noisy_link_says_frames_were_rejected(corrupt):
    """10 % of bytes corrupted: INFO (27 bytes) gets through now and then, short ACKs
    more often; whatever fails, the message says frames were being rejected."""
    for seed in range(3):
        try:
            rig = connect("virtual", corrupt=corrupt, seed=seed, timeout=1.0)
        except RigError as exc:
            assert re.search(r"rejected as corrupt.*noisy", str(exc)), str(exc)
        else:
            rig.close()


# ------------------------------------------------------------ datasets
def _write(tmp_path, text: str, name="d.csv") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return path


HEAD = '# labkit-dataset: 1\n# units: {"t": "s", "u": "V", "y": "rad/s"}\n'


@pytest.mark.parametrize("char", ["\u2028", "\u2029", "\u0085"])
def test_a_description_with_a_unicode_line_break_round_trips(tmp_path, char):
    data = labkit.data.Dataset(t=[0.0, 0.1, 0.2], u=[0, 1, 1], y=[0, 0.5, 0.9],
                               units={"t": "s", "u": "V", "y": "rad/s"},
                               description=f"first{char}second")
    path = data.save(tmp_path / "d.csv")
    assert load(path).description == f"first{char}second"


@pytest.mark.parametrize("value", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_metadata_is_an_error(tmp_path, value):
    path = _write(tmp_path, HEAD + f"# sample_time: {value}\nt,u,y\n0,0,0\n0.1,1,1\n")
    with pytest.raises(DatasetError, match=rf"sample_time.*{value}.*not a JSON number") as e:
        load(path)
    assert e.value.line == 3


def test_deeply_nested_metadata_is_an_error_not_a_crash(tmp_path):
    path = _write(tmp_path, HEAD + "# rig: " + "[" * 100_000 + "\nt,u,y\n0,0,0\n0.1,1,1\n")
    with pytest.raises(DatasetError, match="nested too deeply") as e:
        load(path)
    assert e.value.line == 3


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    path = _write(tmp_path, b"\xef\xbb\xbf" + (HEAD + "t,u,y\n0,0,0\n0.1,1,1\n").encode())
    assert len(load(path)) == 2


def test_a_big_recording_loads_by_the_fast_path_and_bad_lines_are_still_named(tmp_path):
    n = 200_000
    t = np.arange(n) * 1e-3
    data = labkit.data.Dataset(t=t, u=np.sin(t), y=np.cos(t),
                               units={"t": "s", "u": "V", "y": "rad/s"})
    path = data.save(tmp_path / "big.csv")
    back = load(path)
    np.testing.assert_allclose(back.y, data.y, rtol=1e-9)
    text = path.read_text().splitlines()
    text[5000] = text[5000] + ",9"
    bad = _write(tmp_path, "\n".join(text) + "\n", "bad.csv")
    with pytest.raises(DatasetError, match="has 4 values") as e:
        load(bad)
    assert e.value.line == 5001


def test_the_virtual_boards_watchdog_is_on_time_while_the_host_process_is_busy():
    """The virtual board runs in a process of its own: a host thread holding the
    interpreter (a long plot, a tight loop) cannot delay its watchdog. (Run the suite with
    ``--busy 2`` for a machine loaded on every core as well.)"""
    import threading

    with connect("virtual") as rig:
        board = _at_6_volts(rig)
        stop = threading.Event()

        def hog():  # pure Python: holds the GIL but for the 5 ms switch interval
            while not stop.is_set():
                sum(range(10000))
        hogs = [threading.Thread(target=hog) for _ in range(3)]
        for h in hogs:
            h.start()
        try:
            time.sleep(0.3)
            silent_at = time.monotonic()
            rig.keepalive(False)
            assert eventually(lambda: board.applied == 0.0)
        finally:
            stop.set()
            for h in hogs:
                h.join()
        off = [t for t, u in board.output_log if u == 0.0 and t > silent_at]
        assert off and off[0] - silent_at <= MOTOR_OFF_WITHIN
        assert board.watchdog_latched


@pytest.mark.load
def test_notebook_09s_step_with_a_live_plot_ten_times_on_a_busy_machine(tmp_path, request):
    """Notebook 09's step (6 V at 0.1 s, 1 s, drawn as it arrives) with two busy processes
    per core (its own, on top of what ``--busy`` already runs, up to two): ten of ten
    recordings hold the step at 0.1 s and the motor's answer."""
    from labkit.widgets import LivePlot

    already = request.config.getoption("--busy")
    with busy_processes(max(0, 2 - already)), connect("virtual") as rig:
        for run in range(10):
            live = LivePlot(1.0)
            step = rig.step_test(6.0, 1.0, path=tmp_path / f"step{run}.csv", live=live)
            k = np.flatnonzero(np.nan_to_num(step.u) == 6.0)
            assert k.size and step.t[k[0]] == pytest.approx(0.1), f"run {run}: no step at 0.1 s"
            assert np.nanmean(step.y[-100:]) > 150, f"run {run}: the motor did not answer"
            assert live.count == len(step) == 1001 and live.draws >= 2
            reaction_curve(step)  # what the notebook does next


def test_a_kernel_restart_with_the_motor_on_stops_it():
    """A notebook's kernel restarted (Kernel → Restart) while its Rig holds the motor on."""
    from jupyter_client.manager import start_new_kernel

    with VirtualRig() as board:
        km, kc = start_new_kernel(kernel_name="python3")
        try:
            reply = kc.execute_interactive(
                "from labkit.rig import connect, protocol as p\n"
                f"rig = connect({board.port!r})\n"
                "rig.set_mode(p.MODE_OPEN_LOOP)\nrig.set_voltage(6.0)\n", timeout=60)
            assert reply["content"]["status"] == "ok", reply["content"]
            assert eventually(lambda: board.applied == 6.0)
            restarted_at = time.monotonic()
            km.restart_kernel(now=False)  # a shutdown request, as JupyterLab sends
            assert eventually(lambda: board.applied == 0.0)
        finally:
            kc.stop_channels()
            km.shutdown_kernel(now=True)
        log = [(t, u) for t, u in board.output_log if t > restarted_at - 5]
        tripped = board.watchdog_tripped_at
    delay = assert_motor_off_soon_after(log, restarted_at, quiet_for=0.0)
    # The kernel's shutdown SIGTERMs its children: the keep-alive's STOP, not the watchdog
    # 200 ms later (CI, with every core busy, saw the watchdog's 262 ms).
    assert tripped is None or tripped > restarted_at + delay, "stopped by the watchdog"


def test_a_keepalive_asked_to_end_sends_stop_first():
    """SIGTERM to the keep-alive process (what a kernel's shutdown sends every child, what
    ``kill`` and systemd send): a STOP at once, not the watchdog 200 ms later; the next
    experiment starts another keep-alive and runs whole."""

    with connect("virtual") as rig:
        board = _at_6_volts(rig)
        asked_at = time.monotonic()
        os.kill(rig._keepalive.pid, signal.SIGTERM)
        assert eventually(lambda: board.applied == 0.0)
        off = [t for t, u in board.output_log if u == 0.0 and t > asked_at]
        tripped = board.watchdog_tripped_at
        assert off and (tripped is None or tripped > off[0]), "stopped by the watchdog"
        assert eventually(lambda: not rig._keepalive.alive)
        assert len(rig.step_test(3.0, 0.3)) == 301


@pytest.mark.parametrize("signal_name", ["SIGKILL", "SIGSTOP"])
def test_a_dead_keepalive_process_is_replaced_before_the_next_experiment(signal_name):
    """If the keep-alive process has ended (a failed write to the port) or hangs — SIGSTOP
    stands for a killed process a loaded machine has not ended yet, which CI met: the
    experiment started and the watchdog stopped it 200 ms in — the next experiment starts
    another and runs to its end."""

    with connect("virtual") as rig:
        old = rig._keepalive.pid
        os.kill(old, getattr(signal, signal_name))  # no sleep: at once, the harder case
        data = rig.step_test(3.0, 0.6)  # three watchdog periods of board time, not aborted
        assert len(data) == 601 and rig._keepalive.pid != old
        assert not np.isnan(data.y).any() and data.u.max() == 3.0


def test_a_keepalive_that_never_pings_keeps_the_motor_off(monkeypatch):
    """No PING from two keep-alive processes: the experiment is refused before the motor
    starts, saying why, and the rig works again once the computer can keep it alive."""
    from labkit.rig import _host as host
    from labkit.rig.keepalive import KeepAlive

    with connect("virtual") as rig:
        started = time.monotonic()
        monkeypatch.setattr(host, "_KEEPALIVE_START_S", 0.05)
        monkeypatch.setattr(KeepAlive, "start", lambda self, timeout: False)
        with pytest.raises(RigError, match="sent no PING within 0.05 s.*not started"):
            rig.step_test(3.0, 0.3)
        assert rig.board.plan_state == p.PLAN_IDLE
        assert all(u == 0.0 for t, u in rig.board.output_log if t > started)
        monkeypatch.undo()
        again = time.monotonic()
        data = rig.step_test(3.0, 0.3)
        assert len(data) == 301 and not np.isnan(data.y).any() and data.u.max() == 3.0
        # With the keep-alive off the idle board may latch its watchdog (a busy machine takes
        # over 200 ms to start the new process), which the next experiment clears by design;
        # it must not fire once the motor runs.
        motor_on = min(t for t, u in rig.board.output_log if t > again and u == 3.0)
        tripped = rig.board.watchdog_tripped_at
        assert tripped is None or tripped < motor_on, (tripped, motor_on)


def test_ctrl_c_while_waiting_for_the_first_ping_leaves_the_keepalive_off(monkeypatch):
    """A student's Ctrl-C during the wait for the keep-alive's first PING: the interrupt goes
    through, the keep-alive is left off (the motor never started) and its process closes."""
    from labkit.rig import keepalive

    read, write = os.pipe()
    ka = keepalive.KeepAlive(write, 0.025)
    try:
        def interrupted(_seconds):
            raise KeyboardInterrupt

        monkeypatch.setattr(keepalive.time, "sleep", interrupted)
        with pytest.raises(KeyboardInterrupt):
            ka.start(1.0)
        monkeypatch.undo()
        assert not ka.want and ka.alive
    finally:
        ka.close()
        os.close(read)
        os.close(write)
    assert not ka.alive
