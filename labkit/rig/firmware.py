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
from pathlib import Path

from ._process import FIRMWARE_DIR, PtyProcessBoard, make, stale

__all__ = ["FirmwareRig", "FIRMWARE_DIR", "build"]


def _sources() -> list[Path]:
    return [FIRMWARE_DIR / "host" / "board_main.cpp", *(FIRMWARE_DIR / "core").glob("*.[ch]*")]


def build(executable: Path | None = None) -> Path:
    """Build the host board with ``make -C firmware host-board`` if it is missing or stale;
    returns its path. Raises :class:`RuntimeError` if make/g++ is missing or fails.

    Parameters
    ----------
    executable : path, optional
        The executable to build; ``firmware/build/labkit_board_host`` by default. Make
        builds into its directory (``BUILD=``).

    Returns
    -------
    Path
        The executable, up to date with ``firmware/host`` and ``firmware/core``.

    Raises
    ------
    RuntimeError
        If it must be built and make or g++ (``$CXX``) is missing, or the build fails.
    """
    executable = Path(executable or FIRMWARE_DIR / "build" / "labkit_board_host")
    if not stale(executable, _sources()):
        return executable
    if shutil.which("make") is None or shutil.which(os.environ.get("CXX", "g++")) is None:
        raise RuntimeError("building the host firmware needs make and g++ ($CXX): apt-get "
                           "install make g++ (macOS: xcode-select --install)")
    return make("host-board", executable, _sources(), executable.parent)


class FirmwareRig(PtyProcessBoard):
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
    log_output : bool
        Log every change of the applied output (``--log-output``): :attr:`output_log`.
    """

    NEEDS = "make and g++"

    def __init__(self, executable: str | os.PathLike | None = None, *, corrupt: float = 0.0,
                 seed: int = 1, unplug_after: float | None = None,
                 log_output: bool = False) -> None:
        if not (isinstance(corrupt, int | float) and 0 <= corrupt < 1):
            raise ValueError(f"FirmwareRig: corrupt must be a probability in [0, 1), "
                             f"got {corrupt!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"FirmwareRig: seed must be an integer >= 0, got {seed!r}")
        if unplug_after is not None and not (isinstance(unplug_after, int | float)
                                             and unplug_after >= 0):
            raise ValueError(f"FirmwareRig: unplug_after must be >= 0 s or None, "
                             f"got {unplug_after!r}")
        super().__init__()
        self.executable = Path(executable) if executable else None
        self.corrupt, self.seed, self.unplug_after = float(corrupt), seed, unplug_after
        self.log_output = bool(log_output)

    @property
    def output_log(self) -> list[tuple[float, float]]:
        """(time.monotonic() s, applied V) at every change of the output (``log_output``)."""
        out = []
        for line in self.stderr_text().splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[0] == "OUT":
                out.append((int(parts[1]) * 1e-9, float(parts[2])))
        return out

    def _prepare(self) -> None:
        self.executable = build(self.executable)

    def _command(self, master_fd: int) -> list[str]:
        return [str(self.executable), *self._fault_args(), str(master_fd)]

    def _fault_args(self) -> list[str]:
        args = []
        if self.corrupt:
            args += ["--corrupt", repr(self.corrupt), "--seed", str(self.seed)]
        if self.unplug_after is not None:
            args += ["--unplug-after", repr(float(self.unplug_after))]
        if self.log_output:
            args.append("--log-output")
        return args
