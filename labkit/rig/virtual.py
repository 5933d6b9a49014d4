"""A simulated rig board behind a pseudo-terminal, speaking ``firmware/PROTOCOL.md``.

The host talks to it through pyserial exactly as to a real board::

    with VirtualRig(speed=5) as board:
        rig = labkit.rig.connect(board.port)

The board is a process of its own, forked from the host's (a real board does not share
the host's interpreter: a busy notebook, a plot being drawn or a garbage collection in the
host must not hold up the board's clock, nor its watchdog). It runs the firmware's tick at
``tick_hz`` on a wall-clock schedule (``speed`` times faster than real time if asked):
read the tachometer, run open-loop, the on-board PID (:class:`labkit.controllers.SampledLaw`,
the same sampled law) or the relay (:class:`RelayLaw`, protocol 1.1) or an experiment plan
(:mod:`labkit.rig.plan`, protocol 1.2), drive the plant — the ``lab_pmdc_12v`` motor
stepped exactly with :meth:`DCMotor.discretize`, friction and dead zone included — and
stream SAMPLE frames. The 200 ms watchdog is measured on the wall clock (the host's
clock), so a faster-than-real-time board still gives the host 200 ms. What the board
does is the C++ core's (``firmware/core/board.cpp``), rule for rule: plans, busy
refusals, gains refused when their float32 coefficients overflow, NaN never applied.

The parent sees the board's state (``mode``, ``applied``, ``watchdog_latched``, …) through
a small shared-memory block the board updates after every tick, and ``output_log``: the
wall-clock time of every change of the applied voltage, to measure how soon the motor
stopped.

Test options: ``corrupt`` (probability that an outgoing byte is replaced, seeded),
``drop`` (probability that a SAMPLE frame is lost on the way, seeded: its seq is used, so
the host sees the gap), :meth:`unplug` / ``unplug_after`` (close the pty master
mid-stream, like pulling the USB cable) and ``major``/``minor`` (announce another protocol
version; ``minor=0`` also behaves as a 1.0 board: no relay mode, SET_RELAY unknown;
``minor=1`` as a 1.1 board: no plans).
"""

from __future__ import annotations

import errno
import gc
import math
import mmap
import os
import signal
import time
import tty

import numpy as np

from ..controllers import PID, SampledLaw
from ..models import DCMotor
from ..sensors import Tachometer
from . import protocol as p
from .plan import float32_gain_problem, prbs_target, xorshift32
from .sweep import Sweep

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
        """One tick with error ``e = r − y`` (measurement unit); returns the output (V).

        Parameters
        ----------
        e : float
            Error r − y this tick (measurement unit, e.g. rad/s).

        Returns
        -------
        float
            ``bias + amplitude`` on the high side, ``bias − amplitude`` on the low side (V).
        """
        if not self._started:
            self.high, self._started = e >= 0, True
        elif self.high and e < -self.hysteresis:
            self.high = False
        elif not self.high and e > self.hysteresis:
            self.high = True
        return self.bias + self.amplitude if self.high else self.bias - self.amplitude


class VirtualRig:
    """A simulated board on a pty, in a process of its own (see the module docstring).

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
        Seed of the sensor noise and of the corruption. Every plan's noise starts again
        from it, so an experiment run from rest records what
        :func:`~labkit.rig.offline.run_offline` gives, to the bit, whenever it starts.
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
        self.seed = seed
        self._master = self._slave = None
        self._pid_of_board: int | None = None
        self._shared = _SharedState()
        self.port: str | None = None
        self.returncode: int | None = None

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

    def continuous_model(self, pade_order: int = 3):
        """:meth:`linear_model` in continuous time, for Bode plots and loop shaping.

        The motor's speed transfer function, the tachometer's RC filter 1/(τ_rc·s + 1), and
        e^{−Ts·s} as a Padé approximation of ``pade_order``: half a sample for the hold on
        the voltage and half for the filter run on samples of the speed. Within 0.05 dB and
        1.5° of :meth:`linear_model` up to a tenth of the tick rate at 1 kHz
        (``tests/test_sweep.py``).

        Parameters
        ----------
        pade_order : int
            Order of the delay's Padé approximation.

        Returns
        -------
        control.TransferFunction
            Continuous, u (V) → y (rad/s).
        """
        import control as ct

        model = self.motor.linear().speed_tf()
        tau = self.tachometer.rc_time_constant
        if tau > 0:
            model = model * ct.tf([1.0], [tau, 1.0])
        return model * ct.tf(*ct.pade(1.0 / self.tick_hz, pade_order))

    # ------------------------------------------------- state seen by the host
    mode = property(lambda self: int(self._shared.get("mode")), doc="The board's mode.")
    voltage = property(lambda self: self._shared.get("voltage"),
                       doc="Open-loop setpoint (V).")
    reference = property(lambda self: self._shared.get("reference"), doc="Reference.")
    applied = property(lambda self: self._shared.get("applied"),
                       doc="Voltage applied at the last tick (V), after the supply clip.")
    omega = property(lambda self: self._shared.get("omega"), doc="True motor speed (rad/s).")
    streaming = property(lambda self: bool(self._shared.get("streaming")))
    watchdog_latched = property(lambda self: bool(self._shared.get("latched")))
    unplugged = property(lambda self: bool(self._shared.get("unplugged")))
    plan_state = property(lambda self: int(self._shared.get("plan_state")))
    ticks = property(lambda self: int(self._shared.get("ticks")))
    rx_bad = property(lambda self: int(self._shared.get("rx_bad")))
    tx_dropped = property(lambda self: int(self._shared.get("tx_dropped")))
    samples_dropped = property(lambda self: int(self._shared.get("samples_dropped")))
    last_command_at = property(lambda self: self._shared.get("last_command_at"),
                               doc="Wall time (time.monotonic) of the last valid command.")

    @property
    def watchdog_tripped_at(self) -> float | None:
        """Wall time (time.monotonic) of the tick at which the watchdog last fired."""
        at = self._shared.get("tripped_at")
        return None if math.isnan(at) else at

    @property
    def dropped_at(self) -> list[int]:
        """Board times (µs) of the SAMPLEs lost by ``drop``."""
        return self._shared.dropped()

    @property
    def output_log(self) -> list[tuple[float, float]]:
        """(wall time, applied voltage) at every change of the applied voltage (the last
        16384 changes)."""
        return self._shared.log()

    @property
    def running(self) -> bool:
        return self._pid_of_board is not None and self.returncode is None and \
            self._poll() is None

    # -------------------------------------------------------------- lifecycle
    def start(self) -> VirtualRig:
        """Open the pty and start the board in a process of its own (it sends INFO).

        Does nothing if this rig was started and not stopped since.

        Returns
        -------
        VirtualRig
            This rig (``.port`` is set), so that ``VirtualRig().start()`` can be chained.
        """
        if self._pid_of_board is not None:
            return self
        master, slave = os.openpty()
        tty.setraw(slave)  # before the host opens it: no echo, no line discipline
        os.set_blocking(master, False)
        self.port = os.ttyname(slave)
        self._shared.reset()
        self.returncode = None
        pid = os.fork()
        if pid == 0:  # the board
            status = 1
            try:
                _close_fds_but(master)
                board = _Board(self, master)
                board.run()
                status = 0
            except BaseException:  # noqa: BLE001 — say why on stderr, then go
                import traceback

                traceback.print_exc()
            finally:
                os._exit(status)  # never the host's atexit handlers or buffers
        os.close(master)
        self._slave, self._pid_of_board = slave, pid
        return self

    def _poll(self) -> int | None:
        if self.returncode is None and self._pid_of_board is not None:
            done, status = os.waitpid(self._pid_of_board, os.WNOHANG)
            if done:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def stop(self) -> None:
        """Stop the board and close the pty (safe to call twice)."""
        pid, self._pid_of_board = self._pid_of_board, None
        if pid is not None and self.returncode is None:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            deadline = time.monotonic() + 2.0
            while True:
                done, status = os.waitpid(pid, os.WNOHANG)
                if done:
                    self.returncode = os.waitstatus_to_exitcode(status)
                    break
                if time.monotonic() > deadline:
                    os.kill(pid, signal.SIGKILL)
                    self.returncode = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
                    break
                time.sleep(0.002)
        if self._slave is not None:
            fd, self._slave = self._slave, None
            try:
                os.close(fd)
            except OSError:
                pass

    def unplug(self) -> None:
        """Pull the cable: the board closes the pty master; the host's next read fails."""
        self._shared.request_unplug()
        deadline = time.monotonic() + 2.0
        while not self.unplugged and self.running and time.monotonic() < deadline:
            time.sleep(0.001)

    def __enter__(self) -> VirtualRig:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def _close_fds_but(keep: int) -> None:
    """In the board's process: close every inherited descriptor but the pty master (a
    lock or a port the host holds must not live on in the board)."""
    try:
        fds = [int(name) for name in os.listdir("/proc/self/fd")]
    except OSError:
        fds = list(range(3, 1024))
    for fd in fds:
        if fd > 2 and fd != keep:
            try:
                os.close(fd)
            except OSError:
                pass


class _SharedState:
    """The board's state in anonymous shared memory: written by the board's process after
    every tick, read by the host's (one writer, no lock: a reader may see a field one tick
    old). Numbers as float64 (exact for the counters)."""

    NAMES = ("mode", "latched", "streaming", "unplugged", "plan_state", "voltage",
             "reference", "applied", "omega", "tripped_at", "last_command_at", "ticks",
             "rx_bad", "tx_dropped", "samples_dropped", "n_dropped", "n_log")
    INDEX = {name: i for i, name in enumerate(NAMES)}
    UNPLUG = len(NAMES)  # the one slot the host writes: "pull the cable"
    MAX_DROPPED = 1 << 16
    LOG = 1 << 14

    def __init__(self) -> None:
        slots = 32
        size = 8 * (slots + self.MAX_DROPPED + 2 * self.LOG)
        self._mem = mmap.mmap(-1, size)  # MAP_SHARED | MAP_ANONYMOUS: shared across fork
        self.values = np.frombuffer(self._mem, dtype=np.float64, count=slots)
        self.drops = np.frombuffer(self._mem, dtype=np.float64, count=self.MAX_DROPPED,
                                   offset=8 * slots)
        self.log_t = np.frombuffer(self._mem, dtype=np.float64, count=self.LOG,
                                   offset=8 * (slots + self.MAX_DROPPED))
        self.log_u = np.frombuffer(self._mem, dtype=np.float64, count=self.LOG,
                                   offset=8 * (slots + self.MAX_DROPPED + self.LOG))

    def reset(self) -> None:
        self.values[:] = 0.0
        self.values[self.INDEX["tripped_at"]] = np.nan

    def get(self, name: str) -> float:
        return float(self.values[self.INDEX[name]])

    def publish(self, row: tuple) -> None:
        self.values[:len(row)] = row

    @property
    def unplug_requested(self) -> bool:
        return bool(self.values[self.UNPLUG])

    def request_unplug(self) -> None:
        self.values[self.UNPLUG] = 1.0

    def dropped(self) -> list[int]:
        n = min(int(self.get("n_dropped")), self.MAX_DROPPED)
        return [int(x) for x in self.drops[:n]]

    def log(self) -> list[tuple[float, float]]:
        n = int(self.get("n_log"))
        idx = np.arange(max(0, n - self.LOG), n) % self.LOG
        return [(float(t), float(u)) for t, u in zip(self.log_t[idx], self.log_u[idx],
                                                     strict=True)]


class _Board:
    """The board's firmware, run in the board's process (the rules of
    ``firmware/core/board.cpp``)."""

    def __init__(self, rig: VirtualRig, master: int) -> None:
        self.rig, self.shared, self._master = rig, rig._shared, master
        self.tick_hz, self.motor, self.tachometer = rig.tick_hz, rig.motor, rig.tachometer
        self.major, self.minor = rig.major, rig.minor
        self._rng = np.random.default_rng(rig.seed)
        self._corrupt_rng = np.random.default_rng([rig.seed, 1])
        self._drop_rng = np.random.default_rng([rig.seed, 2])
        self._parent = os.getppid()
        self._stopping = False
        self.mode, self.voltage, self.reference = p.MODE_OFF, 0.0, 0.0
        self.streaming, self.decimation, self._decim_count = False, 1, 0
        self.watchdog_latched = False
        self.tripped_at = math.nan
        self.last_command_at = time.monotonic()
        self.rx_bad = self.tx_dropped = self.tx_frames = self.samples_dropped = 0
        self.n_dropped = self.n_log = 0
        self.ticks = 0
        self.applied = 0.0
        self._seq = 0
        self._pid: PID | None = None
        self._pid_law: SampledLaw | None = None
        self._relay: RelayLaw | None = None
        self._x = np.zeros((1, 3))
        self._stuck = np.array([self.motor.static > 0])
        # A board announcing a 0 Hz tick (a broken firmware, for the host's tests) answers
        # HELLO and never ticks.
        self._plant = self.motor.discretize(1.0 / self.tick_hz) if self.tick_hz > 0 else None
        self._rc = None  # tachometer RC filter output (normalised ADC input)
        self._x_prev = 0.0
        self._reader = p.FrameReader()
        self._out = bytearray()
        self.unplugged = False
        # The plan (protocol 1.2), as Board's plan_* fields.
        self._plan: p.SetPlan | None = None
        self.step_levels: list[tuple[int, float]] = []
        self._plan_ready = self._plan_pending = False
        self.plan_state, self._plan_reason = p.PLAN_IDLE, 0
        self._plan_tick = self._plan_start_us = self._plan_next = self._prbs_state = 0
        self._sweep_targets: np.ndarray | None = None  # a sweep plan's targets (1.4)

    # ------------------------------------------------------------------- loop
    def run(self) -> None:
        # Ctrl-C in a terminal reaches the whole process group: a board ignores it.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        # A real board has a processor of its own; this one shares the host's cores, so it
        # asks for a larger share where it may (root, or a raised RLIMIT_NICE): on a loaded
        # laptop its ticks, and so its watchdog, then keep time.
        try:
            os.nice(-10)
        except OSError:
            pass
        signal.signal(signal.SIGTERM, self._on_term)
        gc.disable()  # no finaliser of a host object copied by fork may run here
        self._send(p.Info(major=self.major, minor=self.minor, tick_hz=self.tick_hz, sensor=0,
                          name=self.rig.name))
        if self.tick_hz <= 0:
            while not self._stopping and os.getppid() == self._parent:
                self._receive(time.monotonic())
                self._flush()
                time.sleep(0.005)
            return
        dt_wall = 1.0 / (self.tick_hz * self.rig.speed)
        t0 = time.monotonic()
        unplug_at = None if self.rig.unplug_after is None else t0 + self.rig.unplug_after
        k = 0
        try:
            while not self._stopping:
                now = time.monotonic()
                if (unplug_at is not None and now >= unplug_at) or \
                        self.shared.unplug_requested:
                    self._unplug()
                    return
                if os.getppid() != self._parent:  # the host's process is gone
                    return
                due = t0 + k * dt_wall
                if due > now:
                    self._publish()
                    time.sleep(min(due - now, 0.01))
                    continue
                # Bytes are stamped when read, the tick with its scheduled time: a board
                # descheduled for a moment replays its ticks on schedule, so the watchdog
                # fires at the tick it is due, and a command read late is never older than
                # the tick that checks it.
                self._receive(now)
                self._tick(due)
                self._flush()
                self._publish()
                k += 1
        except OSError:  # the pty went away under us
            pass
        finally:
            self._publish()

    def _on_term(self, *_args) -> None:
        self._stopping = True

    def _unplug(self) -> None:
        self.unplugged = True
        if self._master is not None:
            fd, self._master = self._master, None
            os.close(fd)
        self._publish()

    def _publish(self) -> None:
        self.shared.publish((
            self.mode, self.watchdog_latched, self.streaming, self.unplugged, self.plan_state,
            self.voltage, self.reference, self.applied, float(self._x[0, 1]), self.tripped_at,
            self.last_command_at, self.ticks, self.rx_bad, self.tx_dropped,
            self.samples_dropped, self.n_dropped, self.n_log))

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
            if isinstance(frame, p.Info | p.Sample | p.Ack | p.Pong | p.Status | p.PlanEvent):
                self.rx_bad += 1  # a board→host frame sent to the board
                continue
            if not self._knows(frame):  # a frame type newer than this board's protocol
                self.rx_bad += 1
                continue
            self.last_command_at = now
            self._handle(frame)

    def _knows(self, frame) -> bool:
        version = (self.major, self.minor)
        if isinstance(frame, p.SetRelay):
            return version >= (1, p.RELAY_MINOR)
        if isinstance(frame, p.SetPlan | p.PlanLevel | p.RunPlan | p.PlanQuery):
            return version >= (1, p.PLAN_MINOR)
        if isinstance(frame, p.SetSweep):
            return version >= (1, p.SWEEP_MINOR)
        return True

    def _ack(self, frame, status: int = p.ACK_OK) -> None:
        self._send(p.Ack(acked=frame.TYPE, status=status))

    # -------------------------------------------------------------- commands
    _BUSY = (p.SetVoltage, p.SetReference, p.SetGains, p.SetRelay, p.Stream, p.SetPlan,
             p.PlanLevel, p.RunPlan, p.SetSweep)

    @property
    def _plan_busy(self) -> bool:
        return self.plan_state == p.PLAN_RUNNING or self._plan_pending

    def _handle(self, frame) -> None:
        if self._plan_busy and isinstance(frame, self._BUSY):
            return self._ack(frame, p.ACK_BUSY)
        if isinstance(frame, p.Hello):
            self._send(p.Info(major=self.major, minor=self.minor, tick_hz=self.tick_hz,
                              sensor=0, name=self.rig.name))
        elif isinstance(frame, p.Ping):
            self._send(p.Pong(token=frame.token))
        elif isinstance(frame, p.Stop):
            self._end_plan(p.PLAN_ABORTED, p.PLAN_BY_HOST)
            self._enter_off()
            self._ack(frame)
        elif isinstance(frame, p.ClearWatchdog):
            self.watchdog_latched = False
            self._ack(frame)
        elif isinstance(frame, p.Stream):
            if frame.on > 1 or (frame.on and frame.decimation < 1):
                return self._ack(frame, p.ACK_BAD_VALUE)
            self.streaming = bool(frame.on)
            if self.streaming:
                self.decimation = frame.decimation
            self._decim_count = 0
            self._ack(frame)
        elif isinstance(frame, p.SetRelay):
            try:
                self._relay = RelayLaw(frame.amplitude, frame.hysteresis, frame.bias)
            except ValueError:
                return self._ack(frame, p.ACK_BAD_VALUE)
            self._ack(frame)
        elif isinstance(frame, p.SetGains):
            self._set_gains(frame)
        elif isinstance(frame, p.SetPlan):
            self._set_plan(frame)
        elif isinstance(frame, p.PlanLevel):
            self._plan_level(frame)
        elif isinstance(frame, p.SetSweep):
            self._set_sweep(frame)
        elif isinstance(frame, p.RunPlan):
            if self.watchdog_latched:
                return self._ack(frame, p.ACK_REFUSED)
            if not self._plan_ready:
                return self._ack(frame, p.ACK_BAD_VALUE)
            self._plan_pending = True  # starts at the next tick, on the board's clock
            self._ack(frame)
        elif isinstance(frame, p.PlanQuery):
            self._send_plan_event()
        elif isinstance(frame, p.SetMode):
            self._end_plan(p.PLAN_ABORTED, p.PLAN_BY_HOST)
            if self.watchdog_latched:
                return self._ack(frame, p.ACK_REFUSED)
            self._set_mode(frame)
        elif self.watchdog_latched:  # SET_VOLTAGE / SET_REFERENCE
            self._ack(frame, p.ACK_REFUSED)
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

    def _set_gains(self, frame: p.SetGains) -> None:
        try:
            pid = PID(frame.kp, frame.ki, frame.kd, N=frame.N or None, Ts=1.0 / self.tick_hz,
                      u_min=frame.u_min, u_max=frame.u_max,
                      anti_windup="clamp" if frame.anti_windup else "none")
        except ValueError:
            return self._ack(frame, p.ACK_BAD_VALUE)
        if frame.anti_windup > 1 or \
                float32_gain_problem(frame.kp, frame.ki, frame.kd, frame.N, self.tick_hz):
            return self._ack(frame, p.ACK_BAD_VALUE)  # as the board's float coefficients
        self._pid, self._pid_law = pid, pid.law()
        self._ack(frame)

    def _set_mode(self, frame: p.SetMode) -> None:
        modes = (p.MODE_OFF, p.MODE_OPEN_LOOP, p.MODE_PID) + \
            ((p.MODE_RELAY,) if (self.major, self.minor) >= (1, p.RELAY_MINOR) else ())
        if frame.mode not in modes or (frame.mode == p.MODE_PID and self._pid is None) or \
                (frame.mode == p.MODE_RELAY and self._relay is None):
            return self._ack(frame, p.ACK_BAD_VALUE)
        if frame.mode == p.MODE_OFF:
            self._enter_off()
        else:
            self._enter(frame.mode)
        self._ack(frame)

    def _enter(self, mode: int) -> None:
        if mode == p.MODE_PID and self.mode != p.MODE_PID:
            self._pid_law.reset()  # start at rest
        if mode == p.MODE_RELAY and self.mode != p.MODE_RELAY:
            self._relay.reset()  # the side from the next error
        self.mode = mode

    def _enter_off(self) -> None:
        self.mode, self.voltage = p.MODE_OFF, 0.0

    def _set_plan(self, frame: p.SetPlan) -> None:
        floats_ok = all(math.isfinite(x) for x in (
            frame.prbs_level, frame.prbs_offset, np.float32(frame.prbs_offset) +
            np.float32(frame.prbs_level), np.float32(frame.prbs_offset) -
            np.float32(frame.prbs_level)))
        random_ok = frame.levels == 0 or (3 <= frame.levels <= p.MAX_PLAN_LEVELS and
                                          (self.major, self.minor) >= (1, p.MULTILEVEL_MINOR))
        sweep_ok = (self.major, self.minor) >= (1, p.SWEEP_MINOR)  # levels 0, hold 0
        target_ok = ((1 if not sweep_ok else 0) <= frame.levels <= p.MAX_PLAN_LEVELS) \
            if frame.prbs_hold == 0 else (random_ok and frame.prbs_seed != 0 and floats_ok)
        ok = p.MODE_OPEN_LOOP <= frame.mode <= p.MODE_RELAY and frame.ticks >= 1 and \
            frame.decimation >= 1 and target_ok and \
            (frame.mode != p.MODE_PID or self._pid is not None) and \
            (frame.mode != p.MODE_RELAY or self._relay is not None)
        self._plan_ready = False
        if not ok:
            return self._ack(frame, p.ACK_BAD_VALUE)
        self._plan, self.step_levels, self._sweep_targets = frame, [], None
        self._plan_ready = frame.prbs_hold > 0  # levels wait for PLAN_LEVEL, a sweep for SET_SWEEP
        self._ack(frame)

    def _set_sweep(self, frame: p.SetSweep) -> None:
        plan = self._plan
        self._plan_ready = False
        if plan is None or plan.levels or plan.prbs_hold or not frame.start < plan.ticks:
            return self._ack(frame, p.ACK_BAD_VALUE)
        try:
            sweep = Sweep(frame.start, frame.increment, frame.ratio, frame.amplitude,
                          frame.offset)
        except ValueError:
            return self._ack(frame, p.ACK_BAD_VALUE)
        self._sweep_targets = sweep.targets(plan.ticks)  # float32, bit for bit as the board
        self._plan_ready = True
        self._ack(frame)

    def _plan_level(self, frame: p.PlanLevel) -> None:
        plan, levels = self._plan, self.step_levels
        ok = plan is not None and not plan.prbs_hold and frame.index == len(levels) and \
            frame.index < plan.levels and \
            math.isfinite(frame.value) and frame.at < plan.ticks and \
            (frame.at == 0 if frame.index == 0 else frame.at >= levels[-1][0])
        if not ok:
            return self._ack(frame, p.ACK_BAD_VALUE)
        levels.append((frame.at, frame.value))
        self._plan_ready = len(levels) == plan.levels
        self._ack(frame)

    # ------------------------------------------------------------------ plan
    def _start_plan(self, time_us: int) -> None:
        plan = self._plan
        self._plan_pending = self._plan_ready = False
        self.plan_state, self._plan_reason = p.PLAN_RUNNING, 0
        self._plan_tick, self._plan_start_us, self._plan_next = 0, time_us, 0
        self._prbs_state = plan.prbs_seed
        # Each plan draws the same noise, however long the board ran before it: a live run
        # from rest gives what run_offline gives, to the bit.
        self._rng = np.random.default_rng(self.rig.seed)
        self._enter(plan.mode)
        self.streaming, self.decimation = True, plan.decimation
        self._decim_count = plan.decimation - 1  # tick 0 is sent
        self._send_plan_event()

    def _plan_target(self) -> None:
        plan = self._plan
        if self._sweep_targets is not None:
            target = float(self._sweep_targets[self._plan_tick])
        elif plan.prbs_hold:
            if self._plan_tick % plan.prbs_hold:
                return
            self._prbs_state = xorshift32(self._prbs_state)
            target = float(prbs_target(self._prbs_state, plan.prbs_level, plan.prbs_offset,
                                       plan.levels or 2))
        else:
            levels, k = self.step_levels, self._plan_next
            if k >= len(levels) or levels[k][0] > self._plan_tick:
                return
            while k < len(levels) and levels[k][0] <= self._plan_tick:
                k += 1
            self._plan_next, target = k, levels[k - 1][1]
        if plan.mode == p.MODE_OPEN_LOOP:
            self.voltage = target
        else:
            self.reference = target

    def _end_plan(self, state: int, reason: int) -> None:
        self._plan_pending = False
        if self.plan_state != p.PLAN_RUNNING:
            return
        self.plan_state, self._plan_reason = state, reason
        self._enter_off()
        self.streaming = False
        self._send_plan_event()

    def _send_plan_event(self) -> None:
        self._send(p.PlanEvent(state=self.plan_state, reason=self._plan_reason,
                               start_us=self._plan_start_us, ticks=self._plan_tick))

    def _measure(self) -> float:
        tach = self.tachometer
        fs = tach.full_scale_rpm * 2 * math.pi / 60
        omega = float(self._x[0, 1])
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
        time_us = (self.ticks * 1_000_000 // self.tick_hz) & 0xFFFFFFFF
        if not self.watchdog_latched and due - self.last_command_at > self.rig.watchdog_timeout:
            self.watchdog_latched = True
            self.tripped_at = due
            self._enter_off()
            self._end_plan(p.PLAN_ABORTED, p.PLAN_BY_WATCHDOG)
            self._send(p.Status(flags=self._flags(False), rx_bad=self.rx_bad & 0xFFFF,
                                tx_dropped=self.tx_dropped & 0xFFFF))
        if self._plan_pending:
            self._start_plan(time_us)
        in_plan = self.plan_state == p.PLAN_RUNNING
        if in_plan:
            self._plan_target()
        y = self._measure()
        saturated = False
        vmax = self.motor.v_max if self.motor.v_max is not None else math.inf
        r = self.reference if self.mode in (p.MODE_PID, p.MODE_RELAY) else 0.0
        if self.mode == p.MODE_OPEN_LOOP:
            u = self.voltage
        elif self.mode == p.MODE_RELAY:
            u = self._relay.update(r - y)
        elif self.mode == p.MODE_PID:
            pid, law = self._pid, self._pid_law
            with np.errstate(all="ignore"):  # an overflow is caught just below
                u = float(law.update(r - y))
            saturated = u in (pid.u_min, pid.u_max)
            if not (math.isfinite(u) and math.isfinite(law.state.integral)
                    and math.isfinite(law.state.derivative)):
                law.reset()  # the law restarts at rest
        else:
            u = 0.0
        if math.isnan(u):  # never NaN on the bridge: 0 V
            u, saturated = 0.0, True
        if abs(u) > vmax:
            u, saturated = math.copysign(vmax, u), True
        if u != self.applied:
            self._log_output(u)
        self.applied = u
        if self.streaming:
            self._decim_count += 1
            if self._decim_count >= self.decimation:
                self._decim_count = 0
                self._send_sample(p.Sample(time_us=time_us, u=u, y=y, r=r,
                                           flags=self._flags(saturated)))
        if not self._resting(u):
            self._x, self._stuck = self._plant.step(self._x, self.motor.drive(np.array([u])),
                                                    self._stuck)
        self.ticks += 1
        if in_plan:
            self._plan_tick += 1
            if self._plan_tick >= self._plan.ticks:
                self._end_plan(p.PLAN_DONE, 0)

    def _resting(self, u: float) -> bool:
        """Whether the rotor is at rest, held by stiction, with no current (+0.0) and 0 V:
        then a step would change no bit of the state (tests/test_models.py), and an idle
        board that skips it uses 11 % of a core instead of 27 %."""
        current = float(self._x[0, 0])
        return u == 0.0 and bool(self._stuck[0]) and current == 0.0 \
            and math.copysign(1.0, current) > 0

    def _log_output(self, u: float) -> None:
        i = self.n_log % self.shared.LOG
        self.shared.log_t[i], self.shared.log_u[i] = time.monotonic(), u
        self.n_log += 1

    def _flags(self, saturated: bool) -> int:
        return ((p.FLAG_WATCHDOG if self.watchdog_latched else 0)
                | (p.FLAG_STOPPED if self.mode == p.MODE_OFF else 0)
                | (p.FLAG_SATURATED if saturated else 0)
                | (p.FLAG_PLAN if self.plan_state == p.PLAN_RUNNING else 0))

    # ------------------------------------------------------------------ output
    def _send_sample(self, frame: p.Sample) -> None:
        if self.rig.drop and self._drop_rng.random() < self.rig.drop:
            self._seq = (self._seq + 1) & 0xFFFF  # lost on the way: the host sees a seq gap
            self.samples_dropped += 1
            if self.n_dropped < self.shared.MAX_DROPPED:
                self.shared.drops[self.n_dropped] = frame.time_us
            self.n_dropped += 1
            return
        self._send(frame)

    def _send(self, frame) -> None:
        frame = type(frame)(**{**frame.__dict__, "seq": self._seq})
        self._seq = (self._seq + 1) & 0xFFFF
        data = p.encode(frame)
        if self.rig.corrupt:
            hit = self._corrupt_rng.random(len(data)) < self.rig.corrupt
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
