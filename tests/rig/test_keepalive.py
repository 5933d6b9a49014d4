"""labkit.rig.keepalive: the PINGs that keep the board's watchdog quiet while the motor is
wanted on, and the STOP sent at once — the thread every OS has and Linux's forked process,
each on a port of the test's own (what they do to a rig is tests/system/test_rig_safety.py's).
"""

from __future__ import annotations

import os
import socket
import subprocess
import threading
import time

import pytest

from conftest import eventually
from labkit.rig import keepalive
from labkit.rig import protocol as p
from labkit.rig.keepalive import KeepAlive, KeepAliveThread, for_port


class Port:
    """The host's write function over a byte buffer; ``refuse`` raises from the next writes."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.lock = threading.Lock()
        self.refuse: list[BaseException] = []

    def write(self, data: bytes) -> None:
        with self.lock:
            if self.refuse:
                raise self.refuse.pop(0)
            self.data += data

    def frames(self) -> list:
        with self.lock:
            return p.FrameReader().feed(bytes(self.data))


def _kinds(frames) -> list[str]:
    return [type(f).__name__ for f in frames]


# ------------------------------------------------------------------ the thread
def test_the_thread_pings_while_wanted_and_stops_with_a_stop_frame():
    port = Port()
    ka = KeepAliveThread(port.write, period=0.002)
    try:
        assert ka.alive and not ka.want
        assert ka.start(timeout=10.0) and ka.want               # a PING went out first
        assert eventually(lambda: _kinds(port.frames()).count("Ping") >= 4)
        ka.stop_now()
        assert not ka.want
        assert eventually(lambda: "Stop" in _kinds(port.frames()))
        time.sleep(0.05)              # ten polls: room for a PING that should not come
    finally:
        ka.close()
    frames = port.frames()
    stop = _kinds(frames).index("Stop")
    assert _kinds(frames[stop:]) == ["Stop"]                   # nothing after the STOP
    pings = [f for f in frames if isinstance(f, p.Ping)]
    assert [f.token for f in pings] == list(range(1, len(pings) + 1))
    assert [f.seq for f in frames] == list(range(0x8000, 0x8000 + len(frames)))  # its own seqs
    assert not ka.alive
    ka.close()                                                 # twice: no error


def test_a_port_full_for_a_moment_delays_the_stop_but_never_loses_it():
    port = Port()
    ka = KeepAliveThread(port.write, period=0.002)
    try:
        port.refuse = [TimeoutError()] * 3                     # the next three writes fail
        ka.stop_now()
        assert eventually(lambda: "Stop" in _kinds(port.frames()))
        assert port.refuse == [] and ka.alive                  # tried again, still running
    finally:
        ka.close()
    assert _kinds(port.frames()) == ["Stop"]


def test_a_port_that_is_gone_ends_the_thread_and_start_says_no_ping_went_out():
    port = Port()
    port.refuse = [OSError("the cable was pulled")] * 100
    ka = KeepAliveThread(port.write, period=0.002)
    try:
        assert not ka.start(timeout=10.0)                      # its first PING fails: it ends
        assert not ka.alive and port.frames() == []
    finally:
        ka.close()


# ------------------------------------------------------------------ Linux's process
needs_fork = pytest.mark.skipif(not keepalive.FORKS, reason="the keep-alive process is Linux's")


@pytest.fixture
def pair():
    board, host = socket.socketpair()
    board.settimeout(0.05)
    yield board, host
    board.close()
    host.close()


def _read(sock: socket.socket, reader: p.FrameReader, frames: list) -> list:
    try:
        frames += reader.feed(sock.recv(65536))
    except TimeoutError:
        pass
    return frames


@needs_fork
def test_the_process_pings_on_the_ports_descriptor_and_stops_at_once(pair):
    board_end, host_end = pair
    ka = KeepAlive(host_end.fileno(), period=0.002)
    frames, reader = [], p.FrameReader()
    try:
        assert ka.pid is not None and ka.pid != os.getpid() and ka.alive
        assert ka.start(timeout=10.0)
        assert eventually(lambda: _kinds(_read(board_end, reader, frames)).count("Ping") >= 3)
        ka.stop_now()
        assert eventually(lambda: "Stop" in _kinds(_read(board_end, reader, frames)))
    finally:
        ka.close()
    assert not ka.alive and ka.pid is None
    ka.close()                                                 # twice: no error
    pings = [f.token for f in frames if isinstance(f, p.Ping)]
    assert pings == list(range(1, len(pings) + 1))


@needs_fork
def test_the_process_ends_by_itself_when_the_port_is_gone():
    """The port is a pipe to a process of its own (as a board's is its own): when that ends,
    the keep-alive's next write fails and it ends, and a start says no PING went out."""
    board = subprocess.Popen(["cat"], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
    ka = KeepAlive(board.stdin.fileno(), period=0.002)
    try:
        assert ka.start(timeout=10.0)
        board.kill()
        board.wait()
        assert eventually(lambda: not ka.alive, timeout=10.0)
        assert not ka.start(timeout=1.0)
    finally:
        ka.close()
        board.stdin.close()


def test_each_port_gets_the_keepalive_its_os_has(pair):
    class NoDescriptor:
        def fileno(self):
            raise OSError("a socket:// port has none")

    for port in (object(), NoDescriptor()):
        thread = for_port(port, Port().write, 0.02)
        try:
            assert isinstance(thread, KeepAliveThread) and thread.pid is None
        finally:
            thread.close()
    _, host_end = pair
    chosen = for_port(host_end, Port().write, 0.02)
    try:
        assert isinstance(chosen, KeepAlive if keepalive.FORKS else KeepAliveThread)
    finally:
        chosen.close()
