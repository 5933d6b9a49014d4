"""labkit.rig.vectors: the protocol's shared test vectors (firmware/test/vectors/protocol.json)."""

from __future__ import annotations

import dataclasses
import json
import struct

from labkit.rig import protocol as p
from labkit.rig import vectors


def test_every_type_has_a_vector():
    assert {type(f).TYPE for _, f in vectors.example_frames()} == set(p.FRAME_TYPES)


def test_vectors_file_is_current():
    on_disk = json.loads(vectors.VECTORS_PATH.read_text(encoding="utf-8"))
    assert on_disk == json.loads(json.dumps(vectors.build()))
    for entry in on_disk["frames"]:
        assert p.decode(bytes.fromhex(entry["wire_hex"])).pack().hex() == entry["payload_hex"]


def test_each_vector_is_its_frame_byte_for_byte():
    """payload = type | seq (LE) | body; crc = CRC-16/CCITT-FALSE of it; wire = COBS(payload |
    crc LE) + 00 — recomputed here from the documented layout, not from the encoder."""
    built = vectors.build()
    assert built["protocol"] == f"{p.PROTOCOL_MAJOR}.{p.PROTOCOL_MINOR}"
    assert built["crc_check"] == {"input_ascii": "123456789", "crc": 0x29B1}
    names = [e["name"] for e in built["frames"]]
    assert len(names) == len(set(names)) == len(vectors.example_frames())
    for entry in built["frames"]:
        payload = bytes.fromhex(entry["payload_hex"])
        assert payload[0] == entry["type"] and int.from_bytes(payload[1:3], "little") == \
            entry["fields"]["seq"], entry["name"]
        assert entry["crc"] == p.crc16(payload)
        wire = bytes.fromhex(entry["wire_hex"])
        assert wire == p.cobs_encode(payload + entry["crc"].to_bytes(2, "little")) + b"\0"
        frame = p.decode(wire)
        assert type(frame).__name__ == entry["frame"] and frame.TYPE == entry["type"]
        assert dataclasses.asdict(frame) == entry["fields"]


def test_every_float_of_the_vectors_is_exact_in_float32():
    """The C tests compare floats for equality: each one must survive float32 unchanged."""
    for _, frame in vectors.example_frames():
        for name, value in dataclasses.asdict(frame).items():
            if isinstance(value, float):
                assert struct.unpack("<f", struct.pack("<f", value))[0] == value, name


def test_the_cobs_vectors_decode_to_their_input():
    cases = {c["name"]: c for c in vectors.build()["cobs"]}
    assert {"empty", "run_254", "run_255", "zero_then_254"} <= set(cases)
    for case in cases.values():
        raw, cobs = bytes.fromhex(case["raw_hex"]), bytes.fromhex(case["cobs_hex"])
        assert 0 not in cobs and p.cobs_decode(cobs) == raw, case["name"]
    assert bytes.fromhex(cases["run_254"]["cobs_hex"])[0] == 0xFF    # a full block, no 01


def test_write_puts_the_vectors_where_it_is_told(tmp_path):
    out = vectors.write(tmp_path / "new" / "protocol.json")
    assert out == tmp_path / "new" / "protocol.json"
    text = out.read_text(encoding="utf-8")
    assert text.endswith("\n") and json.loads(text) == json.loads(json.dumps(vectors.build()))
