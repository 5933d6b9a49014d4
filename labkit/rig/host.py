"""The host side of the rig link: :func:`connect` and :class:`Rig` (see ``firmware/PROTOCOL.md``).

A background reader thread decodes every frame as it arrives (counting lost frames by
``seq`` and rejected ones); a keep-alive thread sends PING every 50 ms so the board's
200 ms watchdog fires only when the host is really gone. Experiments (step, pseudo-random,
on-board PID, on-board relay) record SAMPLE frames by board time and, given ``path``,
write each row to disk as it arrives. A sample lost on the link keeps its row: NaN in u, y
and r (a missing sample of :mod:`labkit.data`), listed in the dataset's ``lost_rows``; the
recording ends with a :class:`RigWarning` instead of an error. :meth:`Rig.streaming` gives
the raw frames.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import queue
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .. import _validate as check
from ..controllers import PID
from ..data import Dataset, DatasetWriter
from . import protocol as p

__all__ = ["connect", "Rig", "RigError", "RigWarning", "SampleStream", "USB_IDS"]

USB_IDS = {0x2341: "Arduino", 0x1a86: "CH340", 0x0403: "FTDI"}
"""USB vendor IDs that ``connect("auto")`` accepts."""

FIRMWARE_HINT = ("flash the labkit firmware in firmware/ of this repository "
                 f"(protocol {p.PROTOCOL_MAJOR}.x)")


class RigError(RuntimeError):
    """The rig cannot be used: not found, wrong firmware, refused command, unplugged."""


class RigWarning(UserWarning):
    """The link misbehaved but the recording was kept (e.g. samples lost on the way)."""


def connect(port: str = "virtual", *, baud: int = 500000, timeout: float = 5.0,
            keepalive: float = 0.05, **board_options) -> Rig:
    """Open a rig and shake hands.

    Parameters
    ----------
    port : str
        ``"virtual"`` (start a :class:`~labkit.rig.virtual.VirtualRig` and connect to its pty),
        ``"firmware"`` (the same with :class:`~labkit.rig.firmware.FirmwareRig`, the C++ core),
        ``"avr-sim"`` (the Uno sketch's binary in simavr, :class:`~labkit.rig.avrsim.AvrSimRig`),
        ``"auto"`` (the first board with an Arduino/CH340/FTDI USB vendor ID) or a device
        path such as ``"/dev/ttyACM0"``.
    baud : int
        Link speed (500000 default; 1000000 for CH340/FTDI, 250000 as a fallback).
    timeout : float
        Seconds to keep sending HELLO while the board resets after the port opens.
    keepalive : float
        Seconds between keep-alive PINGs.
    **board_options
        With ``port="virtual"``: passed to :class:`~labkit.rig.virtual.VirtualRig`
        (``speed``, ``seed``, ``corrupt``, ``drop``, ``major``, ``minor``, ``unplug_after``
        …). With ``port="firmware"``: passed to :class:`~labkit.rig.firmware.FirmwareRig`
        (``corrupt``, ``seed``, ``unplug_after``, ``executable``); with ``port="avr-sim"``
        to :class:`~labkit.rig.avrsim.AvrSimRig`. Not allowed otherwise.
    """
    board = None
    if board_options and port not in ("virtual", "firmware", "avr-sim"):
        raise TypeError(f"options {sorted(board_options)} only apply to port='virtual', "
                        f"'firmware' or 'avr-sim', not {port!r}")
    if port == "virtual":
        from .virtual import VirtualRig

        board = VirtualRig(**board_options).start()
        device = board.port
    elif port == "firmware":  # the C++ core compiled for the host (labkit.rig.firmware)
        from .firmware import FirmwareRig

        board = FirmwareRig(**board_options).start()
        device = board.port
    elif port == "avr-sim":  # the Uno sketch's ELF in simavr (labkit.rig.avrsim)
        from .avrsim import AvrSimRig

        board = AvrSimRig(**board_options).start()
        device = board.port
    elif port == "auto":
        device = find_port()
    else:
        device = port
    try:
        return Rig(device, baud=baud, timeout=timeout, keepalive=keepalive, board=board)
    except BaseException:
        if board is not None:
            board.stop()
        raise


def find_port() -> str:
    """The device of the first USB serial port with a known vendor ID (see ``USB_IDS``)."""
    from serial.tools import list_ports

    ports = list(list_ports.comports())
    for info in ports:
        if info.vid in USB_IDS:
            return info.device
    wanted = ", ".join(f"{name} (VID {vid:04x})" for vid, name in USB_IDS.items())
    seen = ", ".join(f"{i.device} ({i.vid:04x}:{i.pid:04x})" if i.vid is not None else i.device
                     for i in ports) or "none"
    raise RigError(f"no rig found: looked for a USB serial port from {wanted}; ports seen: "
                   f"{seen}. Plug the board in, or pass its port, e.g. "
                   "connect('/dev/ttyACM0'), or use connect('virtual').")


class Rig:
    """An open connection to a board (use :func:`connect`). A context manager: leaving it
    always sends STOP and mode off, whatever happened."""

    def __init__(self, device: str, *, baud: int = 500000, timeout: float = 5.0,
                 keepalive: float = 0.05, board=None) -> None:
        import serial

        self.device, self.baud, self.board = device, baud, board
        self.info: p.Info | None = None
        self.lost = 0          # board frames missing by seq
        self.received = 0      # frames decoded
        self.status: p.Status | None = None
        self.flags = 0         # flags of the last SAMPLE/STATUS
        self._reader = p.FrameReader()
        self._seq = itertools.count()
        self._last_seq: int | None = None
        self._write_lock = threading.Lock()
        self._acks: queue.Queue = queue.Queue()
        self._samples: queue.Queue | None = None
        self._info_event = threading.Event()
        self._closing = threading.Event()
        self._error: RigError | None = None
        self._keepalive_period = keepalive
        self._keepalive_on = threading.Event()
        self._keepalive_on.set()
        self._token = 0
        try:
            self._serial = serial.Serial(device, baud, timeout=0.02, write_timeout=1.0)
        except serial.SerialException as exc:
            raise RigError(f"cannot open the rig port {device}: {exc}") from None
        self._serial.reset_input_buffer()
        self._rx = threading.Thread(target=self._read_loop, name="labkit-rig-rx", daemon=True)
        self._rx.start()
        try:
            self._handshake(timeout)
        except BaseException:
            self.close(stop_motor=False)
            raise
        self._ka = threading.Thread(target=self._keepalive_loop, name="labkit-rig-ka",
                                    daemon=True)
        self._ka.start()

    # ------------------------------------------------------------ properties
    @property
    def rejected(self) -> int:
        """Frames from the board rejected (bad COBS, length, CRC or type)."""
        return self._reader.rejected

    @property
    def tick_hz(self) -> int:
        return self.info.tick_hz

    # -------------------------------------------------------------- handshake
    def _handshake(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self._check_error()
            self._send(p.Hello())
            if self._info_event.wait(0.25):
                break
        else:
            raise RigError(f"no answer from a labkit board on {self.device} within {timeout:g} s "
                           f"(sent HELLO at {self.baud} baud): is it the right port and baud? "
                           f"If the board runs other firmware, {FIRMWARE_HINT}.")
        info = self.info
        if info.major != p.PROTOCOL_MAJOR:
            raise RigError(f"the board on {self.device} ({info.name!r}) speaks protocol "
                           f"{info.major}.{info.minor}, but this labkit speaks "
                           f"{p.PROTOCOL_MAJOR}.{p.PROTOCOL_MINOR}: {FIRMWARE_HINT}.")
        # A board that sat unattended since boot has latched its watchdog: start clean.
        self.command(p.ClearWatchdog())

    # ---------------------------------------------------------------- threads
    def _read_loop(self) -> None:
        try:
            while not self._closing.is_set():
                data = self._serial.read(max(1, self._serial.in_waiting))
                if data:
                    for frame in self._reader.feed(data):
                        self._dispatch(frame)
        except Exception as exc:  # noqa: BLE001 — any failure here means the link is gone
            if not self._closing.is_set():
                self._error = RigError(f"the rig on {self.device} stopped answering (unplugged "
                                       f"or reset?): {exc}")
        finally:
            frames = self._samples
            if frames is not None:
                frames.put(None)

    def _dispatch(self, frame) -> None:
        self.received += 1
        if self._last_seq is not None:
            self.lost += (frame.seq - self._last_seq - 1) & 0xFFFF
        self._last_seq = frame.seq
        if isinstance(frame, p.Sample):
            self.flags = frame.flags
            frames = self._samples  # read once: a stream may end between check and put
            if frames is not None:
                frames.put(frame)
        elif isinstance(frame, p.Ack):
            self._acks.put(frame)
        elif isinstance(frame, p.Info):
            self.info = frame
            self._info_event.set()
        elif isinstance(frame, p.Status):
            self.status, self.flags = frame, frame.flags

    def _keepalive_loop(self) -> None:
        while not self._closing.wait(self._keepalive_period):
            if not self._keepalive_on.is_set() or self._error is not None:
                continue
            self._token = (self._token + 1) & 0xFFFFFFFF
            try:
                self._send(p.Ping(token=self._token))
            except RigError:
                return

    def keepalive(self, on: bool) -> None:
        """Turn the keep-alive PINGs on or off (off lets the watchdog fire when idle)."""
        (self._keepalive_on.set if on else self._keepalive_on.clear)()

    # ----------------------------------------------------------------- sending
    def _check_error(self) -> None:
        if self._error is not None:
            raise self._error

    def _send(self, frame) -> None:
        frame = type(frame)(**{**frame.__dict__, "seq": next(self._seq) & 0xFFFF})
        with self._write_lock:
            try:
                self._serial.write(p.encode(frame))
            except Exception as exc:  # noqa: BLE001
                self._error = self._error or RigError(
                    f"cannot write to the rig on {self.device} (unplugged?): {exc}")
                raise self._error from None

    def command(self, frame, *, timeout: float = 0.3, retries: int = 3) -> p.Ack:
        """Send a SET_*/STREAM/CLEAR_WATCHDOG/STOP frame and wait for its ACK (resent if lost)."""
        for _ in range(retries):
            self._check_error()
            self._send(frame)
            deadline = time.monotonic() + timeout
            while (left := deadline - time.monotonic()) > 0:
                try:
                    ack = self._acks.get(timeout=left)
                except queue.Empty:
                    break
                if ack.acked != frame.TYPE:
                    continue
                if ack.status == p.ACK_REFUSED:
                    raise RigError(f"the board refused {type(frame).__name__}: its watchdog "
                                   "tripped (no command for 200 ms) and is latched; call "
                                   "rig.clear_watchdog() first")
                if ack.status != p.ACK_OK:
                    raise RigError(f"the board rejected {frame} as a bad value")
                return ack
        self._check_error()
        raise RigError(f"no ACK for {type(frame).__name__} from the rig on {self.device} "
                       f"after {retries} tries")

    def set_mode(self, mode: int) -> None:
        self.command(p.SetMode(mode=mode))

    def set_voltage(self, volts: float) -> None:
        self.command(p.SetVoltage(volts=float(volts)))

    def set_reference(self, reference: float) -> None:
        self.command(p.SetReference(reference=float(reference)))

    def set_gains(self, pid: PID) -> None:
        """Download a :class:`labkit.PID` (its limits default to ±12 V)."""
        self.command(p.SetGains(kp=pid.kp, ki=pid.ki, kd=pid.kd, N=pid.N or 0.0,
                                u_min=-12.0 if pid.u_min is None else pid.u_min,
                                u_max=12.0 if pid.u_max is None else pid.u_max,
                                anti_windup=1 if pid.anti_windup == "clamp" else 0))

    def stream(self, on: bool = True, decimation: int = 1) -> None:
        self.command(p.Stream(on=int(on), decimation=decimation))

    def clear_watchdog(self) -> None:
        self.command(p.ClearWatchdog())

    def stop(self) -> None:
        """Emergency stop: mode off, motor at 0."""
        self.command(p.Stop())

    # ------------------------------------------------------------- recording
    @contextlib.contextmanager
    def streaming(self, decimation: int = 1) -> Iterator[SampleStream]:
        """Stream the board's raw SAMPLE frames, without recording them.

        >>> with rig.streaming(decimation=1) as frames:          # doctest: +SKIP
        ...     for s in frames.take(1000):                       # one second at 1 kHz
        ...         print(s.time_us, s.u, s.y)

        Parameters
        ----------
        decimation : int
            The board sends every ``decimation``-th tick (1 = every tick, 1000 frames/s at
            1 kHz), 1 … 65535.

        Yields
        ------
        SampleStream
            ``take(n)`` / ``next()`` return :class:`~labkit.rig.protocol.Sample` frames
            (board time in µs, u in V, y and r in the measurement's unit); ``lost`` and
            ``rejected`` count the link errors since the stream began.

        Leaving the block turns the stream off (the motor is left as it is). One stream at
        a time: a recording uses one too.
        """
        decimation = _check_decimation(decimation)
        self._check_error()
        if self._samples is not None:
            raise RigError("the rig is already streaming: one streaming() block or recording "
                           "at a time")
        frames: queue.Queue = queue.Queue()
        self._samples = frames
        try:
            stream = SampleStream(self, frames, decimation)
            self.stream(True, decimation)
            yield stream
        finally:
            self._samples = None
            if self._error is None:
                try:
                    self.command(p.Stream(on=0, decimation=1))
                except RigError:
                    pass

    def _record(self, duration: float, schedule, *, path=None, name: str, description: str,
                decimation: int = 1, live=None, settings: dict | None = None) -> Dataset:
        """Stream for ``duration`` s of board time; ``schedule`` is [(t, callable)] by board
        time from the first sample. Lost samples become NaN rows (see :class:`_Recording`)."""
        self._check_error()
        decimation = _check_decimation(decimation)
        duration = check.positive("duration", duration, where=name)
        dt = decimation / self.tick_hz
        n = int(round(duration / dt)) + 1
        header = self._header(name, description, dt, decimation, settings)
        recording = _Recording(n, dt, header, path=path, live=live, schedule=schedule)
        try:
            with self.streaming(decimation) as frames:
                while not recording.full:
                    recording.add(frames.next())
        except RigError as exc:
            k = recording.k
            where = f"; the {k} samples received are in {path}" if path else ""
            raise RigError(f"{exc} (recording cut short after {k} of {n} samples{where})") \
                from None
        finally:
            recording.close()
            if self._error is None:
                try:
                    self.set_mode(p.MODE_OFF)
                except RigError:
                    pass
        if recording.lost_rows:
            warnings.warn(recording.lost_message(path), RigWarning, stacklevel=3)
        return recording.dataset()

    def _header(self, name: str, description: str, dt: float, decimation: int,
                settings: dict | None) -> dict:
        rig = {"port": self.device, "baud": self.baud, "tick_hz": self.tick_hz,
               "decimation": decimation, "protocol": f"{self.info.major}.{self.info.minor}"}
        rig.update(settings or {})
        return {"labkit-dataset": 1, "name": name, "description": description,
                "sample_time": dt, "units": {"t": "s", "u": "V", "y": "rad/s", "r": "rad/s"},
                "source": f"labkit rig {self.info.name!r} on {self.device}",
                "how": description, "rig": rig, "lost_frames": 0, "lost_rows": []}

    # ----------------------------------------------------------- experiments
    def step_test(self, amplitude: float, duration: float, *, path=None, pre: float = 0.1,
                  decimation: int = 1, live=None) -> Dataset:
        """Open-loop voltage step of ``amplitude`` V at t = ``pre`` s; ``duration`` s in all.

        Every experiment streams its rows to ``path`` (a labkit dataset) as they arrive and
        calls ``live(t, u, y, r)`` with each, e.g. a :class:`labkit.widgets.LivePlot`.
        """
        self.set_voltage(0.0)
        self.set_mode(p.MODE_OPEN_LOOP)
        return self._record(duration, [(pre, lambda: self.set_voltage(amplitude))], path=path,
                            name="step_test", decimation=decimation, live=live,
                            description=f"open-loop step of {amplitude:g} V at {pre:g} s, "
                                        f"{duration:g} s")

    def prbs_test(self, level: float, duration: float, *, hold: float = 0.05,
                  offset: float = 0.0, seed: int = 0, path=None,
                  decimation: int = 1, live=None) -> Dataset:
        """Random ±``level`` V (around ``offset``) held for multiples of ``hold`` s."""
        rng = np.random.default_rng(seed)
        times = np.arange(0.0, duration, hold)
        signs = np.where(rng.random(times.size) < 0.5, -1.0, 1.0)
        self.set_voltage(offset + level * signs[0])
        self.set_mode(p.MODE_OPEN_LOOP)
        schedule = [(t, lambda v=offset + level * s: self.set_voltage(v))
                    for t, s in zip(times[1:], signs[1:], strict=True)]
        return self._record(duration, schedule, path=path, name="prbs_test",
                            decimation=decimation, live=live,
                            description=f"random ±{level:g} V around {offset:g} V, holds of "
                                        f"{hold:g} s (seed {seed}), {duration:g} s")

    def closed_loop_test(self, pid: PID, reference, duration: float, *, path=None,
                         pre: float = 0.0, decimation: int = 1, live=None) -> Dataset:
        """On-board PID: download ``pid`` (SET_GAINS), then follow ``reference`` (rad/s): a
        number (a step at ``pre`` s) or a list of (t, value) steps."""
        if pid.Ts is not None and abs(pid.Ts * self.tick_hz - 1) > 1e-9:
            raise ValueError(f"the board runs the PID at {self.tick_hz} Hz, but pid.Ts = "
                             f"{pid.Ts:g} s")
        steps = [(pre, float(reference))] if np.isscalar(reference) else \
            [(float(t), float(r)) for t, r in reference]
        self.set_gains(pid)
        self.set_reference(0.0)
        self.set_mode(p.MODE_PID)
        schedule = [(t, lambda r=r: self.set_reference(r)) for t, r in steps]
        return self._record(duration, schedule, path=path, name="closed_loop_test",
                            decimation=decimation, live=live,
                            description=f"on-board {pid} following {steps} rad/s, "
                                        f"{duration:g} s")

    def relay_test(self, amplitude: float, reference: float, duration: float, *,
                   hysteresis: float = 0.0, bias: float = 0.0, path=None, decimation: int = 1,
                   live=None) -> Dataset:
        """Relay feedback (Åström–Hägglund) run by the board at its tick rate.

        The board replaces the controller by a hysteresis relay on e = r − y, deciding on
        every tick (1 ms), which a host over USB could not::

            u = bias + amplitude   when e > hysteresis
            u = bias − amplitude   when e < −hysteresis      (between: the last output)

        and the first tick starts high if e >= 0. The loop settles into a limit cycle near
        its phase crossover; :func:`labkit.tuning.relay.relay_from_data` turns the returned
        recording into Ku and Tu. Needs a protocol 1.1 board (mode 3, SET_RELAY).

        Parameters
        ----------
        amplitude : float
            Relay amplitude d (V), > 0. Keep ``bias ± amplitude`` inside the supply (±12 V):
            a clipped relay is no longer the one the describing function assumes.
        reference : float
            The reference r the relay switches about (rad/s, the measurement's unit).
        duration : float
            Length of the recording (s of board time): enough for the transient and at
            least three full periods.
        hysteresis : float
            Hysteresis ε (rad/s), >= 0: a few times the sensor's noise, so that noise
            cannot switch the relay; small against the oscillation's amplitude.
        bias : float
            Constant added to the relay output (V): the input that holds the output near
            ``reference``, so that the cycle is symmetric.
        path, decimation, live
            As for :meth:`step_test`.

        Returns
        -------
        Dataset
            t (s), u (V, the relay output after the supply clip), y (rad/s), r (rad/s); its
            ``rig["relay"]`` holds the settings.

        Raises
        ------
        RigError
            If the board speaks protocol 1.0 (no relay mode: flash the firmware), or the
            link fails.
        ValueError
            For a non-finite or out-of-range setting.
        """
        self._require_protocol(p.RELAY_MINOR, "relay_test")
        where = "Rig.relay_test"
        amplitude = check.positive("amplitude", amplitude, where=where)
        hysteresis = check.nonnegative("hysteresis", hysteresis, where=where)
        bias = check.finite("bias", bias, where=where)
        reference = check.finite("reference", reference, where=where)
        self.set_mode(p.MODE_OFF)
        self.command(p.SetRelay(amplitude=amplitude, hysteresis=hysteresis, bias=bias))
        self.set_reference(reference)
        self.set_mode(p.MODE_RELAY)
        settings = {"relay": {"amplitude": amplitude, "hysteresis": hysteresis, "bias": bias,
                              "reference": reference}}
        return self._record(duration, [], path=path, name="relay_test", decimation=decimation,
                            live=live, settings=settings,
                            description=f"on-board relay ±{amplitude:g} V around {bias:g} V, "
                                        f"hysteresis {hysteresis:g} rad/s, about r = "
                                        f"{reference:g} rad/s, {duration:g} s")

    def _require_protocol(self, minor: int, what: str) -> None:
        """RigError unless the board's protocol is at least 1.``minor``."""
        info = self.info
        if (info.major, info.minor) < (p.PROTOCOL_MAJOR, minor):
            raise RigError(f"{what} needs a board with protocol {p.PROTOCOL_MAJOR}.{minor} or "
                           f"later, but the board on {self.device} ({info.name!r}) speaks "
                           f"{info.major}.{info.minor}: {FIRMWARE_HINT}. Its other experiments "
                           "work as they are.")

    # ---------------------------------------------------------------- closing
    def close(self, *, stop_motor: bool = True) -> None:
        """Stop the motor (STOP, mode off), stop the threads, close the port."""
        if stop_motor and self._error is None and not self._closing.is_set():
            for frame in (p.Stop(), p.SetMode(mode=p.MODE_OFF)):
                try:
                    self.command(frame, retries=2)
                except RigError:
                    pass
        self._closing.set()
        for thread in (getattr(self, "_ka", None), self._rx):
            if thread is not None and thread is not threading.current_thread():
                thread.join(timeout=1.0)
        try:
            self._serial.close()
        except Exception:  # noqa: BLE001
            pass
        if self.board is not None:
            self.board.stop()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        name = self.info.name if self.info else "?"
        return (f"Rig({name!r} on {self.device}, {self.baud} baud, lost {self.lost}, "
                f"rejected {self.rejected})")


class SampleStream:
    """The board's raw SAMPLE frames inside a :meth:`Rig.streaming` block.

    Attributes
    ----------
    decimation : int
        Ticks per frame.
    """

    def __init__(self, rig: Rig, frames: queue.Queue, decimation: int) -> None:
        self._rig, self._frames, self.decimation = rig, frames, decimation
        self._lost0, self._rejected0 = rig.lost, rig.rejected

    @property
    def lost(self) -> int:
        """Board frames missing by sequence number since the stream began."""
        return self._rig.lost - self._lost0

    @property
    def rejected(self) -> int:
        """Frames rejected as corrupt (bad COBS, length or CRC) since the stream began."""
        return self._rig.rejected - self._rejected0

    def next(self, *, timeout: float = 2.0) -> p.Sample:
        """The next SAMPLE frame; RigError if none comes for ``timeout`` s (wall clock), the
        link closes, or the ``streaming()`` block has ended."""
        if self._rig._samples is not self._frames:
            raise RigError("this stream has ended: use it inside its 'with rig.streaming()' "
                           "block")
        try:
            frame = self._frames.get(timeout=timeout)
        except queue.Empty:
            self._rig._check_error()
            raise RigError(f"no SAMPLE from the rig on {self._rig.device} for {timeout:g} s") \
                from None
        if frame is None:
            self._frames.put(None)  # every later call sees the closed link too
            self._rig._check_error()
            raise RigError(f"the link to the rig on {self._rig.device} closed")
        return frame

    def take(self, n: int, *, timeout: float = 2.0) -> Iterator[p.Sample]:
        """An iterator over the next ``n`` SAMPLE frames as they arrive (see :meth:`next`;
        ``timeout`` in s, for each frame)."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
            raise ValueError(f"SampleStream.take: n must be a whole number >= 0, got {n!r}")
        return (self.next(timeout=timeout) for _ in range(int(n)))


class _Recording:
    """The rows of one recording, placed by board time.

    A sample missing from the stream (lost or rejected frame) still gets its row, so that
    t stays uniform: its u, y and r are NaN (a missing sample of :mod:`labkit.data`), and
    its index goes to ``lost_rows`` in the header.
    Each row is written to ``path`` as it comes, given to ``live(t, u, y, r)``, and the
    ``schedule`` [(t, callable)] is run by board time.
    """

    def __init__(self, n: int, dt: float, header: dict, *, path=None, live=None,
                 schedule=()) -> None:
        self.n, self.dt, self.header, self.path, self.live = n, dt, header, path, live
        self.rows = np.empty((n, 4))
        self.k = 0
        self.lost_rows: list[int] = []
        self._step_us = dt * 1e6
        self._first_us: int | None = None
        self._last_us = 0
        self._wrap = 0
        self._pending = sorted(schedule, key=lambda item: item[0])
        self._writer = DatasetWriter(path, ["t", "u", "y", "r"], header) if path else None

    @property
    def full(self) -> bool:
        return self.k >= self.n

    def add(self, frame: p.Sample) -> None:
        """Place one SAMPLE at its row, filling the rows of any samples missed before it."""
        index = self._index(frame.time_us)
        if index < self.k:  # not after the last row: nothing a CRC-checked link sends
            return
        if self.k and index - self.k > _MAX_GAP_S / self.dt:
            raise RigError(f"the board's clock jumped by {(index - self.k) * self.dt:.3g} s "
                           f"after t = {(self.k - 1) * self.dt:.6g} s: did the board reset? "
                           "Check its power and the cable, and record again")
        while self.k < index and not self.full:
            self._append((np.nan, np.nan, np.nan), lost=True)
        if not self.full:
            self._append((frame.u, frame.y, frame.r))

    def _index(self, time_us: int) -> int:
        """Row of a board time: samples since the first one (board clock wraps at 2³²)."""
        if self._first_us is None:
            self._first_us = self._last_us = time_us
        if time_us < self._last_us:
            if self._last_us - time_us < 1 << 31:  # not a wrap of the 2³² µs clock
                raise RigError(f"the board's clock went back from {self._last_us} to "
                               f"{time_us} µs after t = {(self.k - 1) * self.dt:.6g} s: did "
                               "the board reset? Check its power and the cable, and record "
                               "again")
            self._wrap += 1 << 32
        self._last_us = time_us
        return int(round((time_us + self._wrap - self._first_us) / self._step_us))

    def _append(self, values, *, lost: bool = False) -> None:
        k = self.k
        row = self.rows[k]
        row[0] = k * self.dt
        row[1:] = values
        if lost:
            self.lost_rows.append(k)
        if self._writer is not None:
            self._writer.write(*row)
        if self.live is not None:
            self.live(*row)
        self.k += 1
        while self._pending and row[0] >= self._pending[0][0] - 0.5 * self.dt:
            self._pending.pop(0)[1]()

    def close(self) -> None:
        """Close the file (noting the lost rows in its header) and finish the live plot."""
        if self._writer is not None:
            self._writer.close()
            if self.lost_rows:
                _rewrite_header(self.path, {"lost_frames": len(self.lost_rows),
                                            "lost_rows": self.lost_rows})
        if self.live is not None and hasattr(self.live, "finish"):
            self.live.finish()

    def lost_message(self, path) -> str:
        n_lost = len(self.lost_rows)
        first = ", ".join(f"{k * self.dt:.4g}" for k in self.lost_rows[:5])
        more = ", …" if n_lost > 5 else ""
        where = f" in {path}" if path else ""
        return (f"{n_lost} of {self.n} samples were lost on the link during the recording "
                f"(at t = {first}{more} s): those rows hold NaN (missing samples; "
                f"data.fill_missing() fills them), and the dataset's 'lost_frames' and "
                f"'lost_rows' say which{where}. Check the "
                "USB cable and its port, close programs that load the computer, or record "
                "with decimation > 1 or at a lower baud; repeat the run if these rows matter.")

    def dataset(self) -> Dataset:
        head, rows = self.header, self.rows[:self.k]
        return Dataset(t=rows[:, 0], u=rows[:, 1], y=rows[:, 2], r=rows[:, 3],
                       units=head["units"], name=head["name"], description=head["description"],
                       source=head["source"], how=head["how"], rig=head["rig"],
                       meta={"lost_frames": len(self.lost_rows),
                             "lost_rows": list(self.lost_rows)})


_MAX_GAP_S = 1.0
"""A longer gap in board time is a board reset or a dead link, not lost frames (s)."""


def _rewrite_header(path, values: dict) -> None:
    """Replace header lines ``# key: ...`` of a labkit dataset file by ``values`` (JSON)."""
    path = Path(path)
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    for i, line in enumerate(lines):
        if not line.startswith("#"):
            break
        key = line[1:].partition(":")[0].strip()
        if key in values:
            lines[i] = f"# {key}: {json.dumps(values[key])}\n"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(lines), encoding="utf-8")
    os.replace(tmp, path)


def _check_decimation(decimation) -> int:
    if isinstance(decimation, bool) or not isinstance(decimation, int | np.integer) or \
            not 1 <= decimation <= 0xFFFF:
        raise ValueError(f"decimation must be a whole number of ticks in 1 … 65535, "
                         f"got {decimation!r}")
    return int(decimation)

