"""Notebook kernels forked from a warm process, for nbval in ``make test`` (``--fork-kernels``).

A notebook's kernel spends up to 3 s of CPU importing numpy, scipy, python-control, pandas
and matplotlib before its first cell (measured: the eight exercise notebooks take 25 s of CPU
in normal kernels, 15 s in these). Here one process per test worker (the *zygote*) imports them
once; each kernel is a fork of it, started by a small launcher that Jupyter runs as the
kernel's process:

* ``python forked_kernels.py serve SOCKET`` — the zygote: imports the libraries (never
  labkit, whose modules read settings such as ``LABKIT_DATA`` at import, nor ipywidgets and
  matplotlib's inline backend, which register with a running IPython at import), then for
  each launcher on the Unix socket forks a child that takes the launcher's stdin, stdout,
  stderr, working directory, environment and arguments, and runs ipykernel exactly as
  ``python -m ipykernel_launcher`` does;
* ``python forked_kernels.py launch CONNECTION_FILE`` — the launcher (standard library
  only, ~30 ms): sends its request, forwards SIGINT/SIGTERM to the kernel and exits when the
  kernel does. A kernel whose launcher is gone (killed by Jupyter) exits at once. With no
  zygote it execs a normal kernel.

What a notebook sees is a fresh kernel in its own process with those modules already in
``sys.modules``: imports are idempotent, so its cells compute what they compute in a normal
kernel (nbval checks the outputs). Other test tiers use normal kernels.
"""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import sys

PRELOAD = ("numpy", "scipy.signal", "scipy.linalg", "scipy.optimize", "scipy.interpolate",
           "scipy.stats", "control", "pandas", "matplotlib.pyplot", "IPython",
           "ipykernel.kernelapp")  # not nbformat: no notebook's kernel imports it
INLINE = "module://matplotlib_inline.backend_inline"  # what ipykernel sets, before matplotlib


def launch(socket_path: str, argv: list[str]) -> None:
    """The kernel's process as Jupyter sees it: ask the zygote for a kernel, mirror it."""
    try:
        conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        conn.connect(socket_path)
        request = {"argv": argv, "cwd": os.getcwd(), "env": dict(os.environ),
                   "launcher": os.getpid()}
        socket.send_fds(conn, [json.dumps(request).encode()], [0, 1, 2])
        conn.shutdown(socket.SHUT_WR)
        pid = int(conn.recv(32) or b"0")
        conn.close()
        if pid <= 0:
            raise OSError("the zygote refused")
        pidfd = os.pidfd_open(pid)
    except OSError as exc:  # no zygote (ended, or never started): a kernel of our own
        print(f"forked_kernels: no warm kernel ({exc}); starting a normal one",
              file=sys.stderr)
        os.execv(sys.executable, [sys.executable, "-m", "ipykernel_launcher", *argv])
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT):
        signal.signal(sig, lambda signum, _frame: _forward(pid, signum))
    while True:
        try:
            if select.select([pidfd], [], [])[0]:
                return  # the kernel has ended
        except InterruptedError:
            continue


def _forward(pid: int, signum: int) -> None:
    try:
        os.kill(pid, signum)
    except ProcessLookupError:
        pass


def serve(socket_path: str) -> None:
    """The zygote: import the libraries once, then fork a kernel per launcher."""
    os.environ.setdefault("MPLBACKEND", INLINE)
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)
    if sys.path and sys.path[0] in ("", os.path.dirname(os.path.abspath(__file__))):
        del sys.path[0]  # this file's folder: not a kernel's
    parent = os.getppid()
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(socket_path)
    server.listen(8)
    server.settimeout(1.0)
    print("ready", flush=True)
    while os.getppid() == parent:
        _reap()
        try:
            conn, _ = server.accept()
        except TimeoutError:
            continue
        with conn:
            chunks, fds = [], []
            try:
                conn.settimeout(10.0)
                while True:
                    data, more, _flags, _addr = socket.recv_fds(conn, 1 << 20, 3)
                    fds += more
                    if not data:
                        break
                    chunks.append(data)
            except OSError:  # a launcher that hung or went away: it falls back by itself
                for fd in fds:
                    os.close(fd)
                continue
            pid = os.fork()
            if pid == 0:
                server.close()
                _kernel(json.loads(b"".join(chunks)), fds)  # never returns
            for fd in fds:
                os.close(fd)
            try:
                conn.sendall(str(pid).encode())
            except OSError:
                os.kill(pid, signal.SIGKILL)  # nobody is waiting for this kernel
    server.close()


def _reap() -> None:
    try:
        while os.waitpid(-1, os.WNOHANG)[0]:
            pass
    except ChildProcessError:
        pass


def _kernel(request: dict, fds: list[int]) -> None:
    """In the forked child: become the launcher's kernel; never returns."""
    status = 1
    try:
        os.setsid()
        for target, fd in enumerate(fds):
            os.dup2(fd, target)
            os.close(fd)
        os.chdir(request["cwd"])
        os.environ.clear()
        os.environ.update(request["env"])
        sys.argv = [sys.executable, *request["argv"]]
        sys.path.insert(0, os.getcwd())  # as ``python -m`` puts it
        _exit_with(request["launcher"])
        from ipykernel import kernelapp

        kernelapp.launch_new_instance()
        status = 0
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)


def _exit_with(launcher: int) -> None:
    """End this kernel the moment its launcher ends (Jupyter killed it)."""
    import threading

    pidfd = os.pidfd_open(launcher)

    def watch():
        select.select([pidfd], [], [])
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="launcher-watch").start()


if __name__ == "__main__":
    command, path = sys.argv[1], sys.argv[2]
    if command == "serve":
        serve(path)
    else:
        launch(os.environ["LABKIT_KERNEL_ZYGOTE"], sys.argv[2:])
