"""Low-level MCAP access: a bounded, damage-tolerant record scanner and a crash-safe file sink.

The scanner parses records itself (MCAP spec, https://mcap.dev/spec) instead of using
``mcap.stream_reader`` because it must survive any input: every length is checked against the bytes
that remain and against :data:`RECORD_LIMIT` before anything is read or allocated, decompression is
bounded by the chunk's declared size, and a damaged chunk whose framing is intact is skipped so the
chunks after it stay readable. Where the framing itself is broken, a file with a valid (CRC-checked)
summary is resumed at the next chunk its chunk index lists; without one the scan stops there. Problems
are collected, not raised; callers decide.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Literal

import lz4.frame
import zstandard

MAGIC = b"\x89MCAP0\r\n"
#: Largest record or decompressed chunk the scanner will load (bounds memory on garbage input).
RECORD_LIMIT = 256 * 1024 * 1024
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, summary_crc

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
_KNOWN_OPS = frozenset(range(0x01, 0x10))


class MalformedError(Exception):
    """A record's content does not parse (internal; turned into a problem by the scanner)."""


@dataclass(frozen=True)
class Problem:
    """Something wrong in a file: ``truncated`` (ends early) or ``corrupt`` (bad bytes)."""

    kind: Literal["truncated", "corrupt"]
    offset: int
    detail: str


@dataclass(frozen=True)
class SchemaRecord:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelRecord:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class MessageRecord:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class Summary:
    """What the summary section of a finished file says (all ``None``/empty when absent)."""

    message_count: int | None = None
    message_start_time: int = 0
    message_end_time: int = 0
    channel_message_counts: dict[int, int] = field(default_factory=dict)
    schemas: dict[int, SchemaRecord] = field(default_factory=dict)
    channels: dict[int, ChannelRecord] = field(default_factory=dict)
    chunk_compressions: list[str] = field(default_factory=list)
    chunk_offsets: list[int] = field(default_factory=list)  # chunk record starts, ascending
    metadata_offsets: list[tuple[str, int, int]] = field(default_factory=list)  # name, offset, length


class _Cursor:
    """Little-endian field reader over one record's bytes; overruns raise :class:`MalformedError`."""

    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes | memoryview) -> None:
        self.buf = memoryview(buf)
        self.pos = 0

    def take(self, n: int) -> memoryview:
        if n < 0 or self.pos + n > len(self.buf):
            raise MalformedError(f"field of {n} bytes overruns the record ({len(self.buf) - self.pos} left)")
        out = self.buf[self.pos : self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return int(struct.unpack_from("<H", self.take(2))[0])

    def u32(self) -> int:
        return int(struct.unpack_from("<I", self.take(4))[0])

    def u64(self) -> int:
        return int(struct.unpack_from("<Q", self.take(8))[0])

    def string(self) -> str:
        try:
            return str(self.take(self.u32()), "utf-8")
        except UnicodeDecodeError as err:
            raise MalformedError(f"string is not UTF-8: {err}") from err

    def bytes32(self) -> bytes:
        return bytes(self.take(self.u32()))

    def str_map(self) -> dict[str, str]:
        sub = _Cursor(self.take(self.u32()))
        out: dict[str, str] = {}
        while sub.pos < len(sub.buf):
            key = sub.string()
            out[key] = sub.string()
        return out

    def u16_u64_map(self) -> dict[int, int]:
        sub = _Cursor(self.take(self.u32()))
        out: dict[int, int] = {}
        while sub.pos < len(sub.buf):
            key = sub.u16()
            out[key] = sub.u64()
        return out

    def rest(self) -> bytes:
        return bytes(self.take(len(self.buf) - self.pos))


def parse_schema(body: bytes | memoryview) -> SchemaRecord:
    c = _Cursor(body)
    return SchemaRecord(id=c.u16(), name=c.string(), encoding=c.string(), data=c.bytes32())


def parse_channel(body: bytes | memoryview) -> ChannelRecord:
    c = _Cursor(body)
    return ChannelRecord(
        id=c.u16(), schema_id=c.u16(), topic=c.string(), message_encoding=c.string(), metadata=c.str_map()
    )


def parse_message(body: bytes | memoryview) -> MessageRecord:
    c = _Cursor(body)
    return MessageRecord(channel_id=c.u16(), sequence=c.u32(), log_time=c.u64(), publish_time=c.u64(), data=c.rest())


def parse_metadata(body: bytes | memoryview) -> tuple[str, dict[str, str]]:
    c = _Cursor(body)
    return c.string(), c.str_map()


def decompress_chunk(body: bytes | memoryview) -> bytes:
    """The records inside a Chunk record body, decompressed and CRC-checked (else MalformedError)."""
    c = _Cursor(body)
    c.u64()  # message_start_time
    c.u64()  # message_end_time
    size = c.u64()
    crc = c.u32()
    compression = c.string()
    data = c.take(c.u64())
    if size > RECORD_LIMIT:
        raise MalformedError(f"chunk claims {size} uncompressed bytes, more than the {RECORD_LIMIT} limit")
    try:
        if compression == "":
            out = bytes(data)
        elif compression == "zstd":
            with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data)) as reader:
                out = reader.read(size + 1)
        elif compression == "lz4":
            out = lz4.frame.LZ4FrameDecompressor().decompress(bytes(data), max_length=size + 1)
        else:
            raise MalformedError(f"unsupported chunk compression {compression!r}")
    except (zstandard.ZstdError, RuntimeError, ValueError) as err:
        raise MalformedError(f"{compression} chunk does not decompress: {err}") from err
    if len(out) != size:
        raise MalformedError(f"chunk decompresses to {len(out)} bytes, its header says {size}")
    if crc != 0 and zlib.crc32(out) != crc:
        raise MalformedError(f"chunk CRC mismatch (stored {crc:#010x}, computed {zlib.crc32(out):#010x})")
    return out


class Scanner:
    """Reads one MCAP file front to back, tolerating damage.

    Iterate :meth:`records` for ``SchemaRecord``/``ChannelRecord``/``MessageRecord`` and top-level
    metadata (``("metadata", name, dict)``) in file order, chunks opened. Afterwards ``problems`` lists
    what was wrong and ``complete`` says whether the footer and closing magic were reached.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.problems: list[Problem] = []
        self.complete = False
        self.chunk_compressions: set[str] = set()
        self._summary: Summary | Literal[False] | None = False

    def _problem(self, kind: Literal["truncated", "corrupt"], offset: int, detail: str) -> None:
        self.problems.append(Problem(kind, offset, detail))

    def records(
        self,
    ) -> Iterator[SchemaRecord | ChannelRecord | MessageRecord | tuple[str, str, dict[str, str]]]:
        with open(self.path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            yield from self._scan(f, size)

    def _scan(
        self, f: BinaryIO, size: int
    ) -> Iterator[SchemaRecord | ChannelRecord | MessageRecord | tuple[str, str, dict[str, str]]]:
        if f.read(len(MAGIC)) != MAGIC:
            self._problem("corrupt", 0, "does not start with the MCAP magic (not an MCAP file)")
            return
        offset = len(MAGIC)
        in_summary = False
        while True:
            if offset == size:
                self._problem("truncated", offset, "file ends without a footer (the writer did not close it)")
                return
            if offset + 9 > size:
                self._problem("truncated", offset, f"file ends inside a record header ({size - offset} bytes)")
                return
            f.seek(offset)
            opcode, length = struct.unpack("<BQ", f.read(9))
            end = offset + 9 + length
            broken = None
            if opcode not in _KNOWN_OPS and opcode < 0x80:
                broken = f"invalid record opcode {opcode:#04x} (not a record boundary)"
            elif length > RECORD_LIMIT:
                broken = f"record length {length} exceeds the {RECORD_LIMIT} limit"
            elif end > size:
                broken = f"record of {length} bytes cut off after {size - offset - 9} bytes"
            if broken is not None:
                summary = self._index()
                if summary is None:  # nothing tells where the next record starts
                    self._problem("truncated" if end > size and length <= RECORD_LIMIT else "corrupt", offset, broken)
                    return
                resume = next((c for c in summary.chunk_offsets if c > offset), None)
                self._problem("corrupt", offset, broken + ("; resumed at the next indexed chunk" if resume else ""))
                if resume is None or in_summary:
                    return
                yield from summary.schemas.values()  # the broken part may have declared them
                yield from summary.channels.values()
                offset = resume
                continue
            if opcode == OP_FOOTER:
                self._footer(f, offset, end)
                return
            if opcode == OP_DATA_END:
                in_summary = True  # the summary repeats schemas and channels; they were already seen
            elif not in_summary and opcode in (OP_CHUNK, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_METADATA):
                body = f.read(length)
                try:
                    yield from self._record(opcode, body, offset)
                except MalformedError as err:
                    self._problem("corrupt", offset, f"{_OP_NAMES[opcode]} record: {err}")
            offset = end

    def _index(self) -> Summary | None:
        """The file's summary (CRC-checked), read once, to step over a broken record to the next chunk."""
        if self._summary is False:
            self._summary = read_summary(self.path)
        return self._summary

    def _footer(self, f: BinaryIO, offset: int, end: int) -> None:
        """Check the closing magic and the summary CRC (a bad summary would mislead indexed readers)."""
        f.seek(offset)
        footer = f.read(end - offset)
        if f.read(len(MAGIC)) != MAGIC:
            self._problem("truncated", end, "footer is not followed by the closing magic")
            return
        if len(footer) < _FOOTER_SIZE:
            self._problem("corrupt", offset, "footer record is too short")
            return
        summary_start, _, crc = struct.unpack_from("<QQI", footer, 9)
        if crc != 0 and len(MAGIC) <= summary_start <= offset and offset - summary_start <= RECORD_LIMIT:
            f.seek(summary_start)
            if zlib.crc32(f.read(offset - summary_start) + footer[:25]) != crc:
                self._problem("corrupt", summary_start, "summary section fails its CRC")
                return
        self.complete = True

    def _record(
        self, opcode: int, body: bytes, offset: int
    ) -> Iterator[SchemaRecord | ChannelRecord | MessageRecord | tuple[str, str, dict[str, str]]]:
        if opcode == OP_CHUNK:
            c = _Cursor(body)
            c.take(28)
            self.chunk_compressions.add(c.string())
            inner = decompress_chunk(body)
            pos = 0
            while pos < len(inner):
                if pos + 9 > len(inner):
                    raise MalformedError("chunk ends inside a record header")
                op, n = struct.unpack_from("<BQ", inner, pos)
                if pos + 9 + n > len(inner):
                    raise MalformedError(f"record of {n} bytes overruns the chunk")
                sub = memoryview(inner)[pos + 9 : pos + 9 + n]
                if op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE):
                    yield from self._record(op, bytes(sub), offset)
                pos += 9 + n
        elif opcode == OP_SCHEMA:
            yield parse_schema(body)
        elif opcode == OP_CHANNEL:
            yield parse_channel(body)
        elif opcode == OP_MESSAGE:
            yield parse_message(body)
        else:
            name, data = parse_metadata(body)
            yield ("metadata", name, data)


_OP_NAMES = {
    OP_CHUNK: "Chunk",
    OP_SCHEMA: "Schema",
    OP_CHANNEL: "Channel",
    OP_MESSAGE: "Message",
    OP_METADATA: "Metadata",
}


def check_magic(path: Path) -> bool:
    """True if the file starts with the MCAP magic."""
    with open(path, "rb") as f:
        return f.read(len(MAGIC)) == MAGIC


def read_summary(path: Path) -> Summary | None:
    """The summary section of a finished file, or ``None`` if it has no valid footer and summary."""
    section = _summary_section(path)
    return None if section is None else _parse_summary(section)


def _summary_section(path: Path) -> bytes | None:
    """The summary section's bytes as the footer locates them, CRC-checked; ``None`` without a valid footer."""
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size < 2 * len(MAGIC) + _FOOTER_SIZE:
            return None
        f.seek(size - len(MAGIC) - _FOOTER_SIZE)
        tail = f.read(_FOOTER_SIZE + len(MAGIC))
        if tail[-len(MAGIC) :] != MAGIC or tail[0] != OP_FOOTER:
            return None
        summary_start, _offsets_start, summary_crc = struct.unpack_from("<QQI", tail, 9)
        footer_at = size - len(MAGIC) - _FOOTER_SIZE
        if summary_start == 0 or not len(MAGIC) <= summary_start <= footer_at:
            return None
        if footer_at - summary_start > RECORD_LIMIT:
            return None
        f.seek(summary_start)
        section = f.read(footer_at - summary_start)
    if summary_crc != 0 and zlib.crc32(section + tail[: 1 + 8 + 16]) != summary_crc:
        return None
    return section


def _parse_summary(section: bytes) -> Summary | None:
    """The records of a summary section; ``None`` if one overruns it or does not parse."""
    out = Summary()
    pos = 0
    try:
        while pos < len(section):
            if pos + 9 > len(section):
                return None
            op, n = struct.unpack_from("<BQ", section, pos)
            body = memoryview(section)[pos + 9 : pos + 9 + n]
            if len(body) != n:
                return None
            _take_summary_record(out, op, body)
            pos += 9 + n
    except MalformedError:
        return None
    out.chunk_offsets.sort()
    return out


def _take_summary_record(out: Summary, op: int, body: memoryview) -> None:
    """Add what one summary record says to ``out`` (records the reader does not use are skipped)."""
    if op == OP_SCHEMA:
        s = parse_schema(body)
        out.schemas[s.id] = s
    elif op == OP_CHANNEL:
        ch = parse_channel(body)
        out.channels[ch.id] = ch
    elif op == OP_STATISTICS:
        c = _Cursor(body)
        out.message_count = c.u64()
        c.take(2 + 4 + 4 + 4 + 4)
        out.message_start_time = c.u64()
        out.message_end_time = c.u64()
        out.channel_message_counts = c.u16_u64_map()
    elif op == OP_CHUNK_INDEX:
        c = _Cursor(body)
        c.take(8 * 2)
        out.chunk_offsets.append(c.u64())
        c.take(8)
        c.take(c.u32())  # message index offsets
        c.u64()
        out.chunk_compressions.append(c.string())
    elif op == OP_METADATA_INDEX:
        c = _Cursor(body)
        off, length = c.u64(), c.u64()
        out.metadata_offsets.append((c.string(), off, length))


def read_metadata_record(path: Path, offset: int, length: int) -> tuple[str, dict[str, str]] | None:
    """One Metadata record at a summary-indexed offset, or ``None`` if it is not one."""
    if length > RECORD_LIMIT:
        return None
    with open(path, "rb") as f:
        f.seek(offset)
        raw = f.read(length)
    if len(raw) < 9 or raw[0] != OP_METADATA:
        return None
    try:
        return parse_metadata(memoryview(raw)[9:])
    except MalformedError:
        return None


class FileSink:
    """Unbuffered output for ``mcap.writer.Writer``: every record group it emits reaches the OS at once.

    The mcap writer emits a finished chunk and its message indexes in one ``write``; going straight to
    ``os.write`` means a SIGKILL loses at most the chunk still being filled, never a finished one. The
    byte count doubles as the file size rosbag2 compares with ``max_bagfile_size``.
    """

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing is buffered here; present because the mcap writer calls it."""

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
