"""labkit.rig.vectors: the protocol's shared test vectors (firmware/test/vectors/protocol.json)."""

from __future__ import annotations

import json

from labkit.rig import protocol as p
from labkit.rig import vectors


def test_every_type_has_a_vector():
    assert {type(f).TYPE for _, f in vectors.example_frames()} == set(p.FRAME_TYPES)


def test_vectors_file_is_current():
    on_disk = json.loads(vectors.VECTORS_PATH.read_text(encoding="utf-8"))
    assert on_disk == json.loads(json.dumps(vectors.build()))
    for entry in on_disk["frames"]:
        assert p.decode(bytes.fromhex(entry["wire_hex"])).pack().hex() == entry["payload_hex"]
