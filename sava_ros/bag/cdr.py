"""A direct CDR decoder for ``sensor_msgs/msg/JointState``, the type of every control-loop topic.

Why: the bag's generic decoder (mcap_ros2's dynamic messages) reads each double through a Python call
and builds an object per message, which made it most of ``sava analyze``'s time. JointState has one
fixed layout, so its arrays are read here with ``numpy.frombuffer`` in one step each. The result equals
the generic decoder's (tests/bag/test_bag_cdr.py compares them on arbitrary messages); a buffer this
decoder cannot read (big-endian, truncated, inconsistent lengths) raises :class:`ValueError`, and callers
fall back to the generic decoder, whose error then names the message.

Layout (XCDR1, as rmw_fastrtps writes it): a 4-byte encapsulation header (``00 01`` = little-endian
CDR), then, aligned relative to the byte after the header: ``int32 sec``, ``uint32 nanosec``, the
``frame_id`` string, the ``name`` string sequence, and three ``float64`` sequences (``position``,
``velocity``, ``effort``), each a ``uint32`` count followed, when not empty, by the doubles aligned to 8.
A string is a ``uint32`` length counting its NUL terminator, then the bytes.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

from sava_ros.timebase import NS_PER_S

JOINT_STATE = "sensor_msgs/msg/JointState"

_HEADER = 4  # encapsulation header; CDR alignment counts from the byte after it
_LITTLE_ENDIAN_KINDS = (1, 3)  # CDR_LE, PL_CDR_LE
_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")


class JointStateData(NamedTuple):
    """The fields of one JointState the analysis uses; the arrays are read-only float64 views."""

    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    stamp_ns: int


class JointStateDecoder:
    """:func:`decode_joint_state` for the messages of one topic, whose names repeat from message to
    message: the name block (count and strings, from a 4-aligned start, so equal bytes parse equally) of
    the previous message is compared byte for byte and its names reused, instead of parsing a dozen
    strings again."""

    def __init__(self) -> None:
        self._block = b""
        self._names: tuple[str, ...] = ()

    def __call__(self, data: bytes | bytearray | memoryview) -> JointStateData:
        return decode_joint_state(data, self)


def decode_joint_state(data: bytes | bytearray | memoryview, cache: JointStateDecoder | None = None) -> JointStateData:
    """Decode one serialized JointState; ``ValueError`` if the buffer is not one this decoder reads."""
    buf = memoryview(data).cast("B") if isinstance(data, memoryview) else memoryview(data)
    end = len(buf)
    if end < _HEADER + 8 or buf[1] not in _LITTLE_ENDIAN_KINDS:
        raise ValueError("not a little-endian CDR buffer")
    sec, nanosec = _STAMP.unpack_from(buf, _HEADER)
    pos = _HEADER + 8

    def u32() -> int:
        nonlocal pos
        pos += -(pos - _HEADER) % 4
        if pos + 4 > end:
            raise ValueError("CDR buffer ends inside a length")
        (value,) = _U32.unpack_from(buf, pos)
        pos += 4
        return value

    def string() -> str:
        nonlocal pos
        n = u32()
        if pos + n > end:
            raise ValueError("CDR string runs past the buffer")
        text = bytes(buf[pos : pos + max(n - 1, 0)]).decode("utf-8")
        pos += n
        return text

    def doubles() -> np.ndarray:
        nonlocal pos
        n = u32()
        if n == 0:
            return np.empty(0, dtype=np.float64)
        pos += -(pos - _HEADER) % 8
        if pos + 8 * n > end:
            raise ValueError("CDR double sequence runs past the buffer")
        values = np.frombuffer(buf, dtype="<f8", count=n, offset=pos)
        pos += 8 * n
        return values

    string()  # header.frame_id: not used by the analysis
    pos += -(pos - _HEADER) % 4  # the name count's alignment, so a cached block starts 4-aligned too
    start = pos
    if cache is not None and cache._block and buf[start : start + len(cache._block)] == cache._block:
        names = cache._names
        pos = start + len(cache._block)
    else:
        count = u32()
        if count > end:  # every string takes at least 4 bytes: a huge count is damage, not a message
            raise ValueError("CDR name count exceeds the buffer")
        names = tuple(string() for _ in range(count))
        if cache is not None:
            cache._block, cache._names = bytes(buf[start:pos]), names
    position, velocity, effort = doubles(), doubles(), doubles()
    return JointStateData(names, position, velocity, effort, sec * NS_PER_S + nanosec)


# --------------------------------------------------------------------------------------- encoding

_ENCAPSULATION_LE = b"\x00\x01\x00\x00"  # CDR_LE, options 0
_EMPTY_FRAME_ID = b"\x01\x00\x00\x00\x00"  # header.frame_id = "": length 1, the NUL


def _align(n: int, k: int) -> int:
    """Padding that aligns offset ``n`` (counted from the start of the buffer) to ``k`` bytes in CDR."""
    return -(n - _HEADER) % k


class JointStateCodec:
    """Encode and decode the JointStates of one fixed layout (names and array lengths) without building a
    message object: the control loop's hot path.

    The serialized message lives in one preallocated ``bytearray``; :attr:`position`, :attr:`velocity`
    and :attr:`effort` are writable float64 views into it, so a node fills them (or a compiled kernel
    writes into them) and :meth:`encode` stamps and returns the bytes to publish. :meth:`decode` reads a
    received buffer of the same layout into the same views in one copy, after checking that its length and
    name block equal the template's (a foreign publisher with other names or lengths gets ``False``, and
    the caller falls back to :func:`decode_joint_state` and matching by name).
    """

    def __init__(self, names: tuple[str, ...], n_position: int, n_velocity: int, n_effort: int) -> None:
        self.names = tuple(names)
        out = bytearray(_ENCAPSULATION_LE)
        out += b"\x00" * 8  # sec, nanosec
        out += _U32.pack(1) + b"\x00"  # frame_id = ""
        out += b"\x00" * _align(len(out), 4)
        # the bytes that carry meaning (counts, lengths, strings), as (start, end, bytes): padding between
        # them is whatever the writer left (rclpy's serializer leaves garbage), so only these are compared
        self._fixed: list[tuple[int, int, bytes]] = []
        self._fixed_add(out, _U32.pack(len(self.names)))
        for name in self.names:
            raw = name.encode("utf-8") + b"\x00"
            out += b"\x00" * _align(len(out), 4)
            self._fixed_add(out, _U32.pack(len(raw)) + raw)
        offsets: list[int] = []
        for n in (n_position, n_velocity, n_effort):
            out += b"\x00" * _align(len(out), 4)
            self._fixed_add(out, _U32.pack(n))
            if n:
                out += b"\x00" * _align(len(out), 8)
            offsets.append(len(out))
            out += b"\x00" * (8 * n)
        self.buffer = out
        sizes = (n_position, n_velocity, n_effort)
        self._arrays = [(off, 8 * n) for n, off in zip(sizes, offsets, strict=True) if n]
        self.position, self.velocity, self.effort = (
            np.frombuffer(out, dtype="<f8", count=n, offset=off) for n, off in zip(sizes, offsets, strict=True)
        )

    def _fixed_add(self, out: bytearray, field: bytes) -> None:
        self._fixed.append((len(out), len(out) + len(field), field))
        out += field

    @property
    def size(self) -> int:
        return len(self.buffer)

    def encode(self, stamp_ns: int) -> bytes:
        """The message with the current array values, stamped ``stamp_ns`` (a new ``bytes`` object)."""
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        _STAMP.pack_into(self.buffer, _HEADER, sec, nanosec)
        return bytes(self.buffer)

    def decode(self, data: bytes) -> int | None:
        """Read ``data`` into the views if it has this codec's layout (an empty frame_id, the same names and
        array lengths); returns its stamp [ns], else None."""
        if len(data) < self.size or data[1] not in _LITTLE_ENDIAN_KINDS or data[12:17] != _EMPTY_FRAME_ID:
            return None
        for start, end, field in self._fixed:
            if data[start:end] != field:
                return None
        buf = self.buffer
        for off, n in self._arrays:
            buf[off : off + n] = data[off : off + n]
        sec, nanosec = _STAMP.unpack_from(data, _HEADER)
        return int(sec * NS_PER_S + nanosec)


_CLOCK = struct.Struct("<4siI")


def encode_clock(t_ns: int) -> bytes:
    """A serialized ``rosgraph_msgs/msg/Clock``."""
    sec, nanosec = divmod(t_ns, NS_PER_S)
    return _CLOCK.pack(_ENCAPSULATION_LE, sec, nanosec)


def decode_clock(data: bytes) -> int:
    """Time [ns] of a serialized ``rosgraph_msgs/msg/Clock`` (or of any message starting with a stamp)."""
    if len(data) < _HEADER + 8 or data[1] not in _LITTLE_ENDIAN_KINDS:
        raise ValueError("not a little-endian CDR Clock")
    sec, nanosec = _STAMP.unpack_from(data, _HEADER)
    return int(sec * NS_PER_S + nanosec)


def encode_bool(value: bool) -> bytes:
    """A serialized ``std_msgs/msg/Bool``."""
    return _ENCAPSULATION_LE + (b"\x01" if value else b"\x00")


def decode_bool(data: bytes) -> bool:
    if len(data) < _HEADER + 1 or data[1] not in _LITTLE_ENDIAN_KINDS:
        raise ValueError("not a little-endian CDR Bool")
    return data[_HEADER] != 0
