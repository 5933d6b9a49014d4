"""The real Arduino sketch, in a simulated ATmega328P, behind a pseudo-terminal.

:class:`AvrSimRig` runs ``firmware/build/labkit_avr_board`` (``firmware/sim/avr_board.c``):
simavr executing the Uno build of ``firmware/sketch/labkit_rig/labkit_rig.ino`` at 16 MHz,
paced to the wall clock, with its UART on a pty, the H-bridge PWM on pins 6/5 driving a
first-order motor (K = 33 rad/s/V, τ = 20 ms, as :mod:`labkit.rig.firmware`) and the
motor's tachometer voltage on A0. The host talks to the compiled sketch exactly as to a
board::

    with AvrSimRig() as board:
        rig = labkit.rig.Rig(board.port, board=board)

Unlike :class:`~labkit.rig.firmware.FirmwareRig` (the portable core compiled for the host)
this runs the AVR build: the Arduino core's HardwareSerial with its 64-byte buffers, the
UART at the sketch's baud rate, Timer1's tick interrupt, ``analogRead`` and ``analogWrite``,
soft floats. The measured speed is quantised by the 10-bit ADC (5 V / 1023 × 100 rad/s/V
≈ 0.49 rad/s a count) and cannot go below 0 (the tachometer has no offset, see the sketch).

Builds on demand: ``make -C firmware sketch-uno`` (gcc-avr, avr-libc, arduino-core-avr)
and ``make -C firmware avr-sim`` (simavr, libsimavr-dev), when missing or older than their
sources. On exit the simulator writes one line of statistics (simulated MHz, tick rate,
tick-ISR duration, bytes each way), which :attr:`AvrSimRig.stats` parses.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from ._process import FIRMWARE_DIR, PtyProcessBoard, make

__all__ = ["AvrSimRig", "build", "missing_tools"]

SIMAVR_HEADER = Path("/usr/include/simavr/sim_avr.h")
ARDUINO_CORE = Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino")
STATS_PREFIX = "avr-sim stats:"


def missing_tools() -> list[str]:
    """What is missing to build and run the simulated Uno, each saying how to install it;
    empty if nothing is.

    Returns
    -------
    list of str
        One message per missing tool set (make/C compiler, AVR toolchain and Arduino core,
        simavr), with the ``apt-get install`` line to fix it.
    """
    missing = []
    if shutil.which("make") is None or shutil.which(os.environ.get("CC", "cc")) is None:
        missing.append("make or a C compiler not installed: apt-get install make gcc")
    if shutil.which("avr-g++") is None or not ARDUINO_CORE.is_dir():
        missing.append("AVR toolchain or Arduino core not installed: "
                       "apt-get install gcc-avr avr-libc arduino-core-avr")
    if not SIMAVR_HEADER.is_file():
        missing.append("simavr not installed: apt-get install simavr libsimavr-dev")
    return missing


def build(build_dir: Path | None = None) -> tuple[Path, Path]:
    """Build the Uno sketch and the simulator if missing or stale; returns
    ``(simulator, elf)``. Raises :class:`RuntimeError` naming what to install if a tool is
    missing, or with make's output if a build fails.

    Parameters
    ----------
    build_dir : path, optional
        Where make puts its products (``BUILD=``); ``firmware/build`` by default.

    Returns
    -------
    (Path, Path)
        The simulator ``build_dir/labkit_avr_board`` and the sketch
        ``build_dir/uno/labkit_rig.elf``.

    Raises
    ------
    RuntimeError
        If a tool is missing (:func:`missing_tools`, checked even when nothing needs
        building) or a build fails.
    """
    missing = missing_tools()
    if missing:
        raise RuntimeError("cannot build the simulated Uno: " + "; ".join(missing))
    build_dir = Path(build_dir or FIRMWARE_DIR / "build")
    simulator = build_dir / "labkit_avr_board"
    elf = build_dir / "uno" / "labkit_rig.elf"
    sketch_sources = [FIRMWARE_DIR / "sketch" / "labkit_rig" / "labkit_rig.ino",
                      *(FIRMWARE_DIR / "core").glob("*.[ch]*")]
    make("sketch-uno", elf, sketch_sources, build_dir)
    make("avr-sim", simulator, [FIRMWARE_DIR / "sim" / "avr_board.c"], build_dir)
    return simulator, elf


class AvrSimRig(PtyProcessBoard):
    """The Uno sketch in simavr on a pty (see the module docstring). A context manager,
    like :class:`~labkit.rig.firmware.FirmwareRig`: ``.port`` is the pty to connect to.

    Parameters
    ----------
    simulator, elf : path, optional
        ``firmware/build/labkit_avr_board`` and ``firmware/build/uno/labkit_rig.elf`` by
        default (both built if needed).
    free_run : bool
        Do not pace simulated time to the wall clock (``--free-run``): for measuring the
        simulator's top speed, not for talking to the board.
    """

    NEEDS = "make, a C compiler, gcc-avr, avr-libc, arduino-core-avr and simavr"

    def __init__(self, simulator: str | os.PathLike | None = None,
                 elf: str | os.PathLike | None = None, *, free_run: bool = False) -> None:
        if (simulator is None) != (elf is None):
            raise ValueError("AvrSimRig: give both simulator and elf, or neither")
        super().__init__()
        self.simulator = Path(simulator) if simulator else None
        self.elf = Path(elf) if elf else None
        self.free_run = free_run

    def _prepare(self) -> None:
        if self.simulator is None:
            self.simulator, self.elf = build()

    def _command(self, master_fd: int) -> list[str]:
        return [str(self.simulator), *(["--free-run"] if self.free_run else []),
                str(self.elf), str(master_fd)]

    @property
    def stats(self) -> dict[str, float]:
        """The simulator's exit statistics (after :meth:`stop`): ``sim_s``, ``wall_s``
        (seconds), ``sim_mhz``, ``realtime_pct``, ``ticks``, ``tick_hz``, ``tick_min_us``,
        ``tick_max_us`` (Timer1 tick ISR period), ``isr_mean_us``, ``isr_max_us``,
        ``cpu_in_tick_isr_pct``, ``bytes_to_host``, ``bytes_from_host``, ``max_rx_queue``,
        ``tx_overflowed``. Empty if the simulator wrote none (it was killed)."""
        for line in self.log.splitlines():
            if line.startswith(STATS_PREFIX):
                fields = (item.split("=", 1) for item in line[len(STATS_PREFIX):].split())
                return {key: float(value) for key, value in fields}
        return {}
