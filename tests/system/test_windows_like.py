"""The rig in a Windows-like Python (``tests/windows_like``): no fork, no pty, no POSIX-only
module for labkit, multiprocessing by spawn.

Every check runs labkit in a child of ``sys.executable`` with the shim first on
``PYTHONPATH``, as a student's Windows laptop would: ``connect("virtual")`` reaches a board
process started by ``subprocess`` through pyserial's ``socket://`` URL, and the keep-alive is
the host's thread (:class:`labkit.rig.keepalive.KeepAliveThread`), not a forked process. The
motor-off checks watch a board that this test owns, itself started in the Windows-like
Python, through its log of every change of the applied voltage (``tests/system/test_rig_safety.py``
does the same on Linux's own path).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import eventually
from labkit.data import load
from labkit.rig import experiments as ex
from labkit.rig.offline import run_offline
from labkit.rig.virtual import VirtualRig
from tests.system.test_rig_safety import BY_THE_WATCHDOG, assert_motor_off_soon_after, wait_for_log

ROOT = Path(__file__).resolve().parents[2]
SHIM = ROOT / "tests" / "windows_like"
SCRIPT = ROOT / "tests" / "rig_exit_paths.py"


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(SHIM), str(ROOT)]),
            "PYTHONUNBUFFERED": "1"}


def _run(code: str, timeout: float = 240) -> dict:
    """Run ``code`` in the Windows-like Python; its last stdout line as JSON."""
    done = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


@pytest.fixture
def board(monkeypatch):
    """A virtual board whose own process runs in the Windows-like Python too."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(SHIM), str(ROOT)]))
    b = VirtualRig().start()
    yield b
    b.stop()


def test_the_shim_is_in_force_and_the_rig_imports():
    got = _run("import json, os\n"
               "import labkit.rig, labkit.rig.virtual, labkit.rig.board, labkit.sources\n"
               "import labkit.rig.recipes, labkit.rig.board_server\n"
               "blocked = []\n"
               "for m in ('fcntl', 'termios', 'tty', 'pty', 'resource'):\n"
               "    try:\n"
               "        exec(f'import {m}')  # as a notebook cell would\n"
               "    except ModuleNotFoundError:\n"
               "        blocked.append(m)\n"
               "print(json.dumps({'fork': hasattr(os, 'fork'), 'pty': hasattr(os, 'openpty'),"
               " 'blocked': blocked, 'flag': os.environ.get('LABKIT_WINDOWS_LIKE')}))\n")
    assert got == {"fork": False, "pty": False, "flag": "1",
                   "blocked": ["fcntl", "termios", "tty", "pty", "resource"]}


def test_a_virtual_step_is_the_offline_one_to_the_bit():
    got = _run("import json\n"
               "import numpy as np\n"
               "from labkit.errors import RigError\n"
               "from labkit.rig import connect, experiments as ex\n"
               "from labkit.rig.offline import run_offline\n"
               "with connect('virtual') as rig:\n"
               "    keepalive, port = type(rig._keepalive).__name__, rig.device\n"
               "    live = rig.step_test(6.0, 0.5)\n"
               "    try:\n"
               "        connect(rig.device)\n"
               "        second = 'connected'\n"
               "    except RigError as exc:\n"
               "        second = str(exc)\n"
               "offline = run_offline(ex.step(6.0, 0.5))\n"
               "same = all(np.array_equal(getattr(live, c), getattr(offline, c))\n"
               "           for c in 'tuyr')\n"
               "try:\n"
               "    connect('firmware')\n"
               "    firmware = 'connected'\n"
               "except RigError as exc:\n"
               "    firmware = str(exc)\n"
               "print(json.dumps({'keepalive': keepalive, 'port': port, 'same': same,\n"
               "                  'rows': len(live), 'top': float(live.u.max()),\n"
               "                  'firmware': firmware, 'second': second}))\n")
    assert got["keepalive"] == "KeepAliveThread" and got["port"].startswith("socket://127.0.0.1:")
    assert got["rows"] == 501 and got["top"] == 6.0 and got["same"]
    assert "pseudo-terminal" in got["firmware"] and "connect('virtual')" in got["firmware"]
    assert "already in use" in got["second"]  # one Rig per port, as a COM port


def test_labkit_rig_record_step(tmp_path):
    out = tmp_path / "step.csv"
    done = subprocess.run([sys.executable, "-m", "labkit.cli", "rig", "record", "step",
                           "--out", str(out), "--duration", "0.5"], env=_env(),
                          capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    data, offline = load(out), run_offline(ex.step(6.0, 0.5))
    assert len(data) == 501 and data.u.max() == 6.0
    assert data.rig["port"].startswith("socket://127.0.0.1:")
    # the board's noise and motor, to the file's 10 significant digits
    np.testing.assert_allclose(data.y, offline.y, rtol=1e-9, atol=1e-12)


def _student(scenario: str, port: str, folder: Path, *, kill_when_running=False):
    """``tests/rig_exit_paths.py`` in the Windows-like Python; (result, time killed)."""
    proc = subprocess.Popen([sys.executable, str(SCRIPT), scenario, port, str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(), cwd=ROOT)
    killed_at = None
    if kill_when_running:
        line = proc.stdout.readline()
        assert line.strip() == "RUNNING", proc.stderr.read()
        killed_at = time.monotonic()
        proc.kill()
    out, err = proc.communicate(timeout=120)
    if not kill_when_running and scenario not in ("exit", "os-exit"):
        assert proc.returncode == 0, err
    lines = [json.loads(x) for x in out.splitlines() if x.startswith("{")]
    return (lines[-1] if lines else None), killed_at, err


def test_two_ctrl_c_stop_the_motor(board, tmp_path):
    start = time.monotonic()
    result, _, err = _student("ctrl-c-twice", board.port, tmp_path)
    assert result["seen"] == ["KeyboardInterrupt"] * 3, err
    log = wait_for_log(board, start)
    for event in result["events"]:
        assert_motor_off_soon_after(log, event)


def test_a_killed_host_leaves_the_motor_to_the_watchdog_within_250_ms(board, tmp_path):
    """Killed outright, the host's keep-alive thread dies with it: nothing sends STOP, and the
    board's watchdog sets 0 V (Windows has no SIGKILL; TerminateProcess is the same here)."""
    start = time.monotonic()
    _, killed_at, _ = _student("wait-to-be-killed", board.port, tmp_path,
                               kill_when_running=True)
    delay = assert_motor_off_soon_after(wait_for_log(board, start), killed_at)
    assert delay >= BY_THE_WATCHDOG  # the watchdog's, as designed: no process was left


@pytest.mark.parametrize("how", ["exit", "os-exit"])
def test_leaving_the_interpreter_with_the_motor_on_stops_it(board, tmp_path, how):
    """sys.exit: the Rig's atexit handler sends STOP at once; os._exit: nothing runs, the
    watchdog stops it."""
    start = time.monotonic()
    result, _, err = _student(how, board.port, tmp_path)
    assert result is not None, err
    delay = assert_motor_off_soon_after(wait_for_log(board, start), result["events"][0])
    if how == "exit":
        assert delay < BY_THE_WATCHDOG
    else:
        assert delay >= BY_THE_WATCHDOG


def test_the_keepalive_thread_keeps_a_long_experiment_alive():
    """Four seconds of a step (twenty watchdog periods) while the host's main thread works
    between rows: the thread's PINGs keep the board from stopping it."""
    got = _run("import json, time\n"
               "import numpy as np\n"
               "from labkit.rig import connect\n"
               "def busy(t, u, y, r):\n"
               "    if round(t * 1000) % 100 == 0:\n"
               "        sum(range(200_000))  # pure Python: holds the GIL but for switches\n"
               "with connect('virtual') as rig:\n"
               "    started = time.monotonic()\n"
               "    data = rig.step_test(6.0, 4.0, live=busy)\n"
               "    tripped = rig.board.watchdog_tripped_at\n"
               "    on = min(t for t, u in rig.board.output_log if t > started and u == 6.0)\n"
               "    gap = rig._keepalive.longest_gap\n"
               "print(json.dumps({'rows': len(data), 'nan': bool(np.isnan(data.y).any()),\n"
               "                  'tripped_after_on': tripped is not None and tripped > on,\n"
               "                  'gap': gap}))\n")
    print(f"longest PING gap {got['gap'] * 1e3:.1f} ms")  # shown with pytest -s
    assert got["rows"] == 4001 and not got["nan"] and not got["tripped_after_on"]


def test_c_code_holding_the_interpreter_for_500_ms_stops_the_experiment_safely():
    """What the thread cannot promise: C code that holds the GIL for longer than the
    watchdog (here libc's usleep called through ctypes.PyDLL, which keeps the GIL, 0.5 s
    into a step) holds the PINGs back, and the board stops the motor — the experiment ends
    with the watchdog's error, not a recording of a motor nobody watched."""
    got = _run("import ctypes, json\n"
               "from labkit.errors import RigError\nfrom labkit.rig import connect\n"
               "held = []\n"
               "def hold(t, u, y, r):\n"
               "    if t >= 0.5 and not held:\n"
               "        held.append(t)\n"
               "        ctypes.PyDLL(None).usleep(500_000)  # the GIL kept for 0.5 s\n"
               "with connect('virtual') as rig:\n"
               "    try:\n"
               "        rig.step_test(6.0, 3.0, live=hold)\n"
               "        error = ''\n"
               "    except RigError as exc:\n"
               "        error = str(exc)\n"
               "    applied, latched = rig.board.applied, rig.board.watchdog_latched\n"
               "    again = len(rig.step_test(3.0, 0.3))\n"
               "print(json.dumps({'error': error, 'applied': applied, 'latched': latched,\n"
               "                  'again': again}))\n")
    assert "watchdog stopped it" in got["error"], got
    assert got["applied"] == 0.0 and got["latched"]
    assert got["again"] == 301  # and the next experiment runs


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has ended (a zombie no one has reaped yet counts)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state == "Z"


def test_the_board_ends_when_its_stdin_closes_and_when_its_host_is_killed():
    """stop() closes the board's stdin: it ends by itself (status 0, not killed 2 s later);
    a host killed outright closes it too."""
    proc = subprocess.Popen([sys.executable, "-c",
                             "import time\n"
                             "from labkit.rig.virtual import VirtualRig\n"
                             "first = VirtualRig().start()\n"
                             "first.stop()\n"
                             "board = VirtualRig().start()\n"
                             "print(first.returncode, board._process.pid, flush=True)\n"
                             "time.sleep(120)\n"],
                            env=_env(), cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        status, pid = (int(x) for x in proc.stdout.readline().split())
        assert status == 0
        assert not _gone(pid)
        proc.kill()
        proc.wait(timeout=60)
        assert eventually(lambda: _gone(pid), timeout=20), "the board outlived its host"
    finally:
        proc.kill()
        proc.wait(timeout=60)
