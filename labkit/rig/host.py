"""The host side of the rig link: :func:`connect` and :class:`Rig` (see ``firmware/PROTOCOL.md``).

A background reader thread decodes every frame as it arrives (counting lost frames by
``seq`` and rejected ones); a keep-alive thread sends PING every 50 ms so the board's
200 ms watchdog fires only when the host is really gone. Experiments record SAMPLE frames
by board time and, given ``path``, write each row to disk as it arrives.
"""

from __future__ import annotations

import itertools
import queue
import threading
import time

import numpy as np

from ..controllers import PID
from ..data import Dataset, DatasetWriter
from . import protocol as p

__all__ = ["connect", "Rig", "RigError", "USB_IDS"]

USB_IDS = {0x2341: "Arduino", 0x1a86: "CH340", 0x0403: "FTDI"}
"""USB vendor IDs that ``connect("auto")`` accepts."""

FIRMWARE_HINT = ("flash the labkit firmware in firmware/ of this repository "
                 f"(protocol {p.PROTOCOL_MAJOR}.x)")


class RigError(RuntimeError):
    """The rig cannot be used: not found, wrong firmware, refused command, unplugged."""


def connect(port: str = "virtual", *, baud: int = 500000, timeout: float = 5.0,
            keepalive: float = 0.05, **virtual_options) -> Rig:
    """Open a rig and shake hands.

    Parameters
    ----------
    port : str
        ``"virtual"`` (start a :class:`~labkit.rig.virtual.VirtualRig` and connect to its pty),
        ``"firmware"`` (the same with :class:`~labkit.rig.firmware.FirmwareRig`, the C++ core),
        ``"auto"`` (the first board with an Arduino/CH340/FTDI USB vendor ID) or a device
        path such as ``"/dev/ttyACM0"``.
    baud : int
        Link speed (500000 default; 1000000 for CH340/FTDI, 250000 as a fallback).
    timeout : float
        Seconds to keep sending HELLO while the board resets after the port opens.
    keepalive : float
        Seconds between keep-alive PINGs.
    **virtual_options
        Passed to :class:`~labkit.rig.virtual.VirtualRig` (``speed``, ``seed``, ``corrupt``,
        ``major``, ``unplug_after`` …); only with ``port="virtual"``.
    """
    board = None
    if virtual_options and port != "virtual":
        raise TypeError(f"options {sorted(virtual_options)} only apply to port='virtual'")
    if port == "virtual":
        from .virtual import VirtualRig

        board = VirtualRig(**virtual_options).start()
        device = board.port
    elif port == "firmware":  # the C++ core compiled for the host (labkit.rig.firmware)
        from .firmware import FirmwareRig

        board = FirmwareRig().start()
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
            if self._samples is not None:
                self._samples.put(None)

    def _dispatch(self, frame) -> None:
        self.received += 1
        if self._last_seq is not None:
            self.lost += (frame.seq - self._last_seq - 1) & 0xFFFF
        self._last_seq = frame.seq
        if isinstance(frame, p.Sample):
            self.flags = frame.flags
            if self._samples is not None:
                self._samples.put(frame)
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
    def samples(self, n: int, *, timeout: float = 2.0):
        """Yield the next ``n`` SAMPLE frames as they arrive (streaming must be on)."""
        q = self._samples
        for _ in range(n):
            try:
                frame = q.get(timeout=timeout)
            except queue.Empty:
                self._check_error()
                raise RigError(f"no SAMPLE from the rig for {timeout:g} s") from None
            if frame is None:
                self._check_error()
                raise RigError("the rig link closed")
            yield frame

    def _record(self, duration: float, schedule, *, path=None, name: str, description: str,
                decimation: int = 1, ref_unit: bool = False, live=None) -> Dataset:
        """Stream for ``duration`` s of board time; ``schedule`` is [(t, callable)] by board
        time from the first sample."""
        self._check_error()
        dt = decimation / self.tick_hz
        n = int(round(duration / dt)) + 1
        header = {"labkit-dataset": 1, "name": name, "description": description,
                  "sample_time": dt, "units": {"t": "s", "u": "V", "y": "rad/s", "r": "rad/s"},
                  "source": f"labkit rig {self.info.name!r} on {self.device}",
                  "how": description,
                  "rig": {"port": self.device, "baud": self.baud, "tick_hz": self.tick_hz,
                          "decimation": decimation,
                          "protocol": f"{self.info.major}.{self.info.minor}"}}
        writer = DatasetWriter(path, ["t", "u", "y", "r"], header) if path else None
        rows = np.empty((n, 4))
        pending = sorted(schedule, key=lambda item: item[0])
        self._samples = queue.Queue()
        lost0, t0, last_us, k = self.lost, None, None, 0
        try:
            self.stream(True, decimation)
            for frame in self.samples(n):
                if t0 is None:
                    t0 = wrap = 0
                    first_us = frame.time_us
                elif frame.time_us < last_us:
                    wrap += 1 << 32
                last_us = frame.time_us
                t = (frame.time_us + wrap - first_us) * 1e-6
                rows[k] = (t, frame.u, frame.y, frame.r)
                if writer is not None:
                    writer.write(*rows[k])
                if live is not None:
                    live(*rows[k])
                k += 1
                while pending and t >= pending[0][0] - 0.5 * dt:
                    pending.pop(0)[1]()
        except RigError as exc:
            where = f"; the {k} samples received are in {path}" if path else ""
            raise RigError(f"{exc} (recording cut short after {k} of {n} samples{where})") \
                from None
        finally:
            self._samples = None
            if writer is not None:
                writer.close()
            if live is not None and hasattr(live, "finish"):
                live.finish()
            if self._error is None:
                try:
                    self.command(p.Stream(on=0, decimation=1))
                    self.set_mode(p.MODE_OFF)
                except RigError:
                    pass
        if self.lost != lost0:
            raise RigError(f"{self.lost - lost0} frames lost during the recording (link "
                           "errors): the samples are not uniform; check the cable or lower "
                           "the baud")
        return Dataset(t=rows[:, 0], u=rows[:, 1], y=rows[:, 2], r=rows[:, 3],
                       units=header["units"], name=name, description=description,
                       source=header["source"], how=description, rig=header["rig"])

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
