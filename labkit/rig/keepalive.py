"""The host's keep-alive, in a small process of its own.

The board's 200 ms watchdog must hear from a healthy host; a thread of the host cannot
promise that on a loaded laptop: a plot being drawn holds the interpreter (the GIL) for
longer than 200 ms, and the board then stops a good experiment. So a forked process with
no other work sends PING every ``period`` while the host wants the motor on, and STOP at
once when the host asks — both flags in a few bytes of shared memory, set by the host
without waiting for anything. It shares the port's file descriptor: a write to a tty is
atomic per call (the kernel's tty write lock), so its frames never mix with the host's.
Asked to end (SIGTERM: what a Jupyter kernel sends its children when it shuts down or
restarts, what ``kill`` and systemd send) or finding its host gone (killed, crashed: the
kernel's PR_SET_PDEATHSIG on Linux, and a parent check every 5 ms), it sends STOP and ends,
so the motor stops at once. The board's 200 ms watchdog is left for when no process is
left to send anything (both killed, the cable pulled, the laptop frozen).
"""

from __future__ import annotations

import ctypes
import gc
import mmap
import os
import signal
import time

from . import protocol as p

__all__ = ["KeepAlive"]

_WANT, _STOP, _CLOSING, _PINGED = 0, 1, 2, 3  # bytes of the shared memory
_POLL_S = 0.005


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
        pinged = self._mem[_PINGED]
        self.want = True
        deadline = time.monotonic() + timeout
        try:
            while self._mem[_PINGED] == pinged:
                if time.monotonic() > deadline or not self.alive:
                    return False
                time.sleep(_POLL_S / 5)
        except BaseException:  # Ctrl-C while waiting: the motor was not started, keep it so
            self.want = False
            raise
        return True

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
