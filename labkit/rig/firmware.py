"""The firmware core itself behind a pseudo-terminal: firmware-in-the-loop.

:class:`FirmwareRig` runs ``firmware/build/labkit_board_host`` — the portable C++ core of
``firmware/core`` compiled for the host, with a first-order plant (K = 33 rad/s/V,
τ = 20 ms) in place of the motor (``firmware/host/board_main.cpp``) — on a pty, so the
host talks to the real firmware logic exactly as to a board::

    with FirmwareRig() as board:
        rig = labkit.rig.connect(board.port)

or simply ``labkit.rig.connect("firmware")``. The executable is built with
``make -C firmware host-board`` (g++) when it is missing or older than its sources.

Fault injection, as on the :class:`~labkit.rig.virtual.VirtualRig`: ``corrupt`` (the
probability that each byte the board sends is replaced by a random one, seeded by
``seed``) and ``unplug_after`` (seconds of board time after which the board closes its end
of the pty and exits, like a pulled USB cable), e.g.
``connect("firmware", corrupt=0.01, seed=1)``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tty
from pathlib import Path

__all__ = ["FirmwareRig", "FIRMWARE_DIR", "build"]

FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware"
"""The ``firmware/`` directory of this repository."""


def _sources() -> list[Path]:
    return [FIRMWARE_DIR / "host" / "board_main.cpp", *(FIRMWARE_DIR / "core").glob("*.[ch]*")]


def build(executable: Path | None = None) -> Path:
    """Build the host board with ``make -C firmware host-board`` if it is missing or stale;
    returns its path. Raises :class:`RuntimeError` if make/g++ is missing or fails."""
    executable = Path(executable or FIRMWARE_DIR / "build" / "labkit_board_host")
    if executable.exists() and all(executable.stat().st_mtime >= s.stat().st_mtime
                                   for s in _sources()):
        return executable
    if shutil.which("make") is None or shutil.which(os.environ.get("CXX", "g++")) is None:
        raise RuntimeError("building the host firmware needs make and g++")
    args = ["make", "-C", str(FIRMWARE_DIR), "host-board",
            f"BUILD={executable.parent}"]
    result = subprocess.run(args, capture_output=True, text=True)
    if result.returncode != 0 or not executable.exists():
        raise RuntimeError(f"{' '.join(args)} failed:\n{result.stdout}{result.stderr}")
    return executable


class FirmwareRig:
    """The host-compiled firmware on a pty (see the module docstring). A context manager,
    like :class:`~labkit.rig.virtual.VirtualRig`: ``.port`` is the pty to connect to.

    Parameters
    ----------
    executable : path, optional
        The host board; ``firmware/build/labkit_board_host`` (built if needed) by default.
    corrupt : float
        Probability in [0, 1) that each byte the board sends is replaced by a random byte
        (``--corrupt``).
    seed : int
        Seed of the corruption (``--seed``), >= 0.
    unplug_after : float, optional
        Seconds of board time after which the board closes the pty and exits
        (``--unplug-after``); never by default.
    """

    def __init__(self, executable: str | os.PathLike | None = None, *, corrupt: float = 0.0,
                 seed: int = 1, unplug_after: float | None = None) -> None:
        if not (isinstance(corrupt, int | float) and 0 <= corrupt < 1):
            raise ValueError(f"FirmwareRig: corrupt must be a probability in [0, 1), "
                             f"got {corrupt!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"FirmwareRig: seed must be an integer >= 0, got {seed!r}")
        if unplug_after is not None and not (isinstance(unplug_after, int | float)
                                             and unplug_after >= 0):
            raise ValueError(f"FirmwareRig: unplug_after must be >= 0 s or None, "
                             f"got {unplug_after!r}")
        self.executable = Path(executable) if executable else None
        self.corrupt, self.seed, self.unplug_after = float(corrupt), seed, unplug_after
        self.returncode: int | None = None
        self.port: str | None = None
        self.process: subprocess.Popen | None = None
        self._slave: int | None = None

    def start(self) -> FirmwareRig:
        """Build if needed, open the pty and start the board (it sends INFO at boot)."""
        if self.process is not None:
            return self
        exe = build(self.executable)
        master, slave = os.openpty()
        try:
            tty.setraw(slave)  # before the host opens it: no echo, no line discipline
            self.port = os.ttyname(slave)
            self.process = subprocess.Popen([str(exe), *self._fault_args(), str(master)],
                                            pass_fds=(master,), stdin=subprocess.DEVNULL)
        except BaseException:
            os.close(slave)
            raise
        finally:
            os.close(master)  # the child holds its own copy
        # Keep the slave open while we run, so the board never reads EIO between the
        # host's opens; closing it on stop() is what the board sees as "unplugged".
        self._slave = slave
        return self

    def _fault_args(self) -> list[str]:
        args = []
        if self.corrupt:
            args += ["--corrupt", repr(self.corrupt), "--seed", str(self.seed)]
        if self.unplug_after is not None:
            args += ["--unplug-after", repr(float(self.unplug_after))]
        return args

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def stop(self) -> None:
        """Stop the board (SIGTERM, then SIGKILL after 2 s) and close the pty (idempotent)."""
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

    def __enter__(self) -> FirmwareRig:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
