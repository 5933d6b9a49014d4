"""labkit.rig.board_server: the virtual board's process, one host at a time on its socket,
ending when its host is gone or the cable is pulled."""

from __future__ import annotations

import contextlib
import select
import socket
import struct
import threading
import time

import pytest

from conftest import eventually
from labkit.rig import protocol as p
from labkit.rig.board import Board
from labkit.rig.board_server import _Link, _run
from labkit.rig.virtual import VirtualRig


def test_a_host_gone_without_clean_up_leaves_its_board_to_end_cleanly():
    """os._exit with the motor on: the board's process notices its host is gone (its
    parent's pid, while the keep-alive child still holds the stdin pipe; then EOF) and ends
    without an error — a reader thread blocked on stdin once made it abort at shutdown."""
    import subprocess
    import sys
    from pathlib import Path

    script = ("import os, time\n"
              "from labkit.rig import connect, protocol as p\n"
              "rig = connect('virtual')\n"
              "rig.set_mode(p.MODE_OPEN_LOOP)\n"
              "rig.set_voltage(3.0)\n"
              "print(rig.board._process.pid, flush=True)\n"
              "time.sleep(0.3)\n"
              "os._exit(0)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    pid = int(done.stdout.split()[0])

    def gone() -> bool:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return True
        return stat.rsplit(")", 1)[1].split()[0] == "Z"
    assert eventually(gone, timeout=20), "the board outlived its host"
    assert "Fatal Python error" not in done.stderr and "Traceback" not in done.stderr, \
        done.stderr


# ------------------------------------------------------------------ the cable, in this process
# The board's end of the link (_Link) and its loop (_run) driven here: a Board with the
# settings of an unstarted VirtualRig, a real socket on 127.0.0.1, no process.


def _board(**settings) -> Board:
    return Board(VirtualRig(**settings))


def _frames_from(sock: socket.socket, want, timeout: float = 5.0) -> list:
    """Frames read from ``sock`` until one of them satisfies ``want`` (or the time is up)."""
    reader, got = p.FrameReader(), []
    sock.settimeout(0.05)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            data = sock.recv(4096)
        except TimeoutError:
            continue
        if not data:
            break
        got += reader.feed(data)
        if any(want(f) for f in got):
            break
    return got


def _closed_by_the_board(sock: socket.socket, timeout: float = 5.0) -> bool:
    sock.settimeout(timeout)
    try:
        return sock.recv(1) == b""
    except ConnectionResetError:
        return True
    except TimeoutError:
        return False


def _serve(link: _Link, board: Board) -> bool:
    """Service the link as the board's loop does (without ticking) until the board has
    handled a frame from its host and the link has taken its answer."""
    board.last_command_at = -1.0                       # receive() stamps it with now = 0

    def step() -> bool:
        link.service(board, 0.0)
        link.flush(board)
        return board.last_command_at == 0.0 and not board.out
    return eventually(step)


@pytest.fixture
def link():
    link = _Link()
    yield link
    link.close()


def test_one_host_at_a_time_a_second_is_closed_before_a_word(link):
    board = _board()
    first = socket.create_connection(("127.0.0.1", link.port))
    second = None
    try:
        first.sendall(p.encode(p.Hello()))
        assert _serve(link, board)
        assert any(isinstance(f, p.Info) for f in _frames_from(first, lambda f: True))
        second = socket.create_connection(("127.0.0.1", link.port))
        second.sendall(p.encode(p.Ping(token=7)))     # the intruder's frame is never read
        link.accept(board)
        assert _closed_by_the_board(second)
        first.sendall(p.encode(p.Ping(token=42)))
        assert _serve(link, board)
        pongs = [f.token for f in _frames_from(first, lambda f: isinstance(f, p.Pong))
                 if isinstance(f, p.Pong)]
        assert pongs == [42]
    finally:
        first.close()
        if second is not None:
            second.close()


def test_the_next_host_is_taken_though_the_last_ones_goodbye_is_not_yet_read(link):
    """A host that closes and reconnects at once: its EOF and the new connection wait side by
    side, and the newcomer is the next host, not a second one refused."""
    board = _board()
    first = socket.create_connection(("127.0.0.1", link.port))
    link.accept(board)
    assert link.conn is not None
    old = link.conn
    first.close()
    second = socket.create_connection(("127.0.0.1", link.port))
    try:
        # both wait: the old connection's EOF and the new one in the listener's queue
        assert eventually(lambda: select.select([old, link.listener], [], [], 0)[0] ==
                          [old, link.listener])
        link.accept(board)
        assert link.conn is not None and link.conn is not old
        second.sendall(p.encode(p.Hello()))
        assert _serve(link, board) and board.rx_bad == 0
        assert any(isinstance(f, p.Info) for f in _frames_from(second, lambda f: True))
    finally:
        second.close()


def test_a_host_that_dies_mid_frame_leaves_the_board_ready_for_the_next(link):
    """Reset by its peer in the middle of a frame: the board drops the connection, forgets the
    half frame, and the next host's frames decode."""
    board = _board()
    dying = socket.create_connection(("127.0.0.1", link.port))
    link.accept(board)
    dying.sendall(p.encode(p.SetVoltage(volts=6.0))[:4])      # half a frame
    assert eventually(lambda: link.service(board, 0.0) or len(board._reader._buf) == 4)
    dying.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    dying.close()                                             # RST: a host that died
    assert eventually(lambda: link.service(board, 0.0) or link.conn is None)
    board.out += p.encode(p.Pong(token=1))                    # sent to nobody: gone
    link.flush(board)
    assert board.out == bytearray()
    nxt = socket.create_connection(("127.0.0.1", link.port))
    try:
        nxt.sendall(p.encode(p.Ping(token=5)))
        assert _serve(link, board) and board.rx_bad == 0
        assert [f.token for f in _frames_from(nxt, lambda f: isinstance(f, p.Pong))] == [5]
    finally:
        nxt.close()


# ------------------------------------------------------------------ the loop, in a thread
@contextlib.contextmanager
def _running(board: Board, rig_settings: dict):
    rig = VirtualRig(**rig_settings)
    link, stopping = _Link(), threading.Event()
    board.boot()
    loop = threading.Thread(target=_run, args=(board, link, rig, stopping, lambda: False),
                            daemon=True)
    loop.start()
    try:
        yield link, loop
    finally:
        stopping.set()
        loop.join(10.0)
        link.close()


def test_a_pulled_cable_closes_the_link_and_ends_the_board():
    board = _board(speed=5)
    with _running(board, {"speed": 5}) as (link, loop):
        host = socket.create_connection(("127.0.0.1", link.port))
        try:
            host.sendall(p.encode(p.Hello()))
            assert any(isinstance(f, p.Info) for f in _frames_from(host, lambda f: True))
            assert eventually(lambda: board.ticks > 10)     # it ticks
            board.shared.request_unplug()
            loop.join(10.0)
            assert not loop.is_alive() and board.unplugged
            assert _closed_by_the_board(host)
            with pytest.raises(OSError):                    # nobody listens any more
                socket.create_connection(("127.0.0.1", link.port), timeout=2).close()
        finally:
            host.close()


def test_a_board_that_reports_a_zero_tick_rate_answers_and_never_ticks():
    board = _board(tick_hz=0)
    with _running(board, {"tick_hz": 0}) as (link, loop):
        host = socket.create_connection(("127.0.0.1", link.port))
        try:
            host.sendall(p.encode(p.Hello()))
            infos = [f for f in _frames_from(host, lambda f: isinstance(f, p.Info))
                     if isinstance(f, p.Info)]
            assert infos and infos[-1].tick_hz == 0
            assert board.ticks == 0 and loop.is_alive()
        finally:
            host.close()
