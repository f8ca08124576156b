"""The SAVA rig serial protocol, version 1.0: framing, CRC, messages (pure functions, no I/O).

The normative description (tables, timing, fail-safe rules for the firmware) is ``docs/hardware.md``;
this module is its executable form and the two must agree.

Frame on the wire: ``0x00 | COBS(type u8, seq u16, len u8, payload[len], crc32 u32) | 0x00``, all
little-endian, CRC-32/ISO-HDLC (``zlib.crc32``) over type..payload.

Why COBS: 0x00 never occurs inside an encoded frame, so a receiver resynchronises at the very next 0x00
after any garbage, with no escape state to lose and a fixed worst-case overhead (1 byte per 254). The
leading 0x00 ends whatever garbage preceded the frame, so a frame after noise is not lost with it. The
explicit length makes a truncated or merged frame fail deterministically; CRC-32 (rather than CRC-16)
because a flipped COBS code byte rearranges the whole frame and then only the CRC's 2^-32 stands
between that frame and acceptance; it is one table or a hardware unit on every 32-bit MCU.

Messages: bit 7 of the type says who sends it (0 host, 1 device). Each has a frozen dataclass with
``payload()`` and ``from_payload()``; :func:`encode` and :func:`decode` go between messages and frames.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections import Counter
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag
from typing import ClassVar

import numpy as np

from sava_ros.hardware.base import CHANNELS
from sava_ros.hardware.errors import ProtocolError

PROTOCOL_MAJOR = 1
PROTOCOL_MINOR = 0

DELIMITER = b"\x00"
_HEADER = struct.Struct("<BHB")  # type, seq, payload length
_CRC = struct.Struct("<I")
MAX_PAYLOAD = 255
#: Longest decoded frame and its longest COBS encoding (one code byte per 254 data bytes, plus one).
MAX_FRAME = _HEADER.size + MAX_PAYLOAD + _CRC.size
MAX_ENCODED = MAX_FRAME + MAX_FRAME // 254 + 1
SEQ_MODULO = 1 << 16
#: Sequence number a NAK carries when the rejected frame was too corrupt to read one.
SEQ_UNKNOWN = 0xFFFF


class MsgType(IntEnum):
    HELLO_REQ = 0x01  # host -> device: start / restart the session
    COMMAND = 0x10  # host -> device: valve areas
    HOST_HEARTBEAT = 0x20  # host -> device: link check, answered by ACK (does NOT feed the command watchdog)
    HELLO = 0x81  # device -> host: identity, version, valves, sensor map, fail-safe
    SAMPLE = 0x90  # device -> host: sensor values
    HEARTBEAT = 0xA0  # device -> host: status, every 100 ms at least
    FAULT = 0xB0  # device -> host: a fault raised or cleared
    ACK = 0xC0  # device -> host: a host frame was accepted
    NAK = 0xC1  # device -> host: a host frame was refused


class Status(IntFlag):
    """Device status bits (SAMPLE and HEARTBEAT)."""

    FAILSAFE = 0x01  # the valves are at the device's fail-safe opening (no command yet, or its watchdog)
    FAULT_ACTIVE = 0x02  # at least one device fault is raised


class NakReason(IntEnum):
    CORRUPT = 1  # CRC/COBS/length failure; seq = SEQ_UNKNOWN
    UNKNOWN_TYPE = 2
    BAD_LENGTH = 3
    BAD_VALUE = 4  # e.g. a non-finite area, wrong number of valves
    NO_SESSION = 5  # a COMMAND before a HELLO_REQ
    VERSION = 6  # HELLO_REQ with another major version


# ------------------------------------------------------------------------------------------ COBS


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: the result has no 0x00."""
    out = bytearray()
    for block in data.split(b"\x00"):  # every block but the last was followed by a zero
        while len(block) >= 254:
            out.append(0xFF)
            out += block[:254]
            block = block[254:]
        out.append(len(block) + 1)
        out += block
    return bytes(out)


def cobs_decode(encoded: bytes) -> bytes:
    """Inverse of :func:`cobs_encode`; raises ProtocolError on a malformed encoding."""
    if b"\x00" in encoded:
        raise ProtocolError("COBS: zero byte inside a frame", reason="cobs")
    out = bytearray()
    i, n = 0, len(encoded)
    while i < n:
        code = encoded[i]
        end = i + code
        if end > n:
            raise ProtocolError("COBS: code byte points past the end of the frame", reason="cobs")
        out += encoded[i + 1 : end]
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)


# ---------------------------------------------------------------------------------------- frames


@dataclass(frozen=True)
class Frame:
    type: int
    seq: int
    payload: bytes


def crc32(data: bytes) -> int:
    """CRC-32/ISO-HDLC: poly 0x04C11DB7 reflected, init and xorout 0xFFFFFFFF, check 0xCBF43926."""
    return zlib.crc32(data) & 0xFFFFFFFF


def encode_frame(msg_type: int, seq: int, payload: bytes) -> bytes:
    """The bytes on the wire, delimiters included."""
    if not 0 <= msg_type <= 0xFF or not 0 <= seq < SEQ_MODULO:
        raise ValueError(f"type {msg_type} or seq {seq} out of range")
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = _HEADER.pack(msg_type, seq, len(payload)) + payload
    return DELIMITER + cobs_encode(body + _CRC.pack(crc32(body))) + DELIMITER


def decode_frame(encoded: bytes) -> Frame:
    """A frame from the bytes between two delimiters; raises ProtocolError naming what failed."""
    if len(encoded) > MAX_ENCODED:
        raise ProtocolError(f"frame of {len(encoded)} encoded bytes exceeds {MAX_ENCODED}", reason="overlong")
    body = cobs_decode(encoded)
    if len(body) < _HEADER.size + _CRC.size:
        raise ProtocolError(f"frame of {len(body)} bytes is shorter than header + CRC", reason="short")
    (crc,) = _CRC.unpack_from(body, len(body) - _CRC.size)
    if crc32(body[: -_CRC.size]) != crc:
        raise ProtocolError("CRC mismatch", reason="crc")
    msg_type, seq, length = _HEADER.unpack_from(body)
    if length != len(body) - _HEADER.size - _CRC.size:
        raise ProtocolError(f"length field {length} does not match the {len(body) - 8} payload bytes", reason="length")
    return Frame(msg_type, seq, bytes(body[_HEADER.size : -_CRC.size]))


@dataclass
class ParserCounters:
    frames: int = 0
    corrupt: Counter[str] = field(default_factory=Counter)  # by reason: cobs, crc, length, short, overlong
    bytes_discarded: int = 0

    @property
    def corrupt_total(self) -> int:
        return sum(self.corrupt.values())


class FrameParser:
    """Streaming parser: feed any chunks of bytes, get the valid frames; never raises on input bytes.

    A chunk between delimiters that is not a valid frame is dropped and counted by reason; a run longer
    than any frame without a delimiter is dropped as it grows (memory stays bounded).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._overlong = False
        self.counters = ParserCounters()

    def feed(self, data: bytes) -> list[Frame]:
        frames: list[Frame] = []
        start = 0
        while True:
            end = data.find(DELIMITER, start)
            if end < 0:
                self._append(data[start:])
                return frames
            self._append(data[start:end])
            chunk, overlong = bytes(self._buf), self._overlong
            self._buf.clear()
            self._overlong = False
            start = end + 1
            if overlong:
                continue  # already counted when it overflowed
            if not chunk:
                continue  # back-to-back delimiters
            try:
                frames.append(decode_frame(chunk))
                self.counters.frames += 1
            except ProtocolError as err:
                self.counters.corrupt[err.reason] += 1
                self.counters.bytes_discarded += len(chunk) + 1

    def _append(self, data: bytes) -> None:
        if self._overlong:
            self.counters.bytes_discarded += len(data)
            return
        self._buf += data
        if len(self._buf) > MAX_ENCODED:
            self.counters.corrupt["overlong"] += 1
            self.counters.bytes_discarded += len(self._buf)
            self._buf.clear()
            self._overlong = True


# -------------------------------------------------------------------------------------- messages


def _f32_tuple(values: tuple[float, ...] | list[float] | np.ndarray) -> tuple[float, ...]:
    """Values as float32-representable floats, so that a message equals its decoded self."""
    return tuple(float(v) for v in np.asarray(values, dtype=np.float32).reshape(-1))


def _check_len(payload: bytes, n: int, what: str) -> None:
    if len(payload) != n:
        raise ProtocolError(f"{what} payload must be {n} bytes, got {len(payload)}")


@dataclass(frozen=True)
class HelloRequest:
    """Host -> device: open a session; the device answers with its HELLO (or NAK VERSION)."""

    TYPE: ClassVar[MsgType] = MsgType.HELLO_REQ
    _S: ClassVar[struct.Struct] = struct.Struct("<BB")
    major: int = PROTOCOL_MAJOR
    minor: int = PROTOCOL_MINOR

    def payload(self) -> bytes:
        return self._S.pack(self.major, self.minor)

    @classmethod
    def from_payload(cls, payload: bytes) -> HelloRequest:
        _check_len(payload, cls._S.size, "HELLO_REQ")
        return cls(*cls._S.unpack(payload))


@dataclass(frozen=True)
class Hello:
    """Device -> host: who it is and what it has. Sent on boot (unsolicited) and to answer HELLO_REQ."""

    TYPE: ClassVar[MsgType] = MsgType.HELLO
    _S: ClassVar[struct.Struct] = struct.Struct("<BBIIBBHBBHHH")
    device_id: int
    boot_id: int  # random per boot: a new value means the device restarted
    firmware: tuple[int, int, int]  # major, minor, patch
    sensor_mask: int  # bit k = CHANNELS[k] is measured and present in every SAMPLE
    sample_rate_hz: int
    command_timeout_ms: int  # the device's own command watchdog
    area_min: tuple[float, ...]  # per valve [m^2]
    area_max: tuple[float, ...]
    failsafe: tuple[float, ...]  # the opening the device goes to on its own [m^2]
    onoff_mask: int = 0  # bit i = valve i is an on/off valve (opens when area >= (min + max) / 2)
    major: int = PROTOCOL_MAJOR
    minor: int = PROTOCOL_MINOR

    def __post_init__(self) -> None:
        for name in ("area_min", "area_max", "failsafe"):
            object.__setattr__(self, name, _f32_tuple(getattr(self, name)))
        if not len(self.area_min) == len(self.area_max) == len(self.failsafe):
            raise ValueError("area_min, area_max and failsafe need one value per valve")

    @property
    def n_valves(self) -> int:
        return len(self.area_min)

    def payload(self) -> bytes:
        n = self.n_valves
        head = self._S.pack(
            self.major,
            self.minor,
            self.device_id,
            self.boot_id,
            *self.firmware,
            n,
            self.onoff_mask,
            self.sensor_mask,
            self.sample_rate_hz,
            self.command_timeout_ms,
        )
        return head + struct.pack(f"<{3 * n}f", *self.area_min, *self.area_max, *self.failsafe)

    @classmethod
    def from_payload(cls, payload: bytes) -> Hello:
        if len(payload) < cls._S.size:
            raise ProtocolError(f"HELLO payload of {len(payload)} bytes is shorter than {cls._S.size}")
        (major, minor, device_id, boot_id, fw_major, fw_minor, fw_patch, n, onoff, mask, rate, timeout) = (
            cls._S.unpack_from(payload)
        )
        _check_len(payload, cls._S.size + 12 * n, "HELLO")
        areas = struct.unpack_from(f"<{3 * n}f", payload, cls._S.size)
        return cls(
            device_id=device_id,
            boot_id=boot_id,
            firmware=(fw_major, fw_minor, fw_patch),
            sensor_mask=mask,
            sample_rate_hz=rate,
            command_timeout_ms=timeout,
            area_min=areas[:n],
            area_max=areas[n : 2 * n],
            failsafe=areas[2 * n :],
            onoff_mask=onoff,
            major=major,
            minor=minor,
        )


@dataclass(frozen=True)
class Command:
    """Host -> device: valve areas [m^2] as float32, seat then suspension. Feeds the device watchdog."""

    TYPE: ClassVar[MsgType] = MsgType.COMMAND
    areas: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "areas", _f32_tuple(self.areas))
        if not all(math.isfinite(a) and a >= 0 for a in self.areas):
            raise ValueError(f"COMMAND areas must be finite and >= 0, got {self.areas}")

    def payload(self) -> bytes:
        return struct.pack(f"<{len(self.areas)}f", *self.areas)

    @classmethod
    def from_payload(cls, payload: bytes) -> Command:
        if len(payload) % 4:
            raise ProtocolError(f"COMMAND payload of {len(payload)} bytes is not a whole number of float32")
        try:
            return cls(struct.unpack(f"<{len(payload) // 4}f", payload))
        except ValueError as err:
            raise ProtocolError(str(err), reason="value") from err


@dataclass(frozen=True)
class HostHeartbeat:
    """Host -> device: link check; the device answers ACK. Never resets the device's command watchdog."""

    TYPE: ClassVar[MsgType] = MsgType.HOST_HEARTBEAT

    def payload(self) -> bytes:
        return b""

    @classmethod
    def from_payload(cls, payload: bytes) -> HostHeartbeat:
        _check_len(payload, 0, "HOST_HEARTBEAT")
        return cls()


def _popcount(mask: int) -> int:
    return bin(mask).count("1")


@dataclass(frozen=True)
class SampleMsg:
    """Device -> host: the measured channels (those in ``mask``, in CHANNELS order) as float32."""

    TYPE: ClassVar[MsgType] = MsgType.SAMPLE
    _S: ClassVar[struct.Struct] = struct.Struct("<QHBH")
    t_us: int  # device clock [us] since its boot
    cmd_seq: int  # seq of the last COMMAND applied (SEQ_UNKNOWN before the first)
    status: int  # Status bits
    mask: int
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.mask >> len(CHANNELS):
            raise ValueError(f"sensor mask {self.mask:#x} has bits beyond the {len(CHANNELS)} channels")
        object.__setattr__(self, "values", _f32_tuple(self.values))
        if len(self.values) != _popcount(self.mask):
            raise ValueError(f"{len(self.values)} values for a mask of {_popcount(self.mask)} channels")

    @classmethod
    def from_channels(cls, channels: np.ndarray, *, t_us: int, cmd_seq: int, status: int, mask: int) -> SampleMsg:
        """From a full (len(CHANNELS),) vector; only the channels in ``mask`` are sent."""
        picked = [float(channels[k]) for k in range(len(CHANNELS)) if mask >> k & 1]
        return cls(t_us=t_us, cmd_seq=cmd_seq, status=status, mask=mask, values=tuple(picked))

    def channels(self) -> np.ndarray:
        """The full (len(CHANNELS),) vector, NaN for the channels not in the mask."""
        out = np.full(len(CHANNELS), np.nan)
        present = [k for k in range(len(CHANNELS)) if self.mask >> k & 1]
        out[present] = self.values
        return out

    def payload(self) -> bytes:
        return self._S.pack(self.t_us, self.cmd_seq, self.status, self.mask) + struct.pack(
            f"<{len(self.values)}f", *self.values
        )

    @classmethod
    def from_payload(cls, payload: bytes) -> SampleMsg:
        if len(payload) < cls._S.size:
            raise ProtocolError(f"SAMPLE payload of {len(payload)} bytes is shorter than {cls._S.size}")
        t_us, cmd_seq, status, mask = cls._S.unpack_from(payload)
        n = _popcount(mask)
        _check_len(payload, cls._S.size + 4 * n, "SAMPLE")
        try:
            return cls(t_us, cmd_seq, status, mask, struct.unpack_from(f"<{n}f", payload, cls._S.size))
        except ValueError as err:
            raise ProtocolError(str(err)) from err


@dataclass(frozen=True)
class Heartbeat:
    """Device -> host, at least every 100 ms: status and the device's count of corrupt frames received."""

    TYPE: ClassVar[MsgType] = MsgType.HEARTBEAT
    _S: ClassVar[struct.Struct] = struct.Struct("<QBH")
    t_us: int
    status: int
    rx_corrupt: int  # saturates at 0xFFFF

    def payload(self) -> bytes:
        return self._S.pack(self.t_us, self.status, self.rx_corrupt)

    @classmethod
    def from_payload(cls, payload: bytes) -> Heartbeat:
        _check_len(payload, cls._S.size, "HEARTBEAT")
        return cls(*cls._S.unpack(payload))


@dataclass(frozen=True)
class FaultMsg:
    """Device -> host: fault ``code`` (device-specific) raised (active) or cleared, with UTF-8 text."""

    TYPE: ClassVar[MsgType] = MsgType.FAULT
    _S: ClassVar[struct.Struct] = struct.Struct("<QHB")
    t_us: int
    code: int
    active: bool
    text: str = ""

    def payload(self) -> bytes:
        text = self.text.encode("utf-8")
        if len(text) > MAX_PAYLOAD - self._S.size:
            raise ValueError(f"FAULT text of {len(text)} bytes exceeds {MAX_PAYLOAD - self._S.size}")
        return self._S.pack(self.t_us, self.code, int(self.active)) + text

    @classmethod
    def from_payload(cls, payload: bytes) -> FaultMsg:
        if len(payload) < cls._S.size:
            raise ProtocolError(f"FAULT payload of {len(payload)} bytes is shorter than {cls._S.size}")
        t_us, code, active = cls._S.unpack_from(payload)
        return cls(t_us, code, bool(active), payload[cls._S.size :].decode("utf-8", errors="replace"))


@dataclass(frozen=True)
class Ack:
    """Device -> host: the host frame (seq, type) was accepted."""

    TYPE: ClassVar[MsgType] = MsgType.ACK
    _S: ClassVar[struct.Struct] = struct.Struct("<HB")
    seq: int
    type: int

    def payload(self) -> bytes:
        return self._S.pack(self.seq, self.type)

    @classmethod
    def from_payload(cls, payload: bytes) -> Ack:
        _check_len(payload, cls._S.size, "ACK")
        return cls(*cls._S.unpack(payload))


@dataclass(frozen=True)
class Nak:
    """Device -> host: the host frame (seq, type) was refused for ``reason`` (a NakReason value)."""

    TYPE: ClassVar[MsgType] = MsgType.NAK
    _S: ClassVar[struct.Struct] = struct.Struct("<HBB")
    seq: int
    type: int
    reason: int

    def payload(self) -> bytes:
        return self._S.pack(self.seq, self.type, self.reason)

    @classmethod
    def from_payload(cls, payload: bytes) -> Nak:
        _check_len(payload, cls._S.size, "NAK")
        return cls(*cls._S.unpack(payload))


Message = HelloRequest | Hello | Command | HostHeartbeat | SampleMsg | Heartbeat | FaultMsg | Ack | Nak
MESSAGES: dict[int, type[Message]] = {
    cls.TYPE: cls for cls in (HelloRequest, Hello, Command, HostHeartbeat, SampleMsg, Heartbeat, FaultMsg, Ack, Nak)
}


def encode(msg: Message, seq: int) -> bytes:
    """The wire bytes of ``msg`` with sequence number ``seq``."""
    return encode_frame(msg.TYPE, seq, msg.payload())


def decode(frame: Frame) -> Message:
    """The message of a valid frame; raises ProtocolError for an unknown type or a bad payload."""
    cls = MESSAGES.get(frame.type)
    if cls is None:
        raise ProtocolError(f"unknown message type {frame.type:#04x}", reason="type")
    try:
        return cls.from_payload(frame.payload)
    except struct.error as err:
        raise ProtocolError(f"{cls.__name__}: {err}") from err


def seq_delta(new: int, last: int) -> int:
    """Frames between two sequence numbers modulo 2^16 (1 = consecutive)."""
    return (new - last) % SEQ_MODULO
