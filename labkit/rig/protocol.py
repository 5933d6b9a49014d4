"""The labkit rig wire protocol 1.5 (``firmware/PROTOCOL.md``): pure functions, no I/O.

A payload is ``type u8 | seq u16 | body`` (little-endian, f32 floats); a frame on the
wire is COBS(payload | crc16 LE) followed by ``0x00``, with crc = CRC-16/CCITT-FALSE
(``binascii.crc_hqx(payload, 0xFFFF)``).

* :func:`encode` / :func:`decode` — one frame object ⇄ wire bytes. :func:`decode`
  raises only :class:`ProtocolError` (a ``ValueError``).
* :class:`FrameReader` — a streaming decoder: ``feed(bytes)`` returns the frames
  completed so far, resynchronises at every ``0x00`` and counts rejected frames; it
  never raises.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from typing import ClassVar

from ..errors import ProtocolError

__all__ = ["PROTOCOL_MAJOR", "PROTOCOL_MINOR", "MAX_PAYLOAD", "crc16", "cobs_encode",
           "cobs_decode", "encode", "decode", "decode_payload", "FrameReader", "Hello", "SetMode",
           "SetVoltage", "SetReference", "SetGains", "Stream", "Ping", "ClearWatchdog", "Stop",
           "SetRelay", "SetPlan", "PlanLevel", "RunPlan", "PlanQuery", "SetSweep",
           "SetStateModel", "SetStateGains", "Info", "Sample", "Ack", "Pong", "Status",
           "PlanEvent", "FRAME_TYPES", "MODE_OFF", "MODE_OPEN_LOOP", "MODE_PID", "MODE_RELAY",
           "MODE_STATE_FEEDBACK", "STATE_FEEDBACK_MINOR", "STATE_FEEDBACK_STATES", "RELAY_MINOR",
           "PLAN_MINOR", "MULTILEVEL_MINOR", "SWEEP_MINOR", "MAX_PLAN_LEVELS", "FLAG_WATCHDOG",
           "FLAG_STOPPED", "FLAG_SATURATED", "FLAG_PLAN", "ACK_OK", "ACK_BAD_VALUE",
           "ACK_REFUSED", "ACK_BUSY", "PLAN_IDLE", "PLAN_RUNNING", "PLAN_DONE", "PLAN_ABORTED",
           "PLAN_BY_WATCHDOG", "PLAN_BY_HOST"]

PROTOCOL_MAJOR = 1
PROTOCOL_MINOR = 5

#: What every "wrong firmware" message tells the student to do.
FIRMWARE_HINT = ("flash the labkit firmware in firmware/ of this repository "
                 f"(protocol {PROTOCOL_MAJOR}.x)")
RELAY_MINOR = 1
"""The first minor version (of major 1) whose boards have the relay mode and SET_RELAY."""
PLAN_MINOR = 2
"""The first minor version whose boards run experiment plans (SET_PLAN … PLAN_EVENT)."""
MULTILEVEL_MINOR = 3
"""The first minor version whose boards draw multi-level pseudo-random plans (3 … 16 levels)."""
SWEEP_MINOR = 4
"""The first minor version whose boards run sine-sweep plans (SET_SWEEP)."""
STATE_FEEDBACK_MINOR = 5
"""The first minor version whose boards run state feedback on an observer (mode 4,
SET_STATE_MODEL, SET_STATE_GAINS)."""
STATE_FEEDBACK_STATES = 2
"""The number of states the board's state-feedback law holds (the motor's current and speed)."""
MAX_PLAN_LEVELS = 16
MAX_PAYLOAD = 64
_HEAD = struct.Struct("<BH")

MODE_OFF, MODE_OPEN_LOOP, MODE_PID, MODE_RELAY, MODE_STATE_FEEDBACK = 0, 1, 2, 3, 4
FLAG_WATCHDOG, FLAG_STOPPED, FLAG_SATURATED, FLAG_PLAN = 0x01, 0x02, 0x04, 0x08
ACK_OK, ACK_BAD_VALUE, ACK_REFUSED, ACK_BUSY = 0, 1, 2, 3
PLAN_IDLE, PLAN_RUNNING, PLAN_DONE, PLAN_ABORTED = 0, 1, 2, 3
PLAN_BY_WATCHDOG, PLAN_BY_HOST = 1, 2


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor).

    Parameters
    ----------
    data : bytes-like
        The bytes to check (a payload: type | seq | body).

    Returns
    -------
    int
        The CRC, 0 … 0xFFFF (sent little-endian after the payload).
    """
    return binascii.crc_hqx(bytes(data), 0xFFFF)


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: the result holds no 0x00 (delimiter not added).

    Parameters
    ----------
    data : bytes-like
        The raw block (payload | crc16), any bytes.

    Returns
    -------
    bytes
        The stuffed block, one byte longer per started 254-byte run, without the trailing
        0x00 delimiter.
    """
    # Wikipedia's convention: a full 254-byte run at the very end gets no extra 0x01 block.
    out = bytearray([0])
    code_at, code = 0, 1
    n = len(data)
    for i, byte in enumerate(data):
        if byte == 0:
            out[code_at] = code
            code_at, code = len(out), 1
            out.append(0)
            continue
        out.append(byte)
        code += 1
        if code == 0xFF:
            out[code_at] = code
            code_at, code = len(out), 1
            if i + 1 < n:
                out.append(0)
            else:
                return bytes(out)
    out[code_at] = code
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Inverse of :func:`cobs_encode` (without the delimiter); ProtocolError if malformed.

    Parameters
    ----------
    data : bytes-like
        One stuffed block, without its 0x00 delimiter.

    Returns
    -------
    bytes
        The raw block.

    Raises
    ------
    ProtocolError
        If the block is empty, holds a 0x00 or a code byte runs past its end.
    """
    out = bytearray()
    i, n = 0, len(data)
    if n == 0:
        raise ProtocolError("empty COBS block")
    while i < n:
        code = data[i]
        if code == 0:
            raise ProtocolError(f"COBS: zero byte at offset {i}")
        end = i + code
        if end > n:
            raise ProtocolError(f"COBS: code {code} at offset {i} runs past the end ({n} bytes)")
        block = data[i + 1:end]
        if 0 in block:
            raise ProtocolError("COBS: zero byte inside a block")
        out += block
        i = end
        if code < 0xFF and i < n:
            out.append(0)
    return bytes(out)


# ------------------------------------------------------------------------ frames
@dataclass(frozen=True)
class _Frame:
    """What every frame shares: its type byte, its body's struct and its sequence number.

    Attributes
    ----------
    seq : int
        Sequence number (u16; the sender counts its frames, wrapping at 2¹⁶).
    """

    TYPE: ClassVar[int] = 0
    FMT: ClassVar[struct.Struct] = struct.Struct("<")
    seq: int = 0

    def body(self) -> tuple:
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple
            ``()``: this frame has no body.
        """
        return ()

    def pack(self) -> bytes:
        """The payload: type | seq | body (no CRC, no COBS).

        Returns
        -------
        bytes
            ``3 + FMT.size`` bytes: the type byte, ``seq`` (u16 LE) and the packed body.
        """
        return _HEAD.pack(self.TYPE, self.seq & 0xFFFF) + self.FMT.pack(*self.body())

    @classmethod
    def from_body(cls, seq: int, values: tuple):
        """The frame from its sequence number and its unpacked body.

        Parameters
        ----------
        seq : int
            Sequence number, u16.
        values : tuple
            The body as ``FMT`` unpacks it, in the order of :meth:`body`.

        Returns
        -------
        frame
            An instance of this class (``cls``).
        """
        return cls(seq, *values)

    @classmethod
    def unpack(cls, payload: bytes):
        """Parse a payload of this type (ProtocolError on a bad type or length).

        Parameters
        ----------
        payload : bytes
            One payload (after COBS decoding, the CRC checked and removed).

        Returns
        -------
        frame
            An instance of this class (``cls``).

        Raises
        ------
        ProtocolError
            If the payload's length or type byte is not this class's.
        """
        if len(payload) != 3 + cls.FMT.size:
            raise ProtocolError(f"{cls.__name__}: payload of {len(payload)} bytes, "
                                f"expected {3 + cls.FMT.size}")
        ftype, seq = _HEAD.unpack_from(payload)
        if ftype != cls.TYPE:
            raise ProtocolError(f"{cls.__name__}: type 0x{ftype:02x}, expected 0x{cls.TYPE:02x}")
        return cls.from_body(seq, cls.FMT.unpack_from(payload, 3))


@dataclass(frozen=True)
class Hello(_Frame):
    """HELLO (0x01, host → board): the board answers INFO. No body.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    """

    TYPE: ClassVar[int] = 0x01


@dataclass(frozen=True)
class SetMode(_Frame):
    """SET_MODE (0x02, host → board): what drives the motor.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    mode : int
        ``MODE_OFF`` (motor at 0 V), ``MODE_OPEN_LOOP`` (the SET_VOLTAGE voltage),
        ``MODE_PID`` (the on-board PID), ``MODE_RELAY`` (since 1.1) or
        ``MODE_STATE_FEEDBACK`` (since 1.5); u8.
    """

    TYPE: ClassVar[int] = 0x02
    FMT: ClassVar[struct.Struct] = struct.Struct("<B")
    mode: int = MODE_OFF

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of int
            ``(mode,)``: ``MODE_OFF`` … ``MODE_STATE_FEEDBACK``, u8.
        """
        return (self.mode,)


@dataclass(frozen=True)
class SetVoltage(_Frame):
    """SET_VOLTAGE (0x03, host → board): the open-loop voltage.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    volts : float
        Motor voltage in open-loop mode (V), f32.
    """

    TYPE: ClassVar[int] = 0x03
    FMT: ClassVar[struct.Struct] = struct.Struct("<f")
    volts: float = 0.0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of float
            ``(volts,)``: the open-loop voltage (V), f32.
        """
        return (self.volts,)


@dataclass(frozen=True)
class SetReference(_Frame):
    """SET_REFERENCE (0x04, host → board): the PID's (and the relay's) reference.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    reference : float
        In the measurement's unit (e.g. rad/s), f32.
    """

    TYPE: ClassVar[int] = 0x04
    FMT: ClassVar[struct.Struct] = struct.Struct("<f")
    reference: float = 0.0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of float
            ``(reference,)``: in the measurement's unit (e.g. rad/s), f32.
        """
        return (self.reference,)


@dataclass(frozen=True)
class SetGains(_Frame):
    """SET_GAINS (0x05, host → board): the on-board PID's gains and limits.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    kp, ki, kd : float
        Parallel-form gains (V per measurement unit, times 1/s for ki and s for kd), f32.
    N : float
        Derivative filter bandwidth (rad/s); 0 for no filter. f32.
    u_min, u_max : float
        Output limits (V), f32.
    anti_windup : int
        0 none, 1 clamp; u8.
    """

    TYPE: ClassVar[int] = 0x05
    FMT: ClassVar[struct.Struct] = struct.Struct("<ffffffB")
    kp: float = 0.0
    ki: float = 0.0
    kd: float = 0.0
    N: float = 0.0
    u_min: float = 0.0
    u_max: float = 0.0
    anti_windup: int = 1

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple
            ``(kp, ki, kd, N, u_min, u_max, anti_windup)``: gains and N (rad/s, 0 = no
            filter) and the output limits (V) as f32, anti_windup u8 (0 none, 1 clamp).
        """
        return (self.kp, self.ki, self.kd, self.N, self.u_min, self.u_max, self.anti_windup)


@dataclass(frozen=True)
class Stream(_Frame):
    """STREAM (0x06, host → board): SAMPLE frames on or off.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    on : int
        1 to stream, 0 to stop; u8.
    decimation : int
        A SAMPLE every ``decimation`` ticks (1 = every tick); u16.
    """

    TYPE: ClassVar[int] = 0x06
    FMT: ClassVar[struct.Struct] = struct.Struct("<BH")
    on: int = 1
    decimation: int = 1

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of int
            ``(on, decimation)``: on u8 (0 or 1), a SAMPLE every ``decimation`` ticks (u16).
        """
        return (self.on, self.decimation)


@dataclass(frozen=True)
class Ping(_Frame):
    """PING (0x07, host → board): the keep-alive; the board answers PONG with the token.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    token : int
        Echoed in the PONG; u32.
    """

    TYPE: ClassVar[int] = 0x07
    FMT: ClassVar[struct.Struct] = struct.Struct("<I")
    token: int = 0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of int
            ``(token,)``: u32, echoed in the PONG.
        """
        return (self.token,)


@dataclass(frozen=True)
class ClearWatchdog(_Frame):
    """CLEAR_WATCHDOG (0x08, host → board): clears the latched watchdog flag. No body.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    """

    TYPE: ClassVar[int] = 0x08


@dataclass(frozen=True)
class Stop(_Frame):
    """STOP (0x09, host → board): emergency stop, mode off and the motor at 0 V. No body.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    """

    TYPE: ClassVar[int] = 0x09


@dataclass(frozen=True)
class SetRelay(_Frame):
    """SET_RELAY (0x0A, host → board): relay-mode settings (protocol 1.1); the relay
    switches about the SET_REFERENCE reference.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    amplitude : float
        Relay amplitude d (V), > 0; f32.
    hysteresis : float
        Hysteresis ε (measurement unit), >= 0; f32.
    bias : float
        Bias added to the relay's output (V); f32.
    """

    TYPE: ClassVar[int] = 0x0A
    FMT: ClassVar[struct.Struct] = struct.Struct("<fff")
    amplitude: float = 0.0
    hysteresis: float = 0.0
    bias: float = 0.0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of float
            ``(amplitude, hysteresis, bias)``: d (V), ε (measurement unit), bias (V), f32.
        """
        return (self.amplitude, self.hysteresis, self.bias)


@dataclass(frozen=True)
class SetPlan(_Frame):
    """SET_PLAN (0x0B, host → board): an experiment plan (protocol 1.2), which the board
    applies at its own ticks.

    The target is either ``levels`` PLAN_LEVEL frames (1 … 16, the first at tick 0), or
    pseudo-random levels held for ``prbs_hold`` ticks, drawn by xorshift32 from
    ``prbs_seed`` (≠ 0): ``prbs_offset ± prbs_level`` with ``levels = 0``, or (since 1.3)
    one of ``levels`` = 3 … 16 evenly spaced from ``prbs_offset − prbs_level`` to
    ``prbs_offset + prbs_level``.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    mode : int
        1 open loop (the target is the voltage); 2 PID, 3 relay, 4 state feedback (since
        1.5; the target is the reference); u8.
    ticks : int
        The plan's length (ticks), >= 1; u32.
    decimation : int
        A SAMPLE every so many ticks, from tick 0; u16.
    levels : int
        The number of levels (see above); u8.
    prbs_hold : int
        Ticks each pseudo-random level is held; 0: the PLAN_LEVEL levels give the target.
        u16.
    prbs_seed : int
        The xorshift32 seed, ≠ 0 for a pseudo-random plan; u32.
    prbs_level, prbs_offset : float
        Half the span and the centre of the pseudo-random levels (V, or the reference's
        unit); f32.
    """

    TYPE: ClassVar[int] = 0x0B
    FMT: ClassVar[struct.Struct] = struct.Struct("<BIHBHIff")
    mode: int = MODE_OPEN_LOOP
    ticks: int = 1
    decimation: int = 1
    levels: int = 0
    prbs_hold: int = 0
    prbs_seed: int = 0
    prbs_level: float = 0.0
    prbs_offset: float = 0.0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple
            ``(mode, ticks, decimation, levels, prbs_hold, prbs_seed, prbs_level,
            prbs_offset)``, in the order of the class docstring (``FMT`` ``<BIHBHIff``).
        """
        return (self.mode, self.ticks, self.decimation, self.levels, self.prbs_hold,
                self.prbs_seed, self.prbs_level, self.prbs_offset)


@dataclass(frozen=True)
class PlanLevel(_Frame):
    """PLAN_LEVEL (0x0C, host → board): level ``index`` of the plan, from plan tick ``at``
    the target is ``value`` (protocol 1.2).

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    index : int
        The level's place in the plan, 0 … 15; u8.
    at : int
        The plan tick it starts at; u32.
    value : float
        The target from then on (V in open loop, else the reference's unit); f32.
    """

    TYPE: ClassVar[int] = 0x0C
    FMT: ClassVar[struct.Struct] = struct.Struct("<BIf")
    index: int = 0
    at: int = 0
    value: float = 0.0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple
            ``(index, at, value)``: index u8, plan tick u32, target f32 (V or the reference).
        """
        return (self.index, self.at, self.value)


@dataclass(frozen=True)
class RunPlan(_Frame):
    """RUN_PLAN (0x0D, host → board): start the configured plan at the board's next tick
    (answered by ACK, then PLAN_EVENT running). No body.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    """

    TYPE: ClassVar[int] = 0x0D


@dataclass(frozen=True)
class PlanQuery(_Frame):
    """PLAN_QUERY (0x0E, host → board): ask for a PLAN_EVENT with the plan's present
    state. No body.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    """

    TYPE: ClassVar[int] = 0x0E


@dataclass(frozen=True)
class SetSweep(_Frame):
    """SET_SWEEP (0x0F, host → board): the sine sweep of a plan (protocol 1.4), after a
    SET_PLAN with ``levels`` 0 and ``prbs_hold`` 0: from plan tick ``start`` the target is
    ``offset + amplitude · sin(phase)``, the phase advancing ``increment`` (2⁻³² turns per
    tick) times ``ratio`` per tick (:mod:`labkit.rig.sweep`); the offset before ``start``.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    start : int
        The plan tick the sweep starts at; u32.
    increment : float
        The phase increment at the start (2⁻³² turns per tick), 1 ≤ x < 2³¹; f32.
    ratio : float
        The factor the increment is multiplied by at every tick, >= 1; f32.
    amplitude : float
        The sine's amplitude (V, or the reference's unit), >= 0; f32.
    offset : float
        The sine's centre, and the target before ``start``; f32.
    """

    TYPE: ClassVar[int] = 0x0F
    FMT: ClassVar[struct.Struct] = struct.Struct("<Iffff")
    start: int = 0
    increment: float = 0.0
    ratio: float = 1.0
    amplitude: float = 0.0
    offset: float = 0.0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple
            ``(start, increment, ratio, amplitude, offset)``: plan tick u32, then f32.
        """
        return (self.start, self.increment, self.ratio, self.amplitude, self.offset)


@dataclass(frozen=True)
class SetStateModel(_Frame):
    """SET_STATE_MODEL (0x10, host → board): the observer's discrete model and gain for the
    board's state feedback (protocol 1.5, mode 4; :class:`labkit.controllers.StateFeedbackLaw`
    with two states, the motor's current i and speed ω):
    ``x̂[k+1] = Ad x̂[k] + Bd u[k] + L (y[k] − C x̂[k])``.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    ad00, ad01, ad10, ad11 : float
        The zero-order-hold state matrix Ad, row by row; f32.
    bd0, bd1 : float
        The input vector Bd (state units per V); f32.
    c0, c1 : float
        The output row C (y = C x); f32.
    l0, l1 : float
        The observer gain L (state units per output unit); f32.
    """

    TYPE: ClassVar[int] = 0x10
    FMT: ClassVar[struct.Struct] = struct.Struct("<10f")
    ad00: float = 0.0
    ad01: float = 0.0
    ad10: float = 0.0
    ad11: float = 0.0
    bd0: float = 0.0
    bd1: float = 0.0
    c0: float = 0.0
    c1: float = 0.0
    l0: float = 0.0
    l1: float = 0.0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of float
            ``(ad00, ad01, ad10, ad11, bd0, bd1, c0, c1, l0, l1)``, f32.
        """
        return (self.ad00, self.ad01, self.ad10, self.ad11, self.bd0, self.bd1, self.c0,
                self.c1, self.l0, self.l1)

    @classmethod
    def of(cls, law, seq: int = 0) -> SetStateModel:
        """The frame that carries a two-state law's model and observer gain.

        Parameters
        ----------
        law : labkit.controllers.StateFeedbackLaw
            A law with two states.
        seq : int
            Sequence number (u16).

        Returns
        -------
        SetStateModel

        Raises
        ------
        ValueError
            If the law does not have :data:`STATE_FEEDBACK_STATES` states.
        """
        _two_states(law, "SetStateModel")
        (a00, a01), (a10, a11) = law.Ad
        return cls(seq, a00, a01, a10, a11, *law.Bd, *law.C, *law.L)


@dataclass(frozen=True)
class SetStateGains(_Frame):
    """SET_STATE_GAINS (0x11, host → board): the gains and limits of the board's state
    feedback (protocol 1.5, mode 4): ``u = clip(I − K x̂, u_min, u_max)`` with
    ``I += kᵢ·Ts·(r − y)``, Ts the board's tick.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    k0, k1 : float
        State-feedback gains K (V per state unit); f32.
    ki : float
        Integral gain kᵢ (V per output unit·s); f32.
    u_min, u_max : float
        Output limits (V), u_min < u_max; f32.
    anti_windup : int
        0 none, 1 clamp; u8.
    """

    TYPE: ClassVar[int] = 0x11
    FMT: ClassVar[struct.Struct] = struct.Struct("<fffffB")
    k0: float = 0.0
    k1: float = 0.0
    ki: float = 0.0
    u_min: float = 0.0
    u_max: float = 0.0
    anti_windup: int = 1

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple
            ``(k0, k1, ki, u_min, u_max, anti_windup)``: f32, then u8 (0 none, 1 clamp).
        """
        return (self.k0, self.k1, self.ki, self.u_min, self.u_max, self.anti_windup)

    @classmethod
    def of(cls, law, seq: int = 0) -> SetStateGains:
        """The frame that carries a two-state law's gains and limits (±12 V where it has none).

        Parameters
        ----------
        law : labkit.controllers.StateFeedbackLaw
            A law with two states.
        seq : int
            Sequence number (u16).

        Returns
        -------
        SetStateGains

        Raises
        ------
        ValueError
            If the law does not have :data:`STATE_FEEDBACK_STATES` states.
        """
        _two_states(law, "SetStateGains")
        return cls(seq, *law.K, law.ki, -12.0 if law.u_min is None else law.u_min,
                   12.0 if law.u_max is None else law.u_max,
                   1 if law.anti_windup == "clamp" else 0)


def _two_states(law, where: str) -> None:
    if law.n != STATE_FEEDBACK_STATES:
        raise ValueError(f"{where}: the board's state feedback holds "
                         f"{STATE_FEEDBACK_STATES} states (current, speed), the law has "
                         f"{law.n}")


@dataclass(frozen=True)
class Info(_Frame):
    """INFO (0x81, board → host): the board's protocol version and set-up, sent at boot
    and on HELLO.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    major, minor : int
        Protocol version; u8 each.
    tick_hz : int
        Control-loop tick rate (Hz); u16.
    sensor : int
        0 tachometer (speed), 1 encoder (position); u8.
    name : str
        The board's name, ASCII, at most 16 bytes.
    """

    TYPE: ClassVar[int] = 0x81
    FMT: ClassVar[struct.Struct] = struct.Struct("<BBHB16s")
    major: int = PROTOCOL_MAJOR
    minor: int = PROTOCOL_MINOR
    tick_hz: int = 1000
    sensor: int = 0
    name: str = ""

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple
            ``(major, minor, tick_hz, sensor, name)``: protocol version, tick rate (Hz),
            sensor (0 tachometer, 1 encoder), the name as ASCII bytes.

        Raises
        ------
        ProtocolError
            If the name is longer than 16 bytes (a non-ASCII name raises
            ``UnicodeEncodeError``).
        """
        raw = self.name.encode("ascii")
        if len(raw) > 16:
            raise ProtocolError(f"Info: name {self.name!r} is longer than 16 bytes")
        return (self.major, self.minor, self.tick_hz, self.sensor, raw)

    @classmethod
    def from_body(cls, seq, values):
        """The frame from its sequence number and its unpacked body.

        Parameters
        ----------
        seq : int
            Sequence number, u16.
        values : tuple
            ``(major, minor, tick_hz, sensor, name)`` as ``FMT`` unpacks them, the name as
            16 NUL-padded bytes.

        Returns
        -------
        Info

        Raises
        ------
        ProtocolError
            If the name is not ASCII.
        """
        *head, raw = values
        try:
            name = raw.rstrip(b"\0").decode("ascii")
        except UnicodeDecodeError:
            raise ProtocolError("Info: name is not ASCII") from None
        return cls(seq, *head, name)


@dataclass(frozen=True)
class Sample(_Frame):
    """SAMPLE (0x82, board → host): one tick's values while streaming.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    time_us : int
        Board time (µs), wrapped to 32 bits; u32.
    u : float
        Applied input (V), f32.
    y : float
        Measurement (rad/s for a tachometer, rad for an encoder), f32.
    r : float
        Reference in PID, relay and state-feedback modes, else 0 (y's unit), f32.
    flags : int
        ``FLAG_*`` bits; u8.
    """

    TYPE: ClassVar[int] = 0x82
    FMT: ClassVar[struct.Struct] = struct.Struct("<IfffB")
    time_us: int = 0
    u: float = 0.0
    y: float = 0.0
    r: float = 0.0
    flags: int = 0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple
            ``(time_us, u, y, r, flags)``: board time (µs, wrapped to 32 bits), applied
            input (V), measurement, reference (0 outside PID and relay modes), ``FLAG_*`` bits.
        """
        return (self.time_us & 0xFFFFFFFF, self.u, self.y, self.r, self.flags)


@dataclass(frozen=True)
class Ack(_Frame):
    """ACK (0x83, board → host): the answer to a SET_*, STREAM, CLEAR_WATCHDOG or STOP.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    acked : int
        The type byte of the acknowledged frame; u8.
    status : int
        ``ACK_OK``, ``ACK_BAD_VALUE``, ``ACK_REFUSED`` (watchdog latched) or ``ACK_BUSY``;
        u8.
    """

    TYPE: ClassVar[int] = 0x83
    FMT: ClassVar[struct.Struct] = struct.Struct("<BB")
    acked: int = 0
    status: int = ACK_OK

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of int
            ``(acked, status)``: the type byte of the acknowledged frame, ``ACK_*``.
        """
        return (self.acked, self.status)


@dataclass(frozen=True)
class Pong(_Frame):
    """PONG (0x84, board → host): the answer to a PING.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    token : int
        The PING's token; u32.
    """

    TYPE: ClassVar[int] = 0x84
    FMT: ClassVar[struct.Struct] = struct.Struct("<I")
    token: int = 0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of int
            ``(token,)``: u32, the PING's token.
        """
        return (self.token,)


@dataclass(frozen=True)
class Status(_Frame):
    """STATUS (0x85, board → host): the board's flags and link counters.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    flags : int
        ``FLAG_*`` bits; u8.
    rx_bad : int
        Frames the board rejected; u16.
    tx_dropped : int
        Frames the board could not send; u16.
    """

    TYPE: ClassVar[int] = 0x85
    FMT: ClassVar[struct.Struct] = struct.Struct("<BHH")
    flags: int = 0
    rx_bad: int = 0
    tx_dropped: int = 0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of int
            ``(flags, rx_bad, tx_dropped)``: ``FLAG_*`` bits and two u16 counters (frames
            rejected, frames not sent).
        """
        return (self.flags, self.rx_bad, self.tx_dropped)


@dataclass(frozen=True)
class PlanEvent(_Frame):
    """PLAN_EVENT (0x86, board → host): the plan's state (protocol 1.2), sent when it
    starts and ends and on PLAN_QUERY.

    Attributes
    ----------
    seq : int
        Sequence number (u16).
    state : int
        ``PLAN_IDLE``, ``PLAN_RUNNING``, ``PLAN_DONE`` or ``PLAN_ABORTED``; u8.
    reason : int
        When aborted: ``PLAN_BY_WATCHDOG`` or ``PLAN_BY_HOST`` (STOP or SET_MODE); else 0.
        u8.
    start_us : int
        Board time of plan tick 0 (µs), wrapped to 32 bits; u32.
    ticks : int
        Plan ticks run so far; u32.
    """

    TYPE: ClassVar[int] = 0x86
    FMT: ClassVar[struct.Struct] = struct.Struct("<BBII")
    state: int = PLAN_IDLE
    reason: int = 0
    start_us: int = 0
    ticks: int = 0

    def body(self):
        """The body values in wire order, as ``FMT`` packs them.

        Returns
        -------
        tuple of int
            ``(state, reason, start_us, ticks)``: ``PLAN_*`` state and reason, board time
            of plan tick 0 (µs, wrapped to 32 bits), plan ticks run.
        """
        return (self.state, self.reason, self.start_us & 0xFFFFFFFF, self.ticks)


FRAME_TYPES: dict[int, type[_Frame]] = {cls.TYPE: cls for cls in (
    Hello, SetMode, SetVoltage, SetReference, SetGains, Stream, Ping, ClearWatchdog, Stop,
    SetRelay, SetPlan, PlanLevel, RunPlan, PlanQuery, SetSweep, SetStateModel, SetStateGains,
    Info, Sample, Ack, Pong, Status, PlanEvent)}
"""Frame class by type byte."""


# ------------------------------------------------------------------- encode/decode
def encode(frame: _Frame) -> bytes:
    """The bytes on the wire for one frame: COBS(payload | crc16 LE) + 0x00.

    Parameters
    ----------
    frame : frame object
        Any frame of :data:`FRAME_TYPES` (its ``seq`` is sent modulo 2¹⁶).

    Returns
    -------
    bytes
        The frame's wire bytes, the 0x00 delimiter included.

    Raises
    ------
    ProtocolError
        If a field does not fit its wire type (an integer out of range).
    """
    try:
        payload = frame.pack()
    except (struct.error, OverflowError, UnicodeEncodeError) as exc:
        # a value the wire cannot carry (out of range, too large for f32, not ASCII)
        raise ProtocolError(f"{type(frame).__name__}: {exc}") from None
    return cobs_encode(payload + struct.pack("<H", crc16(payload))) + b"\0"


def decode_payload(payload: bytes) -> _Frame:
    """Parse a payload (after the CRC is checked) into its frame object.

    Parameters
    ----------
    payload : bytes
        ``type u8 | seq u16 | body``, without the CRC.

    Returns
    -------
    frame object
        An instance of the class :data:`FRAME_TYPES` gives for the type byte.

    Raises
    ------
    ProtocolError
        If the payload is too short, its type unknown or its length wrong for the type.
    """
    if len(payload) < 3:
        raise ProtocolError(f"payload of {len(payload)} bytes is shorter than type + seq")
    cls = FRAME_TYPES.get(payload[0])
    if cls is None:
        raise ProtocolError(f"unknown frame type 0x{payload[0]:02x}")
    return cls.unpack(payload)


def decode(data: bytes) -> _Frame:
    """Decode one frame from its wire bytes (the trailing 0x00 is optional).

    Parameters
    ----------
    data : bytes-like
        One frame as :func:`encode` makes it, with or without the 0x00 delimiter.

    Returns
    -------
    frame object
        The decoded frame (an instance of a class of :data:`FRAME_TYPES`).

    Raises
    ------
    ProtocolError
        On bad COBS, a frame too short or too long, a bad CRC, an unknown type or a wrong
        length.
    """
    data = bytes(data)
    if data.endswith(b"\0"):
        data = data[:-1]
    raw = cobs_decode(data)
    if len(raw) < 5:
        raise ProtocolError(f"frame of {len(raw)} bytes is too short")
    payload, crc = raw[:-2], struct.unpack("<H", raw[-2:])[0]
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    if crc16(payload) != crc:
        raise ProtocolError(f"bad CRC 0x{crc:04x} (computed 0x{crc16(payload):04x})")
    return decode_payload(payload)


class FrameReader:
    """Streaming decoder: feed it bytes as they arrive, get whole frames back.

    Resynchronises at every 0x00; a frame with bad COBS, length, CRC or type is
    counted in :attr:`rejected` and dropped. Empty blocks (0x00 0x00) are ignored.
    """

    _MAX_BLOCK = MAX_PAYLOAD + 2 + MAX_PAYLOAD // 254 + 2

    def __init__(self) -> None:
        self._buf = bytearray()
        self._overflow = False
        self.rejected = 0
        self.accepted = 0

    def feed(self, data: bytes) -> list[_Frame]:
        """Take the next received bytes; return the frames they complete.

        A partial frame is kept for the next call; rejected frames are counted in
        :attr:`rejected`, accepted ones in :attr:`accepted`. Never raises.

        Parameters
        ----------
        data : bytes-like
            Bytes as read from the port, any length (frames may span calls).

        Returns
        -------
        list of frame objects
            The frames completed by ``data`` and decoded, in arrival order (may be empty).
        """
        frames = []
        start = 0
        data = bytes(data)
        while True:
            end = data.find(b"\0", start)
            if end < 0:
                self._buf += data[start:]
                if len(self._buf) > self._MAX_BLOCK:  # no delimiter in sight: drop
                    self._buf.clear()
                    self._overflow = True
                return frames
            block = bytes(self._buf) + data[start:end] if self._buf else data[start:end]
            self._buf.clear()
            overflow, self._overflow = self._overflow, False
            start = end + 1
            if overflow:
                self.rejected += 1
                continue
            if not block:
                continue
            try:
                frames.append(decode(block))
                self.accepted += 1
            except ProtocolError:
                self.rejected += 1
