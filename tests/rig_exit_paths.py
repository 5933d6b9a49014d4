"""A student's session that leaves an experiment the hard way (run by
tests/system/test_rig_safety.py).

    python tests/rig_exit_paths.py SCENARIO PORT [FOLDER]

connects to the board on PORT (started by the test, which watches the board's applied
voltage) and leaves a 6 V step test by SCENARIO, then prints one JSON line: ``events``,
the time.monotonic() of each moment the motor should have stopped (s), and what the
session saw. As a notebook does, the Rig is left open afterwards (``hold`` seconds), so
that a keep-alive left running would show as a motor that never stops.

Scenarios: ``ctrl-c-twice`` (two SIGINTs 0.5, 2 and 6 ms apart, three runs),
``live-raises`` (the live plot raises), ``disk-full`` (the file system refuses to grow the
file: RLIMIT_FSIZE), ``exit`` (the interpreter exits with a Rig still open and the motor
on), ``os-exit`` (the process ends without any clean-up), ``wait-to-be-killed`` (the
test kills it with SIGKILL: prints "RUNNING" when the step is on).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

from labkit.errors import RigError
from labkit.rig import connect


def _when_step_is_on(callback):
    """A ``live=`` hook that calls ``callback()`` once, 0.2 s into the recording."""
    done = []

    def live(t, u, y, r):
        if t >= 0.2 and not done:
            done.append(t)
            callback()
    return live


def ctrl_c_twice(rig, folder: Path) -> dict:
    events, seen = [], []
    pressed = []

    def user_handler(signum, frame):  # a terminal's default handler, counting presses
        pressed.append(time.monotonic())
        if len(pressed) == 1:
            raise KeyboardInterrupt
    signal.signal(signal.SIGINT, user_handler)
    for gap_ms in (0.5, 2.0, 6.0):
        def press_twice(gap=gap_ms / 1000):
            def run():
                events.append(time.monotonic())
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(gap)
                os.kill(os.getpid(), signal.SIGINT)
            threading.Thread(target=run).start()
        pressed.clear()
        try:
            rig.step_test(6.0, 3.0, pre=0.05, live=_when_step_is_on(press_twice))
            seen.append("finished")
        except KeyboardInterrupt:
            seen.append("KeyboardInterrupt")
        time.sleep(0.6)  # the Rig stays open, as in a notebook
    return {"events": events, "seen": seen}


def live_raises(rig, folder: Path) -> dict:
    events = []

    def boom():
        events.append(time.monotonic())
        raise RuntimeError("the plot failed")
    try:
        rig.step_test(6.0, 3.0, pre=0.05, live=_when_step_is_on(boom))
        seen = "finished"
    except RuntimeError as exc:
        seen = str(exc)
    return {"events": events, "seen": [seen]}


def disk_full(rig, folder: Path) -> dict:
    import resource  # POSIX only: the other scenarios run in a Windows-like Python too

    path = folder / "full.csv"
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a fatal signal
    resource.setrlimit(resource.RLIMIT_FSIZE, (40_000, resource.getrlimit(
        resource.RLIMIT_FSIZE)[1]))
    try:
        rig.step_test(6.0, 3.0, pre=0.05, path=path)
        return {"events": [], "seen": ["finished"]}
    except RigError as exc:
        return {"events": [time.monotonic()], "seen": [str(exc)], "path": str(path)}


def _leave_with_the_motor_on(how: str):
    """The motor on by hand (as a student might), then the interpreter leaves: ``exit``
    (sys.exit: atexit runs) or ``os-exit`` (os._exit: no clean-up at all)."""
    def scenario(rig, folder: Path) -> dict:
        from labkit.rig import protocol as p

        rig.set_mode(p.MODE_OPEN_LOOP)
        rig.set_voltage(6.0)
        time.sleep(0.5)
        print(json.dumps({"events": [time.monotonic()], "seen": [how]}), flush=True)
        if how == "exit":
            sys.exit(0)
        os._exit(0)
    return scenario


def wait_to_be_killed(rig, folder: Path) -> dict:
    rig.step_test(6.0, 30.0, pre=0.05, live=_when_step_is_on(lambda: print("RUNNING",
                                                                            flush=True)))
    return {"events": [], "seen": ["finished"]}


SCENARIOS = {"ctrl-c-twice": ctrl_c_twice, "live-raises": live_raises, "disk-full": disk_full,
             "exit": _leave_with_the_motor_on("exit"),
             "os-exit": _leave_with_the_motor_on("os-exit"),
             "wait-to-be-killed": wait_to_be_killed}

if __name__ == "__main__":
    scenario, port = sys.argv[1], sys.argv[2]
    folder = Path(sys.argv[3] if len(sys.argv) > 3 else ".")
    rig = connect(port)
    result = SCENARIOS[scenario](rig, folder)
    time.sleep(0.6)  # the Rig stays open, as in a notebook
    print(json.dumps(result), flush=True)
    rig.close()
