"""The direct JointState decoder equals the generic (mcap_ros2) decoder, and refuses what it cannot read."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message

from sava_ros.bag import load_schema
from sava_ros.bag.cdr import JOINT_STATE, JointStateDecoder, decode_joint_state
from sava_ros.nodes.messages import joint_state

_SCHEMA = load_schema(JOINT_STATE)
GENERIC = DecoderFactory().decoder_for(
    "cdr", Schema(id=1, name=_SCHEMA.type, encoding=_SCHEMA.encoding, data=_SCHEMA.text.encode())
)

doubles = st.floats(allow_nan=True, allow_infinity=True, width=64)
names = st.lists(st.text(max_size=12), max_size=9)


@st.composite
def messages(draw: st.DrawFn) -> bytes:
    n = draw(names)
    arrays = [draw(st.one_of(st.just([]), st.lists(doubles, min_size=len(n), max_size=len(n)))) for _ in range(3)]
    msg = joint_state(n, *arrays, stamp_ns=draw(st.integers(0, 2**31 * 10**9 - 1)))
    msg.header.frame_id = draw(st.text(max_size=7))
    return bytes(serialize_message(msg))


#: One decoder across all examples: its name cache must never hand one message's names to another.
SHARED = JointStateDecoder()


@settings(max_examples=300, deadline=None)
@given(data=messages())
def test_equals_the_generic_decoder(data: bytes) -> None:
    ref = GENERIC(data)
    for fast in (decode_joint_state(data), SHARED(data), SHARED(data)):  # no cache, miss or hit, hit
        assert fast.names == tuple(ref.name)
        for got, want in ((fast.position, ref.position), (fast.velocity, ref.velocity), (fast.effort, ref.effort)):
            np.testing.assert_array_equal(got, np.asarray(want, dtype=np.float64))
            assert got.dtype == np.float64
        assert fast.stamp_ns == ref.header.stamp.sec * 10**9 + ref.header.stamp.nanosec


def test_the_name_cache_follows_the_names() -> None:
    decoder = JointStateDecoder()
    a = serialize_message(joint_state(["x_s", "x_u"], [1.0, 2.0], stamp_ns=1))
    b = serialize_message(joint_state(["x_s", "x_v"], [3.0, 4.0], stamp_ns=2))
    c = serialize_message(joint_state(["x_s"], [5.0], stamp_ns=3))
    assert [decoder(m).names for m in (a, a, b, c, a)] == [("x_s", "x_u")] * 2 + [
        ("x_s", "x_v"),
        ("x_s",),
        ("x_s", "x_u"),
    ]
    assert decoder(b).position.tolist() == [3.0, 4.0]


def test_contract_state_layout_round_trips() -> None:
    msg = joint_state(["x_s", "x_u"], [0.01, -0.02], [0.3, 0.4], [], stamp_ns=1_234_567_891)
    got = decode_joint_state(serialize_message(msg))
    assert got.names == ("x_s", "x_u") and got.stamp_ns == 1_234_567_891
    assert got.position.tolist() == [0.01, -0.02] and got.velocity.tolist() == [0.3, 0.4] and got.effort.size == 0


def test_refuses_what_it_cannot_read() -> None:
    good = bytes(serialize_message(joint_state(["a", "b"], [1.0, 2.0], stamp_ns=5)))
    big_endian = b"\x00\x00" + good[2:]
    # 76 bytes: stamp at 4, frame_id at 12, name count at 20, names, position count at 40, doubles at 44
    for bad in (b"", good[:6], big_endian, good[:20], good[:52]):
        with pytest.raises(ValueError):
            decode_joint_state(bad)
    huge = bytearray(good)
    huge[20:24] = (2**31).to_bytes(4, "little")  # the name count: far more names than bytes
    with pytest.raises(ValueError):
        decode_joint_state(bytes(huge))


# ---------------------------------------------------------------------- the hot path's codec


layouts = st.tuples(  # CDR strings are NUL-terminated: a name cannot hold a NUL
    st.lists(
        st.text(st.characters(blacklist_characters="\x00", blacklist_categories=("Cs",)), max_size=12),
        min_size=1,
        max_size=9,
        unique=True,
    ),
    st.sampled_from([(1, 1, 1), (1, 0, 0), (1, 1, 0), (0, 0, 0)]),
)


@settings(max_examples=200, deadline=None)
@given(layout=layouts, values=st.data(), stamp=st.integers(0, 2**31 * 10**9 - 1))
def test_the_codec_encodes_what_rclpy_deserializes_and_decodes_what_rclpy_serializes(layout, values, stamp) -> None:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from sava_ros.bag.cdr import JointStateCodec

    names, (has_p, has_v, has_e) = layout
    n = len(names)
    codec = JointStateCodec(tuple(names), n * has_p, n * has_v, n * has_e)
    arrays = [values.draw(st.lists(doubles, min_size=n * k, max_size=n * k)) for k in (has_p, has_v, has_e)]
    codec.position[:], codec.velocity[:], codec.effort[:] = arrays
    msg = deserialize_message(codec.encode(stamp), JointState)
    assert list(msg.name) == names and msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamp
    for got, want in zip((msg.position, msg.velocity, msg.effort), arrays, strict=True):
        np.testing.assert_array_equal(np.array(got), np.array(want))
    # and back: rclpy's bytes (other padding bytes) decode into a fresh codec's views
    other = JointStateCodec(tuple(names), n * has_p, n * has_v, n * has_e)
    assert other.decode(bytes(serialize_message(msg))) == stamp
    for got, want in zip((other.position, other.velocity, other.effort), arrays, strict=True):
        np.testing.assert_array_equal(got, np.array(want))


def test_the_codec_refuses_another_layout_so_the_caller_matches_by_name() -> None:
    from sava_ros.bag.cdr import JointStateCodec

    codec = JointStateCodec(("valve_seat", "valve_suspension"), 2, 0, 0)
    swapped = bytes(serialize_message(joint_state(["valve_suspension", "valve_seat"], [1.0, 2.0], stamp_ns=5)))
    extra = bytes(serialize_message(joint_state(["valve_seat", "valve_suspension", "x"], [1.0, 2.0, 3.0])))
    short = bytes(serialize_message(joint_state(["valve_seat"], [1.0])))
    for data in (swapped, extra, short, b"", b"\x00\x00\x00\x00" + bytes(90)):
        assert codec.decode(data) is None
    assert codec.decode(bytes(serialize_message(joint_state(["valve_seat", "valve_suspension"], [1.0, 2.0])))) == 0


def test_clock_and_bool_codecs_equal_rclpy() -> None:
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Bool

    from sava_ros.bag.cdr import decode_bool, decode_clock, encode_bool, encode_clock

    msg = deserialize_message(encode_clock(12_345_678_901), Clock)
    assert (msg.clock.sec, msg.clock.nanosec) == (12, 345_678_901)
    assert decode_clock(bytes(serialize_message(msg))) == 12_345_678_901
    for value in (True, False):
        assert deserialize_message(encode_bool(value), Bool).data is value
        assert decode_bool(bytes(serialize_message(Bool(data=value)))) is value
    with pytest.raises(ValueError):
        decode_clock(b"\x00\x01")
