"""The virtual board's process: a :class:`~labkit.rig.board.Board` on the wall clock, behind
a TCP socket on 127.0.0.1.

:class:`~labkit.rig.virtual.VirtualRig` starts it with ``subprocess`` (``python -m
labkit.rig.board_server``: no fork, so the same on Windows, macOS and Linux) and writes the
board's settings to its stdin as a pickle (it is our own process). The board listens on a
port the system picks, says ``PORT n`` on stdout, and the host opens it as pyserial's
``socket://127.0.0.1:n``: the same :class:`~labkit.rig.Rig` code as a real port.
One host at a time, as one USB cable: a connection made while another is open is closed at
once, before a word (the host says the port is in use); when a host closes its end the board
keeps ticking (its watchdog stops the motor 200
ms after the last command) and waits for the next.

It runs the firmware's tick at ``tick_hz`` on a wall-clock schedule (``speed`` times faster
if asked); bytes are stamped when read, each tick with its scheduled time. It ends when its
stdin reaches EOF — the process that started it has closed it or is gone, killed or not,
which works on every OS (a parent pid cannot tell on Windows) — or on SIGTERM where there is
one. On POSIX it also ends when its parent's pid changes: a child the host forked (its
keep-alive, a notebook's worker) holds a copy of the pipe and may outlive it for a while.
``unplug`` closes the connection and the listening socket, like a pulled cable, and ends.
"""

from __future__ import annotations

import ctypes
import gc
import os
import pickle
import select
import signal
import socket
import sys
import threading
import time

from .board import Board, SharedState
from .virtual import VirtualRig

__all__ = ["serve", "main"]

_ACCEPT_BACKLOG = 4


def _raise_priority() -> None:
    """A real board has a processor of its own; this one shares the host's cores, so it asks
    for a larger share where it may (root or a raised RLIMIT_NICE on POSIX, any user on
    Windows): on a loaded laptop its ticks, and so its watchdog, then keep time."""
    if hasattr(os, "nice"):
        try:
            os.nice(-10)
        except OSError:
            pass
    elif sys.platform == "win32":  # pragma: no cover — not on these machines
        try:
            kernel32 = ctypes.windll.kernel32
            kernel32.SetPriorityClass(kernel32.GetCurrentProcess(), 0x80)  # HIGH_PRIORITY
        except (AttributeError, OSError):
            pass


class _Link:
    """The board's end of the cable: a listening socket and at most one host connection,
    all non-blocking (the tick never waits on the link)."""

    def __init__(self) -> None:
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(_ACCEPT_BACKLOG)
        self.listener.setblocking(False)
        self.port = self.listener.getsockname()[1]
        self.conn: socket.socket | None = None

    def accept(self, board: Board) -> None:
        """Take a waiting host if there is none; close any other that tries."""
        while True:
            try:
                conn, _ = self.listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # the listener is closed
                return
            if self.conn is not None and self._host_left():
                self.drop()  # its EOF not read yet: the newcomer is the next host, not a second
            if self.conn is not None:  # the port is in use: as a second open of a COM port
                conn.close()
                continue
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # frames, not streams
            self.conn = conn
            board.new_host()

    def _host_left(self) -> bool:
        """Whether the host has closed its end (peeked: its unread bytes stay)."""
        try:
            return self.conn.recv(1, socket.MSG_PEEK) == b""
        except (BlockingIOError, InterruptedError):
            return False
        except OSError:
            return True

    def service(self, board: Board, now: float) -> None:
        """Take a new host and the bytes the host sent, if any: one select a tick (an accept
        or a recv that finds nothing raises, and costs a tick 15 µs or 4 µs here)."""
        watched = [self.listener] if self.conn is None else [self.listener, self.conn]
        try:
            ready = select.select(watched, [], [], 0)[0]
        except (OSError, ValueError):  # a socket closed under us: find out below
            ready = watched
        if self.listener in ready:
            self.accept(board)
        if self.conn is not None and self.conn in ready:
            self.receive(board, now)

    def receive(self, board: Board, now: float) -> None:
        while self.conn is not None:
            try:
                data = self.conn.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # reset by a host that died
                data = b""
            if not data:  # the host closed its end: the cable is free again
                self.drop()
                return
            board.receive(data, now)

    def flush(self, board: Board) -> None:
        if self.conn is None:
            board.out.clear()  # nobody at the other end: the bytes go nowhere
            return
        if not board.out:
            return
        try:
            n = self.conn.send(board.out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self.drop()
            return
        del board.out[:n]

    def drop(self) -> None:
        if self.conn is not None:
            conn, self.conn = self.conn, None
            conn.close()

    def close(self) -> None:
        self.drop()
        self.listener.close()


def serve(settings: dict, state_path: str, *, announce=print, stdin: int = 0) -> None:
    """Run the board until the host is gone, SIGTERM, or an unplug.

    Parameters
    ----------
    settings : dict
        Keyword arguments of :class:`~labkit.rig.virtual.VirtualRig` (motor, seed, speed, …).
    state_path : str
        The file of the board's :class:`~labkit.rig.board.SharedState`, made by the host.
    announce : callable
        Called with ``"PORT n"`` once the board listens (stdout by default).
    stdin : int
        The file descriptor whose EOF means the host is gone (the standard input).
    """
    rig = VirtualRig(**settings)
    shared = SharedState.open_file(state_path)
    board = Board(rig, shared)
    link = _Link()
    stopping = threading.Event()
    if hasattr(signal, "SIGTERM"):
        signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    # Ctrl-C in a terminal reaches the whole process group (a console on Windows): the
    # board ignores it, as a real one does.
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch_host() -> None:  # EOF: the host closed our stdin, or its process is gone
        # The descriptor, not sys.stdin: a thread blocked in a buffered read holds the
        # reader's lock, and an interpreter ending meanwhile (an unplug, SIGTERM) aborts
        # with "could not acquire lock for <stdin> at interpreter shutdown".
        try:
            while os.read(stdin, 4096):
                pass
        except OSError:
            pass
        stopping.set()
    threading.Thread(target=watch_host, name="labkit-board-host", daemon=True).start()
    if os.name == "posix":
        parent = os.getppid()

        def orphaned() -> bool:
            return os.getppid() != parent
    else:
        def orphaned() -> bool:
            return False
    _raise_priority()
    gc.disable()  # a collection pause must not hold up a tick; the loop makes no cycles
    board.boot()
    board.publish()
    announce(f"PORT {link.port}")
    try:
        _run(board, link, rig, stopping, orphaned)
    finally:
        board.publish()
        link.close()


def _run(board: Board, link: _Link, rig, stopping: threading.Event, orphaned) -> None:
    if rig.tick_hz <= 0:  # a broken firmware for the host's tests: answers, never ticks
        while not stopping.is_set() and not orphaned():
            link.service(board, time.monotonic())
            link.flush(board)
            time.sleep(0.005)
        return
    dt_wall = 1.0 / (rig.tick_hz * rig.speed)
    t0 = time.monotonic()
    unplug_at = None if rig.unplug_after is None else t0 + rig.unplug_after
    k = 0
    while not stopping.is_set() and not orphaned():
        now = time.monotonic()
        if (unplug_at is not None and now >= unplug_at) or board.shared.unplug_requested:
            board.unplugged = True  # the cable pulled: the host's next read fails
            link.close()
            return
        due = t0 + k * dt_wall
        if due > now:
            board.publish()
            time.sleep(min(due - now, 0.01))
            continue
        # Bytes are stamped when read, the tick with its scheduled time: a board
        # descheduled for a moment replays its ticks on schedule, so the watchdog fires at
        # the tick it is due, and a command read late is never older than the tick that
        # checks it.
        link.service(board, now)
        board.tick(due)
        link.flush(board)
        board.publish()
        k += 1


def main() -> None:
    """``python -m labkit.rig.board_server``: settings and state file as a pickle on stdin."""
    settings, state_path = pickle.load(sys.stdin.buffer)
    serve(settings, state_path, announce=lambda line: print(line, flush=True))


if __name__ == "__main__":
    main()
