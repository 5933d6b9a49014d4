"""The grader's fork server: one sandbox imports labkit once and forks a child per submission.

Starting Python and importing labkit's stack (numpy, scipy, python-control, matplotlib,
IPython) costs about 4 CPU seconds on the 2-core machines here — more than a whole exercise's
work. ``python -m labkit.grading.forkserver`` runs inside one bubblewrap sandbox
(:class:`labkit.sandbox.Server`), imports all of that, then reads one job per line on
standard input and for each:

1. empties the sandbox's writable places (its working folder, ``/tmp``, ``/dev/shm``), so a
   submission finds nothing an earlier one left;
2. forks a child in a session of its own, with the job's CPU limit (``RLIMIT_CPU``, counted
   from zero in the new process), standard input and output on /dev/null, standard error and
   a private channel on pipes of its own, and no other file descriptor of the server's; the
   child runs :func:`labkit.grading.runner.run`;
3. watches the job: output capped, CPU of all its processes summed, the wall clock; at a
   limit, and in any case when the child ends, SIGKILLs every process of the sandbox but
   itself and the namespace's init, until none is left — also ones the job detached;
4. writes one line: the job's status, channel output (base64), standard error's tail, CPU
   seconds and why it was stopped.

The server is not dumpable (``PR_SET_DUMPABLE`` 0), so a job, though the same user, cannot
trace it, read its memory or open its file descriptors through /proc; a job that kills or
stops the server only loses its own row (the grader kills a sandbox that does not answer in
time and starts another).

Only under bubblewrap: without a PID namespace of its own a server could not tell its jobs'
processes from the machine's. Elsewhere the grader runs each submission in a sandbox of its
own (:func:`labkit.sandbox.run`).
"""

from __future__ import annotations

import base64
import ctypes
import json
import os
import shutil
import signal
import sys
import time
from pathlib import Path

from .. import sandbox
from .runner import warm

_PR_SET_DUMPABLE = 4


def _not_dumpable() -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_DUMPABLE, 0, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_DUMPABLE, 0) failed")


def _empty(folder: Path) -> None:
    for entry in folder.iterdir() if folder.is_dir() else ():
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            try:
                entry.unlink()
            except OSError:
                pass


def _sweep(reaped: dict[int, int]) -> None:
    """SIGKILL the job's processes until none is left; the server's children it reaps go
    into ``reaped`` (pid → exit code)."""
    for _ in range(1000):
        pids = set(sandbox.process_table()) - {1, os.getpid()}
        if not pids:
            break
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        _reap(reaped)
        time.sleep(0.01)
    _reap(reaped)


def _reap(reaped: dict[int, int]) -> None:
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        reaped[pid] = os.waitstatus_to_exitcode(status)


def _child(request: dict, cpu_seconds: float, w_out: int, w_err: int, workdir: Path) -> None:
    """In the forked child: a clean process for the submission; never returns."""
    code = 70
    try:
        os.setsid()
        os.chdir(workdir)
        null = os.open(os.devnull, os.O_RDWR)
        os.dup2(null, 0)
        os.dup2(null, 1)
        os.dup2(w_err, 2)
        channel = os.dup2(w_out, 3, inheritable=False)
        os.closerange(4, 65536)   # none of the server's pipes: the job reaches only its own
        cpu = max(1, int(cpu_seconds + 0.999))
        import resource

        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 1))
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
        from .runner import run

        code = run(request, channel)
    except BaseException:  # the job's own failure: its status says it
        pass
    finally:
        os._exit(code)


def _job(job: dict, workdir: Path) -> dict:
    limits = sandbox.Limits(**job["limits"])
    for place in (workdir, Path("/tmp"), Path("/dev/shm")):
        _empty(place)
    Path("/tmp/home").mkdir(exist_ok=True)
    r_out, w_out = os.pipe()
    r_err, w_err = os.pipe()
    pid = os.fork()
    if pid == 0:
        _child(job["request"], limits.cpu_seconds, w_out, w_err, workdir)
    os.close(w_out)
    os.close(w_err)
    reaped: dict[int, int] = {}

    def exited() -> int | None:
        _reap(reaped)
        return reaped.get(pid)

    # everything in the namespace but its init and this server is the job's
    status, out, err, stopped, cpu = sandbox.watch(
        r_out, r_err, limits, job=lambda table: set(table) - {1, os.getpid()},
        exited=exited, kill=lambda: _sweep(reaped))
    os.close(r_out)
    os.close(r_err)
    done = sandbox.outcome(status, out, err, stopped, cpu, limits, "bubblewrap")
    return {"returncode": done.returncode, "stdout": base64.b64encode(done.stdout).decode(),
            "stderr": done.stderr, "stopped": done.stopped, "cpu_seconds": done.cpu_seconds}


def serve() -> int:
    """Answer jobs (one JSON line each) on standard input until it closes."""
    _not_dumpable()
    requests = os.fdopen(os.dup(0), "rb")
    answers = os.fdopen(os.dup(1), "w", buffering=1)
    null = os.open(os.devnull, os.O_RDWR)
    os.dup2(null, 0)
    os.dup2(null, 1)
    warm()
    workdir = Path.cwd()
    for line in requests:
        try:
            answer = _job(json.loads(line), workdir)
        except Exception as exc:  # a bad job line: say so, keep serving
            answer = {"error": f"{type(exc).__name__}: {exc}"[:300]}
        answers.write(json.dumps(answer) + "\n")
    return 0


def outcome_of(answer: dict) -> sandbox.Outcome:
    """The :class:`labkit.sandbox.Outcome` of a job from the server's answer line."""
    return sandbox.Outcome(int(answer["returncode"]), base64.b64decode(answer["stdout"]),
                           str(answer["stderr"]), answer["stopped"], "bubblewrap",
                           float(answer["cpu_seconds"]))


if __name__ == "__main__":
    sys.exit(serve())
