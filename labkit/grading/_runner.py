"""Run a submission's cells inside the sandbox and print its answers as data.

``python -m labkit.grading._runner`` is what :func:`labkit.grading.grade_notebook` starts in
the sandbox (:mod:`labkit.grading.sandbox`). It reads one request (JSON) on standard input::

    {"cells": [[cell number, source], ...],   # the submission's code cells, checks left out
     "names": [...],                          # the answers the checks read
     "calls": {name: [encoded argument tuple, ...]},   # calls of function answers
     "cell_cpu": seconds}                     # CPU share of one cell

runs the cells in order in one IPython shell (magics work; nothing is displayed), and
writes JSON lines on its standard output, which the student's code does not share (their
``print`` goes to /dev/null):

``{"cell": n}``                      cell n starts
``{"error": n, "ename": …, "evalue": …}``   cell n raised
``{"cpu": n}``                       cell n used its CPU share and was stopped
``{"answers": {name: encoded}}``     answers changed by the last cell
``{"call": name}``                   a call of a function answer starts
``{"calls": {name: [[key, encoded output, error]]}}``   and its outcome
``{"done": true}``

The output is data for the grader (:mod:`labkit.grading._answers`), never trusted as more
than the student's own answers: the checks run in the grader's process.
"""

from __future__ import annotations

import json
import os
import signal
import sys

from ._answers import SHARE_USED, call_key, decode, encode

try:
    import resource
except ModuleNotFoundError:  # Windows: this runs only in the Linux sandbox (sandbox.require_linux)
    resource = None


class _CPUShareUsed(BaseException):
    """The running cell used its CPU share (SIGXCPU at the soft RLIMIT_CPU). A
    BaseException, as KeyboardInterrupt is: a library's ``except Exception`` fallback
    must not take it for an error of its own."""


_in_student_code = False   # the stop is raised there only, never in the runner's own lines


def _on_sigxcpu(signum, frame):
    if _in_student_code:
        raise _CPUShareUsed("the cell used its CPU share")


def _student_code(run, *args, **kwargs):
    """``run(*args, **kwargs)`` with the CPU-share stop armed."""
    global _in_student_code
    _in_student_code = True
    try:
        return run(*args, **kwargs)
    finally:
        _in_student_code = False


def _cpu_used() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _give_cpu_share(seconds: float) -> None:
    """Soft RLIMIT_CPU at ``seconds`` from now (within the sandbox's hard limit)."""
    _, hard = resource.getrlimit(resource.RLIMIT_CPU)
    soft = int(_cpu_used() + seconds + 0.999)
    if hard != resource.RLIM_INFINITY:
        soft = min(soft, hard)
    resource.setrlimit(resource.RLIMIT_CPU, (soft, hard))


def warm() -> None:
    """Import what every submission imports, before its first cell: a cell's CPU share is
    for the student's code, not for labkit's 2 s of imports (a cold sandbox's import cell
    stopped at a 2 s share on a busy machine). The fork server runs it once for all.

    These imports are its work, so they stay in it: the grader imports this module too (through
    :mod:`labkit.grading`) and needs none of them."""
    import control as ct  # noqa: F401
    import IPython.core.interactiveshell  # noqa: F401
    import matplotlib.pyplot  # noqa: F401
    import scipy.optimize  # noqa: F401
    import scipy.signal  # noqa: F401

    import labkit.controllers  # noqa: F401
    import labkit.data  # noqa: F401
    import labkit.identify  # noqa: F401
    import labkit.models  # noqa: F401
    import labkit.plots  # noqa: F401
    import labkit.sim  # noqa: F401
    import labkit.tuning  # noqa: F401


def _shell():
    from IPython.core.interactiveshell import InteractiveShell
    from traitlets.config import Config

    config = Config()
    config.HistoryManager.enabled = False
    # Nobody reads the tracebacks (only the exception's name and message are sent): plain
    # ones cost 0.15 s of CPU the first time instead of 0.44 s, which a cell stopped at its
    # share spends inside the grader's 2 s grace (labkit.grading._batch._CELL_GRACE_CPU).
    config.InteractiveShell.xmode = "Plain"
    return InteractiveShell.instance(config=config)


def main() -> int:
    """Read the request on standard input, answer on standard output (module docstring)."""
    request = json.loads(sys.stdin.buffer.read())
    channel = os.dup(1)   # the grader's; the student's standard output goes to /dev/null
    quiet = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1):
        os.dup2(quiet, fd)
    warm()
    return run(request, channel)


def run(request: dict, channel_fd: int) -> int:
    """Run the request's cells and calls; write the events (JSON lines) to ``channel_fd``."""
    channel = os.fdopen(channel_fd, "w", buffering=1)

    def say(**event) -> None:
        channel.write(json.dumps(event) + "\n")

    names = [str(n) for n in request.get("names", [])]
    share = float(request.get("cell_cpu", 60.0))
    signal.signal(signal.SIGXCPU, _on_sigxcpu)
    shell = _shell()
    sent: dict[str, str] = {}

    def send_answers() -> None:
        changed = {}
        for name in names:
            if name in shell.user_ns:
                text = json.dumps(encode(shell.user_ns[name]))
                if sent.get(name) != text:
                    sent[name] = changed[name] = text
        if changed:
            channel.write('{"answers": {' + ", ".join(f"{json.dumps(k)}: {v}"
                                                      for k, v in changed.items()) + "}}\n")

    for number, source in request.get("cells", []):
        say(cell=int(number))
        _give_cpu_share(share)
        try:
            result = _student_code(shell.run_cell, str(source), store_history=False,
                                   silent=False)
            error = result.error_before_exec or result.error_in_exec
        except _CPUShareUsed as stop:  # in IPython's own lines around the cell
            error = stop
        if isinstance(error, _CPUShareUsed):
            say(cpu=int(number))
        elif error is not None:
            say(error=int(number), ename=type(error).__name__, evalue=str(error)[:300])
        send_answers()

    _give_cpu_share(share)
    for name, calls in dict(request.get("calls", {})).items():
        fn = shell.user_ns.get(name)
        for encoded_args in calls:
            args = decode(encoded_args)
            key = call_key(args)  # before the call: a function may change its arguments
            say(call=name)
            try:
                if not callable(fn):
                    raise TypeError(f"{name} is not a function")
                got, error = encode(_student_code(fn, *args)), ""
            except _CPUShareUsed:
                got, error = None, SHARE_USED
            except BaseException as exc:  # the student's code: report it, go on
                got, error = None, f"{type(exc).__name__}: {exc}"[:300]
            # one line a call: what was answered stays if a later call never returns
            say(calls={name: [[key, got, error]]})
    say(done=True)
    channel.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
