"""The wire protocol codec (labkit.rig.protocol), on the shared vectors' frames (test_vectors.py
checks the vectors file)."""

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from labkit.rig import protocol as p
from labkit.rig import vectors


def test_crc_check_string():
    assert p.crc16(b"123456789") == 0x29B1


@pytest.mark.parametrize("name,frame", vectors.example_frames())
def test_round_trip_every_frame_type(name, frame):
    wire = p.encode(frame)
    assert wire.endswith(b"\0") and 0 not in wire[:-1]
    assert p.decode(wire) == frame
    assert type(frame).unpack(frame.pack()) == frame


@pytest.mark.parametrize("raw,encoded", [
    (b"", b"\x01"), (b"\0", b"\x01\x01"), (b"\0\0", b"\x01\x01\x01"),
    (b"\x11\x22\x00\x33", b"\x03\x11\x22\x02\x33"),
    (bytes(range(1, 255)), b"\xff" + bytes(range(1, 255))),
    (bytes(range(1, 256)), b"\xff" + bytes(range(1, 255)) + b"\x02\xff"),
    (b"\0" + bytes(range(1, 255)), b"\x01\xff" + bytes(range(1, 255))),
])
def test_cobs_edge_cases(raw, encoded):
    assert p.cobs_encode(raw) == encoded
    assert p.cobs_decode(encoded) == raw


def test_cobs_long_runs_of_zeros_and_nonzeros():
    for raw in (bytes(300), b"\x07" * 600, (b"\0" + b"\x05" * 253) * 3):
        enc = p.cobs_encode(raw)
        assert 0 not in enc and p.cobs_decode(enc) == raw


@pytest.mark.parametrize("bad", [b"", b"\x00", b"\x05\x01", b"\x03\x01\x00"])
def test_cobs_rejects_malformed(bad):
    with pytest.raises(p.ProtocolError):
        p.cobs_decode(bad)


def test_decode_rejects_bad_crc_length_and_type():
    wire = bytearray(p.encode(p.Ping(seq=1, token=5)))
    raw = p.cobs_decode(bytes(wire[:-1]))
    with pytest.raises(p.ProtocolError, match="CRC"):
        p.decode(p.cobs_encode(raw[:-1] + bytes([raw[-1] ^ 1])))
    short = b"\x07\x01\x00\x05"  # Ping with a 1-byte body
    with pytest.raises(p.ProtocolError, match="expected"):
        p.decode(p.cobs_encode(short + p.crc16(short).to_bytes(2, "little")))
    unknown = b"\x42\x00\x00"
    with pytest.raises(p.ProtocolError, match="unknown"):
        p.decode(p.cobs_encode(unknown + p.crc16(unknown).to_bytes(2, "little")))


def test_reader_resyncs_after_garbage_and_split_feeds():
    frames = [p.Sample(seq=i, time_us=1000 * i, u=1.0, y=2.0, r=0.0) for i in range(5)]
    stream = b"\x13\x37garbage\0" + b"".join(p.encode(f) for f in frames[:2]) + b"\xff" * 200 + \
        b"\0" + b"".join(p.encode(f) for f in frames[2:])
    reader = p.FrameReader()
    got = []
    for i in range(0, len(stream), 7):  # arbitrary chunking
        got += reader.feed(stream[i:i + 7])
    assert got == frames
    assert reader.rejected == 2  # the leading garbage, the 0xff run


def test_one_percent_corruption_rejected_never_accepted_wrongly():
    rng = random.Random(1)
    sent = [p.Sample(seq=i & 0xFFFF, time_us=i * 1000, u=rng.uniform(-12, 12),
                     y=rng.uniform(-400, 400), r=0.0, flags=i & 7) for i in range(20000)]
    sent = [p.decode(p.encode(f)) for f in sent]  # f32-rounded
    stream = bytearray(b"".join(p.encode(f) for f in sent))
    hits = 0
    for i in range(len(stream)):
        if rng.random() < 0.01:
            stream[i] = rng.randrange(256)
            hits += 1
    reader = p.FrameReader()
    got = reader.feed(bytes(stream))
    by_seq = {f.time_us: f for f in sent}
    assert all(by_seq.get(f.time_us) == f for f in got), "a corrupted frame was accepted"
    assert len(got) + reader.rejected >= 0.99 * len(sent)
    assert 0.5 * hits < reader.rejected <= hits + 1
    assert len(got) > 0.75 * len(sent)  # a 21-byte frame survives 1 % with p = 0.81


def _decode_only_protocol_error(data: bytes) -> None:
    try:
        p.decode(data)
    except p.ProtocolError:
        pass


# Derandomised: the same examples on every run, so CI is deterministic.
@settings(derandomize=True, max_examples=400, deadline=None)
@given(st.one_of(st.binary(max_size=80),
                 st.sampled_from([p.encode(f) for _, f in vectors.example_frames()])
                 .flatmap(lambda frame: st.tuples(st.just(frame),
                                                  st.integers(0, len(frame) - 1),
                                                  st.integers(0, 255)))
                 .map(lambda fx: fx[0][:fx[1]] + bytes([fx[2]]) + fx[0][fx[1] + 1:])))
def test_fuzz_decoder_raises_only_protocol_error(data):
    """Random bytes and valid frames with one byte changed: only ProtocolError, never a crash."""
    _decode_only_protocol_error(data)
    p.FrameReader().feed(data)  # the stream reader never raises at all


@pytest.mark.parametrize("frame", [p.SetVoltage(volts=1e40), p.Info(name="é")])
def test_a_value_the_wire_cannot_carry_is_a_protocol_error(frame):
    """The protocol raises only its own error: an f32 overflow or a non-ASCII name too."""
    with pytest.raises(p.ProtocolError, match=type(frame).__name__):
        p.encode(frame)


def test_the_state_feedback_frames_carry_a_two_state_law_and_fit_a_payload():
    from labkit.controllers import StateFeedbackLaw
    law = StateFeedbackLaw([[0.5, -0.25], [1.5, 0.75]], [0.125, 1.0], [0.0, 1.0],
                           [0.375, 0.0625], 8.5, [-0.5, 0.875], 1e-3, u_max=6.0,
                           anti_windup="none")
    model, gains = p.SetStateModel.of(law, seq=3), p.SetStateGains.of(law, seq=4)
    assert p.decode(p.encode(model)) == model and p.decode(p.encode(gains)) == gains
    assert model.body() == (0.5, -0.25, 1.5, 0.75, 0.125, 1.0, 0.0, 1.0, -0.5, 0.875)
    assert gains.body() == (0.375, 0.0625, 8.5, -12.0, 6.0, 0)   # no lower limit: the supply
    assert max(len(model.pack()), len(gains.pack())) <= p.MAX_PAYLOAD
    one = StateFeedbackLaw([[1.0]], [1.0], [1.0], [1.0], 1.0, [1.0], 1e-3)
    for frame in (p.SetStateModel, p.SetStateGains):
        with pytest.raises(ValueError, match="holds 2 states .* the law has 1"):
            frame.of(one)
