"""The serial protocol: COBS, frames, messages, and the streaming parser under garbage and bit flips."""

from __future__ import annotations

import math
import re
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sava_ros.hardware import protocol as P
from sava_ros.hardware.base import CHANNELS
from sava_ros.hardware.errors import HardwareError, ProtocolError

f32 = st.floats(width=32, allow_nan=False)
area = st.floats(min_value=0.0, max_value=2.0**-10, width=32)
u8, u16, u32 = (st.integers(0, 2**b - 1) for b in (8, 16, 32))
u64 = st.integers(0, 2**64 - 1)
mask = st.integers(0, (1 << len(CHANNELS)) - 1)


@st.composite
def samples(draw: st.DrawFn) -> P.SampleMsg:
    m = draw(mask)
    values = draw(st.lists(f32, min_size=bin(m).count("1"), max_size=bin(m).count("1")))
    return P.SampleMsg(draw(u64), draw(u16), draw(u8), m, tuple(values))


@st.composite
def hellos(draw: st.DrawFn) -> P.Hello:
    n = draw(st.integers(0, 8))
    vals = st.lists(area, min_size=n, max_size=n)
    return P.Hello(
        device_id=draw(u32),
        boot_id=draw(u32),
        firmware=(draw(u8), draw(u8), draw(u16)),
        sensor_mask=draw(u16),
        sample_rate_hz=draw(u16),
        command_timeout_ms=draw(u16),
        area_min=tuple(draw(vals)),
        area_max=tuple(draw(vals)),
        failsafe=tuple(draw(vals)),
        onoff_mask=draw(u8),
        major=draw(u8),
        minor=draw(u8),
    )


messages = st.one_of(
    st.builds(P.HelloRequest, u8, u8),
    hellos(),
    st.builds(P.Command, st.lists(area, max_size=8).map(tuple)),
    st.just(P.HostHeartbeat()),
    samples(),
    st.builds(P.Heartbeat, u64, u8, u16),
    st.builds(P.FaultMsg, u64, u16, st.booleans(), st.text(max_size=60)),
    st.builds(P.Ack, u16, u8),
    st.builds(P.Nak, u16, u8, u8),
)


def test_crc_parameters_are_crc32_iso_hdlc() -> None:
    assert P.crc32(b"123456789") == 0xCBF43926


def test_golden_frame() -> None:
    """The exact bytes of one frame, as docs/hardware.md prints them for firmware authors."""
    wire = P.encode(P.Command((5.0e-6, 8.0e-6)), seq=0x0102)
    body = bytes([0x10, 0x02, 0x01, 0x08]) + struct.pack("<2f", 5.0e-6, 8.0e-6)
    assert wire == b"\x00" + P.cobs_encode(body + struct.pack("<I", zlib.crc32(body))) + b"\x00"
    assert wire.hex(" ") == "00 11 10 02 01 08 ac c5 a7 36 bd 37 06 37 30 12 df 12 00"


GOLDEN = [
    (P.HelloRequest(), 0, "00 02 01 01 03 02 01 05 29 97 01 60 00"),
    (P.Ack(0x0102, 0x10), 5, "00 03 c0 05 09 03 02 01 10 e3 8b 21 14 00"),
    (
        P.SampleMsg(t_us=1000, cmd_seq=0x0102, status=0, mask=0b11, values=(0.001, -0.002)),
        6,
        "00 03 90 06 04 15 e8 03 01 01 01 01 01 03 02 01 02 03 0d 6f 12 83 3a 6f 12 03 bb bf 54 f8 04 00",
    ),
]


@pytest.mark.parametrize(("msg", "seq", "wire"), GOLDEN)
def test_more_golden_frames(msg: P.Message, seq: int, wire: str) -> None:
    assert P.encode(msg, seq).hex(" ") == wire


def test_the_golden_frames_in_the_docs_are_valid_frames() -> None:
    doc = (Path(__file__).resolve().parents[2] / "docs" / "hardware.md").read_text()
    table = doc[doc.index("Golden frames") : doc.index("### 2.3")]
    wires = re.findall(r"`(00(?: [0-9a-f]{2})+)`", table)
    assert len(wires) == 4
    for wire in wires:
        data = bytes.fromhex(wire)
        (frame,) = P.FrameParser().feed(data)
        assert P.encode(P.decode(frame), frame.seq) == data


@given(st.binary(max_size=1200))
def test_cobs_round_trip_and_no_zero(data: bytes) -> None:
    enc = P.cobs_encode(data)
    assert b"\x00" not in enc
    assert len(enc) <= len(data) + len(data) // 254 + 1
    assert P.cobs_decode(enc) == data


@pytest.mark.parametrize("bad", [b"\x05\x01\x02", b"\x02\x00", b"\x00"])
def test_cobs_rejects_malformed(bad: bytes) -> None:
    with pytest.raises(ProtocolError) as info:
        P.cobs_decode(bad)
    assert info.value.reason == "cobs" and isinstance(info.value, HardwareError)


@given(messages, u16)
def test_message_round_trip(msg: P.Message, seq: int) -> None:
    frames = P.FrameParser().feed(P.encode(msg, seq))
    assert len(frames) == 1 and frames[0].seq == seq and frames[0].type == msg.TYPE
    assert P.decode(frames[0]) == msg


@given(samples())
def test_sample_channels_nan_where_not_in_mask(msg: P.SampleMsg) -> None:
    ch = msg.channels()
    present = [bool(msg.mask >> k & 1) for k in range(len(CHANNELS))]
    assert np.all(np.isnan(ch[~np.array(present)]))
    assert P.SampleMsg.from_channels(ch, t_us=msg.t_us, cmd_seq=msg.cmd_seq, status=msg.status, mask=msg.mask) == msg


def test_command_rejects_non_finite_and_negative() -> None:
    for bad in (math.nan, math.inf, -1e-6):
        with pytest.raises(ValueError):
            P.Command((bad, 1e-6))


@pytest.mark.parametrize(
    ("msg_type", "payload", "reason"),
    [
        (0x7E, b"", "type"),
        (P.MsgType.ACK, b"\x01", "payload"),
        (P.MsgType.SAMPLE, struct.pack("<QHBH", 0, 0, 0, 0b11) + b"\x00" * 4, "payload"),
        (P.MsgType.COMMAND, b"\x00" * 5, "payload"),
        (P.MsgType.HELLO, b"\x01", "payload"),
    ],
)
def test_decode_rejects_bad_payloads(msg_type: int, payload: bytes, reason: str) -> None:
    (frame,) = P.FrameParser().feed(P.encode_frame(msg_type, 1, payload))
    with pytest.raises(ProtocolError) as info:
        P.decode(frame)
    assert info.value.reason == reason


def test_length_field_mismatch_is_rejected_even_with_a_valid_crc() -> None:
    body = bytes([P.MsgType.ACK, 0, 0, 9]) + b"\x01\x00\x10"
    enc = P.cobs_encode(body + struct.pack("<I", zlib.crc32(body)))
    parser = P.FrameParser()
    assert parser.feed(b"\x00" + enc + b"\x00") == []
    assert parser.counters.corrupt == {"length": 1}


@settings(max_examples=150, deadline=None)
@given(st.lists(messages, min_size=1, max_size=6), st.lists(st.binary(max_size=80), min_size=7, max_size=7), st.data())
def test_parser_resynchronises_after_garbage(msgs: list[P.Message], garbage: list[bytes], data: st.DataObject) -> None:
    """Any bytes between frames cost only themselves: every frame after them still arrives, in order."""
    stream = b"".join(g + P.encode(m, i) for i, (g, m) in enumerate(zip(garbage, msgs, strict=False)))
    stream += garbage[-1]
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=8)))
    parser = P.FrameParser()
    frames = [f for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True) for f in parser.feed(stream[a:b])]
    frames += parser.feed(b"\x00")  # ends trailing garbage
    assert [P.decode(f) for f in frames] == msgs
    assert [f.seq for f in frames] == list(range(len(msgs)))


@settings(max_examples=40, deadline=None)  # ~300 flips per example
@given(messages, u16)
def test_every_single_bit_flip_is_detected(msg: P.Message, seq: int) -> None:
    """Flip each bit of a frame on the wire: the frame is never accepted, and the next one still is."""
    wire = P.encode(msg, seq)
    nxt = P.encode(P.Ack(1, 2), 7)
    for i in range(len(wire) * 8):
        bad = bytearray(wire)
        bad[i // 8] ^= 1 << (i % 8)
        parser = P.FrameParser()
        frames = parser.feed(bytes(bad) + nxt)
        assert [(f.type, f.seq) for f in frames] == [(P.MsgType.ACK, 7)], f"bit {i}"
        assert parser.counters.corrupt_total >= 1, f"bit {i}"


def test_overlong_garbage_is_dropped_with_bounded_memory() -> None:
    parser = P.FrameParser()
    for _ in range(100):
        assert parser.feed(b"\x55" * 1000) == []
    assert len(parser._buf) <= P.MAX_ENCODED
    assert parser.counters.corrupt["overlong"] == 1
    assert parser.feed(P.encode(P.Ack(3, 4), 5)) != []


def test_encode_frame_limits() -> None:
    with pytest.raises(ValueError):
        P.encode_frame(1, 0, b"\x01" * (P.MAX_PAYLOAD + 1))
    with pytest.raises(ValueError):
        P.encode_frame(1, P.SEQ_MODULO, b"")
    assert len(P.encode_frame(1, 0, b"\x01" * P.MAX_PAYLOAD)) <= P.MAX_ENCODED + 2


def test_seq_delta_wraps() -> None:
    assert P.seq_delta(0, 0xFFFF) == 1 and P.seq_delta(5, 3) == 2 and P.seq_delta(3, 3) == 0
