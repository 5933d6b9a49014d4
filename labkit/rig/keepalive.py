"""The host's keep-alive: PINGs while the motor is wanted on, STOP at once on the way out.

The board's 200 ms watchdog must hear from a healthy host, and stop the motor when the host
is gone. Each OS gets the mechanism it has; :func:`for_port` picks it.

**Linux: a small process of its own** (:class:`KeepAlive`). A thread of the host cannot
promise a PING every 25 ms on a loaded laptop: a plot being drawn holds the interpreter (the
GIL) for longer than 200 ms, and the board then stops a good experiment. So a forked process
with no other work sends PING every ``period`` while the host wants the motor on, and STOP
at once when the host asks — both flags in a few bytes of shared memory, set by the host
without waiting for anything. It shares the port's file descriptor (the virtual board's
socket, too): a write to a tty is atomic per call (the kernel's tty write lock), and so is a
small send on a TCP socket (the socket's lock), so its frames never mix with the host's.
Asked to end (SIGTERM: what a Jupyter kernel sends its children when it shuts down or
restarts, what ``kill`` and systemd send) or finding its host gone (killed, crashed: the
kernel's PR_SET_PDEATHSIG, and a parent check every 5 ms), it sends STOP and ends, so the
motor stops at once.

**Windows and macOS: a thread of the host** (:class:`KeepAliveThread`). Windows has no
fork, and a COM port can be opened by one process only, so no other process can write to
it. macOS has fork, but forking a process that runs threads (the rig's reader, a notebook's
own) is unsafe there — Apple's libraries may be mid-call in another thread, which is why
Python's multiprocessing stopped forking on macOS — and it has no parent-death signal
either. The thread writes its frames through the host's own port object under the host's
write lock, so it works with any pyserial port (``COM3``, ``/dev/cu.usbmodem…``,
``socket://``). What it cannot promise, and the process did: (1) PINGs while C code holds
the GIL — matplotlib's Agg, for one, keeps it while it draws. Measured here (2 cores,
``benchmarks/bench_keepalive_gap.py``, longest gap between PINGs): notebook 09's LivePlot
of a 1 s step, 30–72 ms (15 runs); a 1000 px figure of 100 000 points drawn and saved in
0.6–0.9 s, 90–110 ms, but 550 ms for a session's first figure (matplotlib's set-up, 2.2 s);
1.2 million points at 2000 px (3–9 s), 0.66–2.1 s. Past 200 ms the board's watchdog stops
the experiment, which is safe: the motor goes off and the host raises the watchdog's
RigError (``tests/system/test_windows_like.py`` holds the GIL for 0.5 s to show it).
(2) A STOP when the host is killed outright, since the thread dies with it: the board's
watchdog then sets the motor to 0 V within 225 ms of the last PING.

Everywhere, the board's 200 ms watchdog is left for when nothing is left to send anything
(both killed, the cable pulled, the laptop frozen): the motor is at 0 V within 250 ms of the
host dying on every path.
"""

from __future__ import annotations

import ctypes
import gc
import mmap
import os
import signal
import sys
import threading
import time
from collections.abc import Callable

from . import protocol as p

__all__ = ["KeepAlive", "KeepAliveThread", "for_port", "FORKS"]

_WANT, _STOP, _CLOSING, _PINGED = 0, 1, 2, 3  # bytes of the shared memory
_POLL_S = 0.005

FORKS = sys.platform.startswith("linux") and hasattr(os, "fork")
"""Whether this OS gets the forked keep-alive process (Linux); elsewhere, the thread."""


def for_port(port, write: Callable[[bytes], None], period: float):
    """The keep-alive this OS has, for an open pyserial ``port``.

    Parameters
    ----------
    port : serial.SerialBase
        The open port: on Linux, the process writes to its ``fileno()``.
    write : callable
        ``write(data)`` sends bytes through ``port`` under the host's write lock (the
        thread's way); raises :class:`TimeoutError` when the port is full for a moment, any
        other exception when it is gone.
    period : float
        Seconds between PINGs.

    Returns
    -------
    KeepAlive or KeepAliveThread
        The process on Linux (a port with a file descriptor), the thread elsewhere.
    """
    if FORKS:
        try:
            fd = port.fileno()
        except (AttributeError, OSError, ValueError):
            fd = None
        if isinstance(fd, int):
            return KeepAlive(fd, period)
    return KeepAliveThread(write, period)


class KeepAlive:
    """PING every ``period`` s on ``fd`` while :attr:`want` is set; STOP on :meth:`stop_now`.

    Parameters
    ----------
    fd : int
        The open serial port (inherited by the keep-alive process).
    period : float
        Seconds between PINGs.
    """

    def __init__(self, fd: int, period: float) -> None:
        self._mem = mmap.mmap(-1, 16)  # shared with the forked process
        self.period = period
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:
            status = 1
            try:
                _run(fd, period, self._mem, parent)
                status = 0
            finally:
                os._exit(status)
        self.pid: int | None = pid

    @property
    def alive(self) -> bool:
        """Whether the keep-alive process still runs (it ends when the port is gone)."""
        if self.pid is None:
            return False
        try:
            done, _ = os.waitpid(self.pid, os.WNOHANG)
        except ChildProcessError:
            return False
        if done:
            self.pid = None
        return self.pid is not None

    @property
    def want(self) -> bool:
        """Whether the host wants the motor on (the process pings)."""
        return bool(self._mem[_WANT])

    @want.setter
    def want(self, on: bool) -> None:
        self._mem[_WANT] = 1 if on else 0

    def start(self, timeout: float) -> bool:
        """Set :attr:`want` and wait until the process has sent a PING since.

        The host starts the motor only after this: a keep-alive that has been killed but
        not yet ended (a loaded machine delivers the signal late), or a new one not yet
        scheduled, would otherwise leave the board's watchdog to stop the experiment.

        Parameters
        ----------
        timeout : float
            Seconds to wait.

        Returns
        -------
        bool
            True once a PING went out; False if the process ended or ``timeout`` passed.
        """
        return _wait_for_a_ping(self, lambda: self._mem[_PINGED], timeout)

    def stop_now(self) -> None:
        """No more PINGs, and a STOP sent within 5 ms, whatever the host does next."""
        self._mem[_WANT] = 0
        self._mem[_STOP] = (self._mem[_STOP] + 1) & 0xFF

    def close(self) -> None:
        """End the process (safe to call twice)."""
        pid, self.pid = self.pid, None
        if pid is None:
            return
        self._mem[_WANT], self._mem[_CLOSING] = 0, 1
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            done, _ = os.waitpid(pid, os.WNOHANG)
            if done:
                return
            time.sleep(_POLL_S)
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except (ProcessLookupError, ChildProcessError):
            pass


def _wait_for_a_ping(keepalive, pings: Callable[[], int], timeout: float) -> bool:
    """Set ``keepalive.want`` and wait until ``pings()`` (its count of PINGs sent) moves:
    :meth:`KeepAlive.start` and :meth:`KeepAliveThread.start`."""
    pinged = pings()
    keepalive.want = True
    deadline = time.monotonic() + timeout
    try:
        while pings() == pinged:
            if time.monotonic() > deadline or not keepalive.alive:
                return False
            time.sleep(_POLL_S / 5)
    except BaseException:  # Ctrl-C while waiting: the motor was not started, keep it so
        keepalive.want = False
        raise
    return True


def _told_when_the_parent_dies() -> None:
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the parent check below does it, within 5 ms


def _run(fd: int, period: float, mem: mmap.mmap, parent: int) -> None:
    terminated = []  # SIGTERM or the host gone: a STOP (tried until the port takes it), end
    signal.signal(signal.SIGTERM, lambda *_: terminated.append(True))
    _told_when_the_parent_dies()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the host's to handle
    gc.disable()  # nothing of the host's, copied by fork, may be finalised here
    stops, token, seq = mem[_STOP], 0, 0x8000
    next_ping = time.monotonic()
    while not mem[_CLOSING]:
        if os.getppid() != parent:
            terminated.append(True)
        frame = None
        if mem[_STOP] != stops or terminated:
            stops = mem[_STOP]
            frame = p.Stop(seq=seq)
        elif mem[_WANT] and time.monotonic() >= next_ping:
            token = (token + 1) & 0xFFFFFFFF
            frame = p.Ping(seq=seq, token=token)
            next_ping = time.monotonic() + period
        if frame is not None:
            seq = (seq + 1) & 0xFFFF
            try:
                os.write(fd, p.encode(frame))
                if terminated and isinstance(frame, p.Stop):
                    return
                if isinstance(frame, p.Ping):
                    mem[_PINGED] = (mem[_PINGED] + 1) & 0xFF
            except (BlockingIOError, InterruptedError):
                # The port's buffer is full for a moment (the fd is non-blocking): try again
                # at the next poll — a STOP must not be lost, a PING can wait 5 ms.
                if isinstance(frame, p.Stop):
                    stops = (stops - 1) & 0xFF
                next_ping = time.monotonic()
            except OSError:  # the port is gone: nothing left to keep alive
                return
        time.sleep(_POLL_S)


class KeepAliveThread:
    """PING every ``period`` s through ``write`` while :attr:`want` is set; STOP on
    :meth:`stop_now` — a daemon thread of the host (see the module docstring), with the
    same interface as :class:`KeepAlive`.

    Parameters
    ----------
    write : callable
        ``write(data)``: sends bytes through the host's port under its write lock; raises
        :class:`TimeoutError` when the port is full for a moment (tried again 5 ms later),
        any other exception when the port is gone (the thread ends).
    period : float
        Seconds between PINGs.

    Attributes
    ----------
    longest_gap : float
        The longest time between two PINGs while :attr:`want` was set (s): how far the
        host's interpreter held this thread back.
    """

    pid = None  # no process: the interface of KeepAlive

    def __init__(self, write: Callable[[bytes], None], period: float) -> None:
        self.period, self._write = period, write
        # Plain attributes, set by the host without a lock: stop_now runs inside a Ctrl-C
        # handler, which may interrupt the host while it holds any lock.
        self._want = False
        self._stops = self._pinged = 0
        self._closing = False
        self.longest_gap = 0.0
        self._thread = threading.Thread(target=self._run, name="labkit-rig-keepalive",
                                        daemon=True)
        self._thread.start()

    @property
    def alive(self) -> bool:
        """Whether the thread still runs (it ends when the port is gone)."""
        return self._thread.is_alive()

    @property
    def want(self) -> bool:
        """Whether the host wants the motor on (the thread pings)."""
        return self._want

    @want.setter
    def want(self, on: bool) -> None:
        self._want = bool(on)

    def start(self, timeout: float) -> bool:
        """Set :attr:`want` and wait until the thread has sent a PING since.

        Parameters
        ----------
        timeout : float
            Seconds to wait.

        Returns
        -------
        bool
            True once a PING went out; False if the thread ended or ``timeout`` passed.
        """
        return _wait_for_a_ping(self, lambda: self._pinged, timeout)

    def stop_now(self) -> None:
        """No more PINGs, and a STOP sent within 5 ms (when the interpreter lets the thread
        run), whatever the host does next."""
        self._want = False
        self._stops += 1

    def close(self) -> None:
        """End the thread (safe to call twice)."""
        self._want, self._closing = False, True
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)

    def _run(self) -> None:
        _raise_thread_priority()
        stops, token, seq = self._stops, 0, 0x8000
        next_ping = time.monotonic()
        last_ping = None
        while not self._closing:
            frame = None
            if self._stops != stops:
                stops = self._stops
                frame = p.Stop(seq=seq)
            elif self._want and time.monotonic() >= next_ping:
                token = (token + 1) & 0xFFFFFFFF
                frame = p.Ping(seq=seq, token=token)
                next_ping = time.monotonic() + self.period
            elif not self._want:
                last_ping = None
            if frame is not None:
                seq = (seq + 1) & 0xFFFF
                try:
                    self._write(p.encode(frame))
                except TimeoutError:  # the port is full for a moment: at the next poll
                    if isinstance(frame, p.Stop):
                        stops -= 1
                    next_ping = time.monotonic()
                except Exception:  # noqa: BLE001 — the port is gone: nothing to keep alive
                    return
                else:
                    if isinstance(frame, p.Ping):
                        now = time.monotonic()
                        if last_ping is not None:
                            self.longest_gap = max(self.longest_gap, now - last_ping)
                        last_ping = now
                        self._pinged += 1
            time.sleep(_POLL_S)


def _raise_thread_priority() -> None:
    """On Windows, ask the scheduler to run this thread first (THREAD_PRIORITY_HIGHEST): on
    a busy laptop it then gets the GIL soon after it wakes. POSIX threads need privileges
    for that, and Linux uses the process instead."""
    if sys.platform != "win32":
        return
    try:  # pragma: no cover — not on these machines
        kernel32 = ctypes.windll.kernel32
        kernel32.SetThreadPriority(kernel32.GetCurrentThread(), 2)
    except (AttributeError, OSError):
        pass
