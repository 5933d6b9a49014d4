"""labkit.rig._process: a board that is a child process behind a pseudo-terminal, and its
build (the real ones, the C++ core and the simulated Uno, are test_firmware.py's and
test_avrsim.py's; here a few lines of Python play the board)."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import eventually
from labkit.errors import RigError
from labkit.rig import _process
from labkit.rig._process import PtyProcessBoard, make, stale


# ------------------------------------------------------------------ the build
def _at(path: Path, mtime: float) -> Path:
    path.write_text("x")
    os.utime(path, (mtime, mtime))
    return path


def test_a_product_is_stale_when_missing_or_older_than_a_source(tmp_path):
    sources = [_at(tmp_path / "a.cpp", 1000.0), _at(tmp_path / "b.h", 2000.0)]
    product = tmp_path / "board"
    assert stale(product, sources)                            # missing
    _at(product, 2000.0)
    assert not stale(product, sources)                        # as new as the newest source
    os.utime(sources[0], (3000.0, 3000.0))
    assert stale(product, sources)                            # a source edited since


def test_make_runs_nothing_for_a_product_that_is_current(tmp_path, monkeypatch):
    def no_make(*args, **kwargs):
        raise AssertionError("make ran for a current product")

    monkeypatch.setattr(subprocess, "run", no_make)
    product = _at(tmp_path / "board", 2000.0)
    assert make("host", product, [_at(tmp_path / "a.cpp", 1000.0)], tmp_path / "build") == \
        product
    assert not (tmp_path / "build").exists()


@pytest.mark.parametrize("returncode, makes_it", [(2, False), (0, False)],
                         ids=["make fails", "make says nothing was wrong but made nothing"])
def test_a_failed_build_says_what_make_said(tmp_path, monkeypatch, returncode, makes_it):
    ran = []

    def fake_make(args, **kwargs):
        ran.append(args)
        return subprocess.CompletedProcess(args, returncode, stdout="g++: error: no input\n",
                                           stderr="make: *** [host] Error 1\n")

    monkeypatch.setattr(subprocess, "run", fake_make)
    build = tmp_path / "build"
    with pytest.raises(RuntimeError, match=r"make -C .*firmware host BUILD=.*build failed:\n"
                                           r"g\+\+: error: no input\nmake: \*\*\* \[host\]"):
        make("host", build / "board", [_at(tmp_path / "a.cpp", 1000.0)], build)
    assert len(ran) == 1 and ran[0][:2] == ["make", "-C"]
    assert ran[0][2] == str(_process.FIRMWARE_DIR) and (build / ".build.lock").exists()


# ------------------------------------------------------------------ the board process
class EchoBoard(PtyProcessBoard):
    """A board that says hello on stderr, reads five bytes and sends them back upper-case."""

    NEEDS = "Python"

    def __init__(self, code: str | None = None) -> None:
        super().__init__()
        self.prepared = 0
        self.code = code

    def _prepare(self) -> None:
        self.prepared += 1

    def _command(self, master_fd: int) -> list[str]:
        code = self.code or (f"import os\nos.write(2, b'board up\\n')\n"
                             f"data = b''\n"
                             f"while len(data) < 5:\n"
                             f"    data += os.read({master_fd}, 5 - len(data))\n"
                             f"os.write({master_fd}, data.upper())\n")
        return [sys.executable, "-S", "-c", code]


needs_pty = pytest.mark.skipif(not hasattr(os, "openpty"), reason="no pseudo-terminals here")


def _read(fd: int, n: int, timeout: float = 30.0) -> bytes:
    """Up to ``n`` bytes from ``fd``, what came within ``timeout`` s."""
    data = b""
    while len(data) < n and select.select([fd], [], [], timeout)[0]:
        data += os.read(fd, n - len(data))
    return data


@needs_pty
def test_the_board_is_a_raw_pty_the_host_opens_as_its_port():
    board = EchoBoard()
    with board:
        assert board.running and board.prepared == 1 and os.path.exists(board.port)
        assert board.start() is board and board.prepared == 1    # started once only
        fd = os.open(board.port, os.O_RDWR | os.O_NOCTTY)
        try:
            os.write(fd, b"ab\0c\n")                  # raw: no echo, the 0 and \n untouched
            assert _read(fd, 5) == b"AB\0C\n"
        finally:
            os.close(fd)
        board.process.wait(timeout=30)
        assert "board up" in board.stderr_text()
    assert board.returncode == 0 and board.log == "board up\n" and not board.running
    board.stop()                                              # twice: no error
    assert board.log == "board up\n"


@needs_pty
def test_a_board_that_ignores_sigterm_is_killed_and_its_log_kept():
    """stop() waits 2 s after SIGTERM, then SIGKILLs: a hung board never hangs the host."""
    board = EchoBoard(code="import signal, sys, time\n"
                           "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
                           "sys.stderr.write('ignoring SIGTERM\\n')\nsys.stderr.flush()\n"
                           "time.sleep(60)\n")
    board.start()
    try:
        assert eventually(lambda: "ignoring SIGTERM" in board.stderr_text(), timeout=30)
    finally:
        board.stop()
    assert board.returncode == -signal.SIGKILL and board.log == "ignoring SIGTERM\n"


def test_without_pseudo_terminals_the_message_says_what_works_instead(monkeypatch):
    monkeypatch.delattr(os, "openpty", raising=False)
    board = EchoBoard()
    with pytest.raises(RigError, match=r"EchoBoard runs the board behind a pseudo-terminal, "
                                       r"which this system \(\w+\) does not have: it needs "
                                       r"Linux or macOS, with Python. connect\('virtual'\) "
                                       r"works on every OS"):
        board.start()
    assert board.process is None and board.prepared == 0      # nothing built, nothing run


@needs_pty
def test_a_board_that_cannot_be_started_leaves_no_descriptor_open(tmp_path):
    class Missing(EchoBoard):
        def _command(self, master_fd):
            return [str(tmp_path / "no-such-board")]

    def open_fds() -> int:
        return len(os.listdir("/proc/self/fd")) if os.path.isdir("/proc/self/fd") else 0

    before = open_fds()
    board = Missing()
    with pytest.raises(FileNotFoundError):
        board.start()
    assert board.process is None and not board.running
    assert open_fds() == before                               # pty ends and log closed
    board.stop()
