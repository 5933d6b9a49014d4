"""A simulated board that is a child process behind a pseudo-terminal, and its build.

:class:`~labkit.rig.firmware.FirmwareRig` (the C++ core compiled for the host) and
:class:`~labkit.rig.avrsim.AvrSimRig` (the Uno sketch in simavr) differ only in the
command they run; the pty, the process's life and its log are here once. Ptys are POSIX's
(Linux, macOS): on a system without them (Windows) :meth:`PtyProcessBoard.start` raises a
:class:`~labkit.errors.RigError` saying so, and ``connect("virtual")`` works everywhere.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from abc import ABC, abstractmethod
from pathlib import Path

from .._base.filelock import lock_exclusive
from ..errors import RigError

FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware"
"""The ``firmware/`` directory of this repository."""


def stale(product: Path, sources: list[Path]) -> bool:
    """Whether ``product`` is missing or older than any of ``sources``."""
    return not product.exists() or any(product.stat().st_mtime < s.stat().st_mtime
                                       for s in sources)


def make(target: str, product: Path, sources: list[Path], build_dir: Path) -> Path:
    """``make -C firmware TARGET BUILD=build_dir`` if ``product`` is stale; returns it.
    Raises :class:`RuntimeError` with make's output if the build fails.

    One build at a time per ``build_dir`` (a lock file there): two processes that need the
    board at once — two notebooks, two test workers — would otherwise both write it, and one
    could run a half-written executable.
    """
    if not stale(product, sources):
        return product
    build_dir.mkdir(parents=True, exist_ok=True)
    with open(build_dir / ".build.lock", "w") as lock:
        lock_exclusive(lock)  # released when the file closes
        if stale(product, sources):       # another process may have built it meanwhile
            args = ["make", "-C", str(FIRMWARE_DIR), target, f"BUILD={build_dir}"]
            result = subprocess.run(args, capture_output=True, text=True)
            if result.returncode != 0 or not product.exists():
                raise RuntimeError(f"{' '.join(args)} failed:\n{result.stdout}{result.stderr}")
    return product


class PtyProcessBoard(ABC):
    """A board process whose serial port is a pty: ``.port`` is the device to connect to.

    Subclasses give :meth:`_command` (the argv, told the pty master's file descriptor)
    and may build in :meth:`_prepare`. A context manager; :meth:`stop` is idempotent and
    leaves the process's exit status in ``returncode`` and its stderr in ``log``.
    """

    NEEDS = "make and a C++ compiler"
    """What the board needs besides a pty, for the message where there is none."""

    def __init__(self) -> None:
        self.returncode: int | None = None
        self.port: str | None = None
        self.process: subprocess.Popen | None = None
        self.log = ""              # the process's stderr, after stop()
        self._slave: int | None = None
        self._stderr = None

    def _prepare(self) -> None:  # noqa: B027 — a hook with a default: build nothing
        """Build what :meth:`_command` runs (default: nothing)."""

    @abstractmethod
    def _command(self, master_fd: int) -> list[str]:
        """The board's argv, given the pty master's file descriptor it inherits."""

    def start(self):
        """Build if needed, open the pty and start the board (it sends INFO at boot).

        Returns
        -------
        PtyProcessBoard
            The board itself, running (as it was, if it already ran); ``.port`` is set.

        Raises
        ------
        RigError
            On a system without pseudo-terminals (Windows).
        """
        if self.process is not None:
            return self
        if not hasattr(os, "openpty"):
            raise RigError(f"{type(self).__name__} runs the board behind a pseudo-terminal, "
                           f"which this system ({sys.platform}) does not have: it needs Linux "
                           f"or macOS, with {self.NEEDS}. connect('virtual') works on every "
                           "OS")
        import tty  # POSIX only, as ptys are

        self._prepare()
        master, slave = os.openpty()
        self._stderr = tempfile.TemporaryFile(mode="w+", prefix="labkit-board-")
        try:
            tty.setraw(slave)  # before the host opens it: no echo, no line discipline
            self.port = os.ttyname(slave)
            self.process = subprocess.Popen(self._command(master), pass_fds=(master,),
                                            stdin=subprocess.DEVNULL,
                                            stdout=subprocess.DEVNULL, stderr=self._stderr)
        except BaseException:
            os.close(slave)
            self._stderr.close()
            self._stderr = None
            raise
        finally:
            os.close(master)  # the child holds its own copy
        # Keep the slave open while we run, so the board never reads EIO between the
        # host's opens; closing it on stop() is what the board sees as "unplugged".
        self._slave = slave
        return self

    def stderr_text(self) -> str:
        """What the board has written to stderr so far (while it runs, too).

        Returns
        -------
        str
            The text so far (undecodable bytes replaced); ``log`` once stopped.
        """
        if self._stderr is None:
            return self.log
        fd = self._stderr.fileno()
        size = os.fstat(fd).st_size
        return os.pread(fd, size, 0).decode("utf-8", "replace")  # pread: offset untouched

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def stop(self) -> None:
        """Stop the board (SIGTERM, then SIGKILL after 2 s), close the pty, keep its log."""
        proc, self.process = self.process, None
        if proc is not None:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=2.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            self.returncode = proc.returncode
        if self._slave is not None:
            fd, self._slave = self._slave, None
            try:
                os.close(fd)
            except OSError:
                pass
        if self._stderr is not None:
            self._stderr.seek(0)
            self.log = self._stderr.read()
            self._stderr.close()
            self._stderr = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
