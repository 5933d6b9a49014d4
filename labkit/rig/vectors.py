"""Shared test vectors of the wire protocol: ``python -m labkit.rig.vectors`` rewrites
``firmware/test/vectors/protocol.json``.

Each entry: ``name``, ``type`` (byte), ``frame`` (the class name), ``fields`` (seq and the
body fields, floats exactly representable in f32 where possible), ``payload_hex`` (type|seq|
body), ``crc`` (of the payload) and ``wire_hex`` (COBS(payload|crc LE) + 00). Also a few
COBS-only vectors and the CRC check value.
"""

from __future__ import annotations

import dataclasses
import json
import struct
from pathlib import Path

from . import protocol as p

__all__ = ["VECTORS_PATH", "example_frames", "build", "write"]

VECTORS_PATH = Path(__file__).resolve().parents[2] / "firmware" / "test" / "vectors" / \
    "protocol.json"


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def example_frames() -> list[tuple[str, p._Frame]]:
    """One or more example frames of every type (float fields rounded to f32).

    Returns
    -------
    list of (str, frame)
        A label and a frame of :mod:`labkit.rig.protocol`, per vector.
    """
    return [
        ("hello", p.Hello(seq=0)),
        ("hello_seq_ffff", p.Hello(seq=0xFFFF)),
        ("set_mode_off", p.SetMode(seq=1, mode=p.MODE_OFF)),
        ("set_mode_open_loop", p.SetMode(seq=2, mode=p.MODE_OPEN_LOOP)),
        ("set_mode_pid", p.SetMode(seq=3, mode=p.MODE_PID)),
        ("set_mode_relay", p.SetMode(seq=14, mode=p.MODE_RELAY)),
        ("set_relay", p.SetRelay(seq=15, amplitude=_f32(2.5), hysteresis=_f32(1.5),
                                 bias=_f32(6.0))),
        ("set_relay_no_hysteresis", p.SetRelay(seq=16, amplitude=_f32(1.0), hysteresis=0.0,
                                               bias=_f32(-0.75))),
        ("set_voltage", p.SetVoltage(seq=4, volts=_f32(6.5))),
        ("set_voltage_negative", p.SetVoltage(seq=5, volts=_f32(-12.0))),
        ("set_reference", p.SetReference(seq=6, reference=_f32(150.25))),
        ("set_gains", p.SetGains(seq=7, kp=_f32(0.05), ki=_f32(1.5), kd=_f32(0.0005),
                                 N=_f32(200.0), u_min=_f32(-12.0), u_max=_f32(12.0),
                                 anti_windup=1)),
        ("set_gains_no_filter", p.SetGains(seq=8, kp=_f32(2.0), ki=0.0, kd=0.0, N=0.0,
                                           u_min=_f32(-6.0), u_max=_f32(6.0), anti_windup=0)),
        ("stream_on", p.Stream(seq=9, on=1, decimation=1)),
        ("stream_off", p.Stream(seq=10, on=0, decimation=10)),
        ("ping", p.Ping(seq=11, token=0xDEADBEEF)),
        ("ping_zero", p.Ping(seq=256, token=0)),
        ("clear_watchdog", p.ClearWatchdog(seq=12)),
        ("stop", p.Stop(seq=13)),
        ("info", p.Info(seq=0, major=1, minor=5, tick_hz=1000, sensor=0, name="labkit-virtual")),
        ("info_encoder", p.Info(seq=1, major=1, minor=5, tick_hz=500, sensor=1,
                                name="labkit-uno-16chr")),
        ("info_protocol_1_0", p.Info(seq=0, major=1, minor=0, tick_hz=1000, sensor=0,
                                     name="labkit-rig")),
        ("sample", p.Sample(seq=42, time_us=123456, u=_f32(6.0), y=_f32(101.5),
                            r=_f32(100.0), flags=0)),
        ("sample_flags", p.Sample(seq=0xFFFF, time_us=0xFFFFFFFF, u=0.0, y=_f32(-3.25),
                                  r=0.0, flags=p.FLAG_WATCHDOG | p.FLAG_STOPPED)),
        ("ack_ok", p.Ack(seq=3, acked=p.SetMode.TYPE, status=p.ACK_OK)),
        ("ack_refused", p.Ack(seq=4, acked=p.SetVoltage.TYPE, status=p.ACK_REFUSED)),
        ("pong", p.Pong(seq=5, token=0x01020304)),
        ("status", p.Status(seq=6, flags=p.FLAG_SATURATED, rx_bad=7, tx_dropped=300)),
        ("ack_busy", p.Ack(seq=7, acked=p.SetVoltage.TYPE, status=p.ACK_BUSY)),
        ("set_plan_levels", p.SetPlan(seq=17, mode=p.MODE_OPEN_LOOP, ticks=600, decimation=1,
                                      levels=2)),
        ("set_plan_prbs", p.SetPlan(seq=18, mode=p.MODE_OPEN_LOOP, ticks=20001, decimation=2,
                                    levels=0, prbs_hold=50, prbs_seed=0x2545F491,
                                    prbs_level=_f32(6.0), prbs_offset=_f32(-0.5))),
        ("set_plan_multilevel", p.SetPlan(seq=22, mode=p.MODE_OPEN_LOOP, ticks=20001,
                                          decimation=1, levels=7, prbs_hold=100,
                                          prbs_seed=0x2545F491, prbs_level=_f32(6.0),
                                          prbs_offset=_f32(6.0))),
        ("set_plan_sweep", p.SetPlan(seq=23, mode=p.MODE_OPEN_LOOP, ticks=21001,
                                     decimation=1, levels=0, prbs_hold=0)),
        ("set_sweep", p.SetSweep(seq=24, start=1000, increment=_f32(2147483.75),
                                 ratio=_f32(1.000265), amplitude=_f32(3.0), offset=_f32(6.0))),
        ("plan_level", p.PlanLevel(seq=19, index=1, at=100, value=_f32(6.0))),
        ("run_plan", p.RunPlan(seq=20)),
        ("plan_query", p.PlanQuery(seq=21)),
        ("plan_event_running", p.PlanEvent(seq=8, state=p.PLAN_RUNNING, reason=0,
                                           start_us=123000, ticks=0)),
        ("plan_event_aborted", p.PlanEvent(seq=9, state=p.PLAN_ABORTED,
                                           reason=p.PLAN_BY_WATCHDOG, start_us=0xFFFFFC18,
                                           ticks=350)),
        ("set_mode_state_feedback", p.SetMode(seq=25, mode=p.MODE_STATE_FEEDBACK)),
        ("set_state_model", p.SetStateModel(
            seq=26, ad00=_f32(0.06908955), ad01=_f32(-0.0086578), ad10=_f32(1.73156),
            ad11=_f32(0.97087158), bd0=_f32(0.3607919), bd1=_f32(1.20544616), c0=0.0,
            c1=_f32(1.0), l0=_f32(-0.00822425), l1=_f32(0.95997668))),
        ("set_state_gains", p.SetStateGains(seq=27, k0=_f32(0.35925828), k1=_f32(0.11748312),
                                            ki=_f32(8.894679), u_min=_f32(-12.0),
                                            u_max=_f32(12.0), anti_windup=1)),
        ("set_state_gains_no_clamp", p.SetStateGains(seq=28, k0=_f32(0.5), k1=_f32(0.125),
                                                     ki=_f32(4.0), u_min=_f32(-6.0),
                                                     u_max=_f32(6.0), anti_windup=0)),
        ("set_plan_state_feedback", p.SetPlan(seq=29, mode=p.MODE_STATE_FEEDBACK, ticks=1000,
                                              decimation=1, levels=2)),
        ("sample_in_plan", p.Sample(seq=10, time_us=124000, u=_f32(6.0), y=_f32(12.5), r=0.0,
                                    flags=p.FLAG_PLAN)),
    ]


def build() -> dict:
    """The test vectors: every example frame's payload, CRC and wire bytes, and COBS cases.

    Returns
    -------
    dict
        What ``firmware/test/vectors/protocol.json`` holds (the C tests read it).
    """
    frames = []
    for name, frame in example_frames():
        payload = frame.pack()
        fields = dataclasses.asdict(frame)
        frames.append({"name": name, "type": frame.TYPE, "frame": type(frame).__name__,
                       "fields": fields, "payload_hex": payload.hex(),
                       "crc": p.crc16(payload), "wire_hex": p.encode(frame).hex()})
    cobs = []
    for label, raw in [("empty", b""), ("one_zero", b"\0"), ("two_zeros", b"\0\0"),
                       ("zero_mid", b"\x11\x22\x00\x33"), ("no_zero", b"\x11\x22\x33\x44"),
                       ("run_254", bytes(range(1, 255))), ("run_255", bytes(range(1, 256))),
                       ("zero_then_254", b"\0" + bytes(range(1, 255)))]:
        cobs.append({"name": label, "raw_hex": raw.hex(), "cobs_hex": p.cobs_encode(raw).hex()})
    return {"protocol": f"{p.PROTOCOL_MAJOR}.{p.PROTOCOL_MINOR}",
            "note": "generated by python -m labkit.rig.vectors; floats are f32-exact; wire_hex "
                    "ends with the 00 delimiter; crc is CRC-16/CCITT-FALSE of payload_hex, "
                    "sent little-endian after the payload; COBS as on Wikipedia (a payload ending "
                    "in a full 254-byte run gets no trailing 01 block)",
            "crc_check": {"input_ascii": "123456789", "crc": p.crc16(b"123456789")},
            "frames": frames, "cobs": cobs}


def write(path: Path = VECTORS_PATH) -> Path:
    """Write :func:`build`'s vectors as JSON.

    Parameters
    ----------
    path : path
        Where (default :data:`VECTORS_PATH`, the firmware's test folder).

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(build(), indent=1) + "\n", encoding="utf-8")
    return path


if __name__ == "__main__":
    print(write())
