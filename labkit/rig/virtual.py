"""A simulated rig board behind a pseudo-terminal, speaking ``firmware/PROTOCOL.md``.

The host talks to it through pyserial exactly as to a real board::

    with VirtualRig(speed=5) as board:
        rig = labkit.rig.connect(board.port)

The board thread runs the firmware's tick at ``tick_hz`` on a wall-clock schedule (``speed``
times faster than real time if asked): read the tachometer, run open-loop, the on-board
PID (:func:`labkit.controllers.pid_update`, the same sampled law) or the relay
(:class:`RelayLaw`, protocol 1.1), drive the plant — the
``lab_pmdc_12v`` motor stepped exactly with :meth:`DCMotor.discretize`, friction and dead
zone included — and stream SAMPLE frames. The 200 ms watchdog is measured on the wall clock
(the host's clock), so a faster-than-real-time board still gives the host 200 ms.

Test options: ``corrupt`` (probability that an outgoing byte is replaced, seeded),
``drop`` (probability that a SAMPLE frame is lost on the way, seeded: its seq is used, so
the host sees the gap), :meth:`unplug` / ``unplug_after`` (close the pty master
mid-stream, like pulling the USB cable) and ``major``/``minor`` (announce another protocol
version; ``minor=0`` also behaves as a 1.0 board: no relay mode, SET_RELAY unknown).
"""

from __future__ import annotations

import errno
import math
import os
import threading
import time
import tty

import numpy as np

from ..controllers import PID, pid_update
from ..models import DCMotor
from ..sensors import Tachometer
from . import protocol as p

__all__ = ["VirtualRig", "RelayLaw"]

_TX_BUFFER = 1 << 20


class RelayLaw:
    """The board's relay (protocol 1.1, mode 3): a hysteresis relay deciding once a tick.

    The law of ``firmware/core/relay.h`` (shared vectors in
    ``firmware/test/vectors/relay.json``) and of :func:`labkit.tuning.relay_test`::

        first tick after reset():  high = (e >= 0)
        afterwards:                high and e < −ε → low;  low and e > ε → high
        u = bias + d (high) or bias − d (low)

    Parameters
    ----------
    amplitude : float
        Relay amplitude d (V), > 0.
    hysteresis : float
        Hysteresis ε (measurement unit, e.g. rad/s), >= 0.
    bias : float
        Output offset (V): the operating point the relay switches about.
    """

    def __init__(self, amplitude: float, hysteresis: float = 0.0, bias: float = 0.0) -> None:
        if not (math.isfinite(amplitude) and amplitude > 0):
            raise ValueError(f"RelayLaw: amplitude must be finite and > 0 V, got {amplitude!r}")
        if not (math.isfinite(hysteresis) and hysteresis >= 0):
            raise ValueError(f"RelayLaw: hysteresis must be finite and >= 0, got {hysteresis!r}")
        if not math.isfinite(bias):
            raise ValueError(f"RelayLaw: bias must be a finite voltage, got {bias!r}")
        self.amplitude, self.hysteresis, self.bias = amplitude, hysteresis, bias
        self.reset()

    def reset(self) -> None:
        """Forget the side: the next :meth:`update` chooses it from the sign of the error."""
        self.high, self._started = True, False

    def update(self, e: float) -> float:
        """One tick with error ``e = r − y`` (measurement unit); returns the output (V)."""
        if not self._started:
            self.high, self._started = e >= 0, True
        elif self.high and e < -self.hysteresis:
            self.high = False
        elif not self.high and e > self.hysteresis:
            self.high = True
        return self.bias + self.amplitude if self.high else self.bias - self.amplitude


class VirtualRig:
    """A simulated board on a pty (see the module docstring).

    Parameters
    ----------
    speed : float
        Simulated seconds per wall-clock second (1 = real time).
    tick_hz : int
        Control tick rate.
    motor : DCMotor, optional
        The plant; ``DCMotor.preset("lab_pmdc_12v")`` by default.
    tachometer : Tachometer, optional
        The speed sensor; a bidirectional :class:`Tachometer` by default (reverse speed reads
        negative, so ±PRBS experiments see both directions).
    seed : int
        Seed of the sensor noise and of the corruption.
    corrupt : float
        Probability that each byte the board sends is replaced by a random byte.
    drop : float
        Probability that each SAMPLE frame is lost between board and host (its sequence
        number is used up, as when a real board's transmit buffer is full).
    unplug_after : float, optional
        Wall-clock seconds after :meth:`start` at which the board "unplugs".
    major, minor : int
        Protocol version announced in INFO (to test a mismatch).
    watchdog : float
        Watchdog timeout (s, wall clock).
    name : str
        Board name in INFO (at most 16 ASCII characters).
    """

    def __init__(self, *, speed: float = 1.0, tick_hz: int = 1000, motor: DCMotor | None = None,
                 tachometer: Tachometer | None = None, seed: int = 0, corrupt: float = 0.0,
                 drop: float = 0.0, unplug_after: float | None = None,
                 major: int = p.PROTOCOL_MAJOR,
                 minor: int = p.PROTOCOL_MINOR, watchdog: float = 0.2,
                 name: str = "labkit-virtual") -> None:
        if not speed > 0:
            raise ValueError(f"speed must be positive, got {speed!r}")
        if not 0 <= corrupt < 1:
            raise ValueError(f"corrupt must be a probability in [0, 1), got {corrupt!r}")
        if not 0 <= drop < 1:
            raise ValueError(f"drop must be a probability in [0, 1), got {drop!r}")
        self.speed, self.tick_hz = float(speed), int(tick_hz)
        self.motor = motor or DCMotor.preset("lab_pmdc_12v")
        self.tachometer = tachometer or Tachometer(bidirectional=True)
        self.corrupt, self.unplug_after, self.watchdog_timeout = corrupt, unplug_after, watchdog
        self.drop = drop
        self.major, self.minor, self.name = major, minor, name
        self._rng = np.random.default_rng(seed)
        self._corrupt_rng = np.random.default_rng([seed, 1])
        self._drop_rng = np.random.default_rng([seed, 2])
        self._master = self._slave = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.port: str | None = None
        self._reset_state()

    # ------------------------------------------------------------------ state
    def _reset_state(self) -> None:
        self.mode, self.voltage, self.reference = p.MODE_OFF, 0.0, 0.0
        self.streaming, self.decimation = False, 1
        self.watchdog_latched = False
        self.watchdog_tripped_at: float | None = None  # tick time of the last trip
        self.last_command_at = time.monotonic()
        self.rx_bad = self.tx_dropped = self.tx_frames = self.samples_dropped = 0
        self.dropped_at: list[int] = []  # board times (µs) of the SAMPLEs lost by `drop`
        self.ticks = 0
        self.applied = 0.0  # commanded voltage after the ±v_max clip
        self._seq = 0
        self._pid: PID | None = None
        self._pid_state = None
        self._relay: RelayLaw | None = None
        self._x = np.zeros((1, 3))
        self._stuck = np.array([self.motor.static > 0])
        self._plant = self.motor.discretize(1.0 / self.tick_hz)
        self._rc = None  # tachometer RC filter output (normalised ADC input)
        self._x_prev = 0.0
        self._reader = p.FrameReader()
        self._out = bytearray()
        self.unplugged = False

    def linear_model(self):
        """The linear part of this board's loop, u (V) → y (rad/s), at its tick.

        The motor's :meth:`~labkit.models.DCMotor.speed_tf` sampled with a zero-order hold
        at 1/``tick_hz``, in series with the tachometer's RC filter as :meth:`_measure` runs
        it, y_k = a·y_{k−1} + (1 − a)·ω_{k−1} with a = exp(−1/(tick_hz·τ_rc)). What it
        leaves out: the dead zone and Coulomb friction (offsets while the motor turns one
        way), static friction, the supply limit, ADC quantisation and noise. Use it to
        compare an experiment on this board with :mod:`labkit.tuning` on its model.

        Returns
        -------
        control.TransferFunction
            Discrete, ``dt`` = 1/``tick_hz`` s.
        """
        import control as ct

        ts = 1.0 / self.tick_hz
        motor = ct.sample_system(self.motor.linear().speed_tf(), ts, "zoh")
        tau = self.tachometer.rc_time_constant
        if tau <= 0:  # no filter: y_k = ω_k
            return motor
        a = math.exp(-ts / tau)
        return motor * ct.tf([1.0 - a], [1.0, -a], ts)

    @property
    def omega(self) -> float:
        """True motor speed (rad/s)."""
        return float(self._x[0, 1])

    # -------------------------------------------------------------- lifecycle
    def start(self) -> VirtualRig:
        """Open the pty, boot (send INFO) and start ticking in a background thread."""
        if self._thread is not None:
            return self
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # before the host opens it: no echo, no line discipline
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        self._reset_state()
        self._stop.clear()
        self._send(p.Info(major=self.major, minor=self.minor, tick_hz=self.tick_hz, sensor=0,
                          name=self.name))
        self._thread = threading.Thread(target=self._run, name="labkit-virtual-rig", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the board thread and close the pty (safe to call twice)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None
        self._close_master()
        if self._slave is not None:
            try:
                os.close(self._slave)
            except OSError:
                pass
            self._slave = None

    def unplug(self) -> None:
        """Pull the cable: close the pty master; the host's next read fails."""
        self.unplugged = True
        self._stop.set()
        self._close_master()

    def _close_master(self) -> None:
        if self._master is not None:
            fd, self._master = self._master, None
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> VirtualRig:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------- loop
    def _run(self) -> None:
        dt_wall = 1.0 / (self.tick_hz * self.speed)
        t0 = time.monotonic()
        unplug_at = None if self.unplug_after is None else t0 + self.unplug_after
        k = 0
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if unplug_at is not None and now >= unplug_at:
                    self.unplug()
                    return
                due = t0 + k * dt_wall
                if due > now:
                    time.sleep(min(due - now, 0.01))
                    continue
                # Bytes are stamped when read, the tick with its scheduled time: a thread
                # stalled by the host process replays its ticks on schedule, so the
                # watchdog fires at the tick it is due (not when the thread wakes), and a
                # command read late is never older than the tick that checks it.
                self._receive(now)
                self._tick(due)
                self._flush()
                k += 1
        except OSError:  # the pty went away under us
            self._stop.set()

    def _receive(self, now: float) -> None:
        if self._master is None:
            return
        try:
            data = os.read(self._master, 4096)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:  # no host has the port open
                return
            raise
        bad = self._reader.rejected
        frames = self._reader.feed(data)
        self.rx_bad += self._reader.rejected - bad
        for frame in frames:
            if isinstance(frame, p.Info | p.Sample | p.Ack | p.Pong | p.Status):
                self.rx_bad += 1  # a board→host frame sent to the board
                continue
            self.last_command_at = now
            self._handle(frame)

    @property
    def _has_relay(self) -> bool:
        """Protocol 1.1 and later have the relay mode."""
        return (self.major, self.minor) >= (1, p.RELAY_MINOR)

    def _ack(self, frame, status: int = p.ACK_OK) -> None:
        self._send(p.Ack(acked=frame.TYPE, status=status))

    def _handle(self, frame) -> None:
        if isinstance(frame, p.Hello):
            self._send(p.Info(major=self.major, minor=self.minor, tick_hz=self.tick_hz,
                              sensor=0, name=self.name))
        elif isinstance(frame, p.Ping):
            self._send(p.Pong(token=frame.token))
        elif isinstance(frame, p.Stop):
            self.mode, self.voltage = p.MODE_OFF, 0.0
            self._ack(frame)
        elif isinstance(frame, p.ClearWatchdog):
            self.watchdog_latched = False
            self._ack(frame)
        elif isinstance(frame, p.Stream):
            if frame.on and frame.decimation < 1:
                return self._ack(frame, p.ACK_BAD_VALUE)
            self.streaming, self.decimation = bool(frame.on), max(1, frame.decimation)
            self._ack(frame)
        elif isinstance(frame, p.SetRelay):
            if not self._has_relay:  # a 1.0 board does not know the frame type
                self.rx_bad += 1
                return None
            try:
                self._relay = RelayLaw(frame.amplitude, frame.hysteresis, frame.bias)
            except ValueError:
                return self._ack(frame, p.ACK_BAD_VALUE)
            self._ack(frame)
        elif isinstance(frame, p.SetGains):
            try:
                self._pid = PID(frame.kp, frame.ki, frame.kd, N=frame.N or None,
                                Ts=1.0 / self.tick_hz, u_min=frame.u_min, u_max=frame.u_max,
                                anti_windup="clamp" if frame.anti_windup else "none")
            except ValueError:
                return self._ack(frame, p.ACK_BAD_VALUE)
            self._pid_state = self._pid.initial_state()
            self._ack(frame)
        elif self.watchdog_latched:  # SET_MODE / SET_VOLTAGE / SET_REFERENCE
            self._ack(frame, p.ACK_REFUSED)
        elif isinstance(frame, p.SetMode):
            modes = (p.MODE_OFF, p.MODE_OPEN_LOOP, p.MODE_PID) + \
                ((p.MODE_RELAY,) if self._has_relay else ())
            if frame.mode not in modes or (frame.mode == p.MODE_PID and self._pid is None) or \
                    (frame.mode == p.MODE_RELAY and self._relay is None):
                return self._ack(frame, p.ACK_BAD_VALUE)
            if frame.mode == p.MODE_PID and self.mode != p.MODE_PID:
                self._pid_state = self._pid.initial_state()
            if frame.mode == p.MODE_RELAY and self.mode != p.MODE_RELAY:
                self._relay.reset()
            self.mode = frame.mode
            if frame.mode == p.MODE_OFF:
                self.voltage = 0.0
            self._ack(frame)
        elif isinstance(frame, p.SetVoltage):
            if not math.isfinite(frame.volts):
                return self._ack(frame, p.ACK_BAD_VALUE)
            self.voltage = frame.volts
            self._ack(frame)
        elif isinstance(frame, p.SetReference):
            if not math.isfinite(frame.reference):
                return self._ack(frame, p.ACK_BAD_VALUE)
            self.reference = frame.reference
            self._ack(frame)

    def _measure(self) -> float:
        tach = self.tachometer
        fs = tach.full_scale_rpm * 2 * math.pi / 60
        omega = self.omega
        x = 0.5 + 0.5 * omega / fs if tach.bidirectional else omega / fs
        # The same chain as Tachometer.measure, one sample at a time: RC filter exact for a
        # held input, noise at the ADC input, quantisation and clipping.
        if self._rc is None:
            self._rc = x
        elif tach.rc_time_constant > 0:
            a = math.exp(-1.0 / (self.tick_hz * tach.rc_time_constant))
            self._rc = a * self._rc + (1 - a) * self._x_prev
        else:
            self._rc = x
        self._x_prev = x
        v = self._rc + self._rng.normal(0.0, tach.noise_rms / tach.v_ref)
        top = 2 ** tach.bits - 1
        code = min(max(round(v * top), 0), top)
        if tach.bidirectional:
            return (code / top - 0.5) * 2 * fs
        return code / top * fs

    def _tick(self, due: float) -> None:
        """One control tick scheduled at wall time ``due`` (s, monotonic clock)."""
        if not self.watchdog_latched and due - self.last_command_at > self.watchdog_timeout:
            self.watchdog_latched = True
            self.watchdog_tripped_at = due
            self.mode, self.voltage = p.MODE_OFF, 0.0
            self._send(p.Status(flags=self._flags(False), rx_bad=self.rx_bad & 0xFFFF,
                                tx_dropped=self.tx_dropped & 0xFFFF))
        y = self._measure()
        saturated = False
        vmax = self.motor.v_max if self.motor.v_max is not None else math.inf
        r = self.reference if self.mode in (p.MODE_PID, p.MODE_RELAY) else 0.0
        if self.mode == p.MODE_OPEN_LOOP:
            u = self.voltage
        elif self.mode == p.MODE_RELAY:
            u = self._relay.update(r - y)
        elif self.mode == p.MODE_PID:
            pid = self._pid
            a, c = pid.discretization()
            u = float(pid_update(self._pid_state, np.float64(r - y), pid.kp, pid.ki, pid.Ts, a,
                                 c, pid.u_min, pid.u_max, pid.anti_windup))
            saturated = u in (pid.u_min, pid.u_max)
        else:
            u = 0.0
        if abs(u) > vmax:
            u, saturated = math.copysign(vmax, u), True
        self.applied = u
        if self.streaming and self.ticks % self.decimation == 0:
            time_us = (self.ticks * 1_000_000 // self.tick_hz) & 0xFFFFFFFF
            self._send_sample(p.Sample(time_us=time_us, u=u, y=y, r=r,
                                       flags=self._flags(saturated)))
        self._x, self._stuck = self._plant.step(self._x, self.motor.drive(np.array([u])),
                                                self._stuck)
        self.ticks += 1

    def _flags(self, saturated: bool) -> int:
        return ((p.FLAG_WATCHDOG if self.watchdog_latched else 0)
                | (p.FLAG_STOPPED if self.mode == p.MODE_OFF else 0)
                | (p.FLAG_SATURATED if saturated else 0))

    # ------------------------------------------------------------------ output
    def _send_sample(self, frame: p.Sample) -> None:
        if self.drop and self._drop_rng.random() < self.drop:
            self._seq = (self._seq + 1) & 0xFFFF  # lost on the way: the host sees a seq gap
            self.samples_dropped += 1
            self.dropped_at.append(frame.time_us)
            return
        self._send(frame)

    def _send(self, frame) -> None:
        frame = type(frame)(**{**frame.__dict__, "seq": self._seq})
        self._seq = (self._seq + 1) & 0xFFFF
        data = p.encode(frame)
        if self.corrupt:
            hit = self._corrupt_rng.random(len(data)) < self.corrupt
            if hit.any():
                buf = bytearray(data)
                for i in np.flatnonzero(hit):
                    buf[i] = int(self._corrupt_rng.integers(0, 256))
                data = bytes(buf)
        # Transmit buffer full: drop, never wait. 1 MiB (about 40 s of 1 kHz SAMPLEs), so a
        # host stalled by a loaded machine loses nothing; a real board's 64 bytes are
        # modelled in firmware/test.
        if len(self._out) + len(data) > _TX_BUFFER:
            self.tx_dropped += 1
            return
        self._out += data
        self.tx_frames += 1

    def _flush(self) -> None:
        if not self._out or self._master is None:
            return
        try:
            n = os.write(self._master, self._out)
        except BlockingIOError:
            return
        del self._out[:n]
