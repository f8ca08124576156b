"""Write rosbag2 (Jazzy, MCAP storage) bag directories from serialized CDR messages.

A bag is a directory ``NAME/`` holding ``NAME_0.mcap`` (``NAME_1.mcap``… when split) and
``metadata.yaml``; see docs/bags.md for every field and where rosbag2 defines it. The writer takes the
raw CDR bytes a recorder receives (rclpy raw subscriptions hand over ``bytes``) and never imports rclpy.

Crash safety: every finished chunk goes to the OS in one unbuffered write, and a chunk is finished
when it reaches ``chunk_size`` bytes or spans ``chunk_interval_s`` of log time, so a SIGKILL loses at
most that much. Such a bag has no summary and no metadata.yaml; :func:`sava_ros.bag.repair` rebuilds
both, and :func:`sava_ros.bag.open_bag` reads it as it is.
"""

from __future__ import annotations

import contextlib
import operator
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Literal

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from sava_ros.bag._mcap import FileSink
from sava_ros.bag.errors import BagWriteError
from sava_ros.bag.metadata import (
    ROS_DISTRO,
    SERIALIZATION_FORMAT,
    FileStats,
    TopicStats,
    bag_metadata,
    dump_yaml,
    qos_text,
    write_metadata_file,
)
from sava_ros.bag.msgdefs import MsgSchema, load_schema
from sava_ros.bag.qos import QosSpec
from sava_ros.errors import BagError, ParameterError
from sava_ros.timebase import NS_PER_S

Compression = Literal["zstd", "lz4", "none"]
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
#: rosbag2_storage_mcap's documented example chunk size (rosbag2_storage_mcap/README.md).
DEFAULT_CHUNK_SIZE = 768 * 1024
#: rosbag2_storage_mcap ``get_minimum_split_file_size()``.
MIN_SPLIT_SIZE = 1024
PROFILE = "ros2"
LIBRARY = "sava_ros bag writer (mcap python)"
METADATA_RECORD = "rosbag2"
#: MCAP metadata record holding the bag's custom_data, written when each file is opened, so that the run's
#: description survives a writer killed before it wrote metadata.yaml (``sava bag repair`` reads it back).
CUSTOM_DATA_RECORD = "sava_custom_data"


def _ns(field: str, value: int) -> int:
    """A time as a u64 of nanoseconds; any integer type (numpy's too) is accepted, floats are not."""
    try:
        ns = operator.index(value)
    except TypeError:
        ns = -1
    if not 0 <= ns < 2**64:
        raise BagWriteError(f"{field}={value!r} is not a non-negative integer nanosecond time")
    return ns


@dataclass(frozen=True)
class ChannelSpec:
    """What one MCAP channel needs: topic, schema, and the metadata rosbag2 reads back."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    metadata: Mapping[str, str]
    message_encoding: str = SERIALIZATION_FORMAT


class McapFileWriter:
    """One ``.mcap`` file of a bag: header profile ``ros2``, chunked records, summary on close.

    Shared by :class:`BagWriter` and ``repair`` so both write the same layout.
    """

    def __init__(self, path: Path, *, compression: Compression, chunk_size: int, chunk_interval_ns: int | None) -> None:
        self.path = path
        try:
            self._sink = FileSink(path)
        except OSError as err:
            raise BagWriteError(f"cannot create {path}: {err}") from err
        # FileSink has the write/tell/flush the mcap writer uses; it is not an IO subclass on purpose
        # (the writer would wrap a raw file in a BufferedWriter and hold chunks back from the OS)
        self._mcap = McapWriter(
            self._sink,  # type: ignore[arg-type]
            chunk_size=chunk_size,
            compression=_COMPRESSION[compression],
        )
        self._mcap.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._chunk_interval_ns = chunk_interval_ns
        self._chunk_start: int | None = None
        self.channels: dict[str, int] = {}
        self.message_count = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None

    @property
    def size(self) -> int:
        """Bytes written to disk so far (the size rosbag2 compares with ``max_bagfile_size``)."""
        return self._sink.tell()

    def add_channel(self, spec: ChannelSpec) -> int:
        schema_id = 0 if not spec.schema_name else self._schemas.get(spec.schema_name)
        if schema_id is None:
            schema_id = self._mcap.register_schema(spec.schema_name, spec.schema_encoding, spec.schema_data)
            self._schemas[spec.schema_name] = schema_id
        channel_id = self._mcap.register_channel(spec.topic, spec.message_encoding, schema_id, dict(spec.metadata))
        self.channels[spec.topic] = channel_id
        return channel_id

    def write(self, channel_id: int, data: bytes | bytearray | memoryview, log_time: int, publish_time: int) -> None:
        before = self._sink.tell()
        # any bytes-like works: the chunk builder copies it into its buffer at once
        self._mcap.add_message(channel_id, log_time, data, publish_time, 0)  # type: ignore[arg-type]
        self.message_count += 1
        self.start_ns = log_time if self.start_ns is None else min(self.start_ns, log_time)
        self.end_ns = log_time if self.end_ns is None else max(self.end_ns, log_time)
        if self._sink.tell() != before:
            self._chunk_start = None  # the size limit closed a chunk holding this message
        elif self._chunk_start is None:
            self._chunk_start = log_time
        elif self._chunk_interval_ns is not None and log_time - self._chunk_start >= self._chunk_interval_ns:
            self.flush()

    def flush(self) -> None:
        """End the current chunk (if it holds messages) and write it out."""
        self._mcap.flush()
        self._chunk_start = None

    def stats(self) -> FileStats:
        start = self.start_ns or 0
        return FileStats(self.path.name, start, (self.end_ns or 0) - start, self.message_count)

    def abort(self) -> None:
        """Close the file as it is: no summary, no footer (the chunk being filled is dropped)."""
        with contextlib.suppress(OSError):
            self._sink.close()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record now (outside any chunk, flushed to the file at once)."""
        self._mcap.add_metadata(name, dict(data))

    def close(self, metadata: Mapping[str, object]) -> None:
        """Write the ``rosbag2`` metadata record, the summary and the footer, then close the file."""
        try:
            self._mcap.add_metadata(METADATA_RECORD, {"serialized_metadata": dump_yaml(dict(metadata))})
            self._mcap.finish()
        finally:
            self._sink.close()


@dataclass
class _Topic:
    name: str
    type: str
    qos_text: str
    schema: MsgSchema
    count: int = 0

    def channel(self) -> ChannelSpec:
        return ChannelSpec(
            topic=self.name,
            schema_name=self.schema.type,
            schema_encoding=self.schema.encoding,
            schema_data=self.schema.text.encode("utf-8"),
            metadata={"offered_qos_profiles": self.qos_text, "topic_type_hash": self.schema.type_hash},
        )


class BagWriter:
    """Writes one rosbag2 bag directory; thread-safe, also a context manager.

    ``path`` is the bag directory to create (it must not exist, or be empty). ``compression`` applies
    per chunk; ``split_size_bytes`` starts a new file once the current one reaches that size on disk,
    ``split_duration_s`` once a message's log time is more than that past the file's first message
    (both as rosbag2's SequentialWriter decides). Message types must have a checked-in schema
    (msg_schemas/); ``add_topic`` them before writing.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        compression: Compression = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        chunk_interval_s: float | None = 1.0,
        split_size_bytes: int | None = None,
        split_duration_s: float | None = None,
        custom_data: Mapping[str, str] | None = None,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ParameterError("compression", f"{compression!r} is not one of {sorted(_COMPRESSION)}")
        if chunk_size <= 0:
            raise ParameterError("chunk_size", f"{chunk_size} must be positive [bytes]")
        if chunk_interval_s is not None and chunk_interval_s <= 0:
            raise ParameterError("chunk_interval_s", f"{chunk_interval_s} must be positive [s] or None")
        if split_size_bytes is not None and split_size_bytes < MIN_SPLIT_SIZE:
            raise ParameterError(
                "split_size_bytes", f"{split_size_bytes} is below the MCAP minimum of {MIN_SPLIT_SIZE} bytes"
            )
        if split_duration_s is not None and split_duration_s <= 0:
            raise ParameterError("split_duration_s", f"{split_duration_s} must be positive [s] or None")
        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagWriteError(f"{self.path} already exists; choose a new bag name or delete it first")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise BagWriteError(f"cannot create bag directory {self.path}: {err}") from err
        self._compression: Compression = compression
        self._chunk_size = chunk_size
        self._chunk_interval_ns = None if chunk_interval_s is None else round(chunk_interval_s * NS_PER_S)
        self._split_size = split_size_bytes
        self._split_ns = None if split_duration_s is None else round(split_duration_s * NS_PER_S)
        self._custom_data = dict(custom_data or {})
        self._topics: dict[str, _Topic] = {}
        self._done: list[FileStats] = []
        self._lock = threading.Lock()
        self._closed = False
        self._file = self._open_file()

    def _open_file(self) -> McapFileWriter:
        index = len(self._done)
        file = McapFileWriter(
            self.path / f"{self.path.name}_{index}.mcap",
            compression=self._compression,
            chunk_size=self._chunk_size,
            chunk_interval_ns=self._chunk_interval_ns,
        )
        if self._custom_data:
            file.add_metadata(CUSTOM_DATA_RECORD, self._custom_data)
        return file

    @property
    def files(self) -> list[Path]:
        """Every file of the bag so far, in order."""
        return [self.path / f.path for f in self._done] + ([] if self._closed else [self._file.path])

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    @property
    def bytes_on_disk(self) -> int:
        """Size of the bag's files so far [bytes] (a chunk being filled is not on disk yet)."""
        return sum(p.stat().st_size for p in self.files if p.exists())

    def add_topic(self, name: str, type: str, qos: QosSpec | None = None) -> None:
        """Declare a topic of ``type`` (``pkg/msg/Type``) offered with ``qos``; repeating it is a no-op."""
        schema = load_schema(type)
        with self._lock:
            self._check_open()
            known = self._topics.get(name)
            if known is not None:
                if known.schema.type != schema.type:
                    raise BagWriteError(f"topic {name} is already recorded as {known.type}, not {type}")
                return
            topic = _Topic(name, schema.type, qos_text(qos or QosSpec()), schema)
            self._topics[name] = topic
            self._guarded(lambda: self._file.add_channel(topic.channel()))

    def write(
        self, topic: str, data: bytes | bytearray | memoryview, *, log_time_ns: int, publish_time_ns: int
    ) -> None:
        """Append one serialized message; ``log_time_ns`` = receive time, ``publish_time_ns`` = send time."""
        with self._lock:
            self._check_open()
            entry = self._topics.get(topic)
            if entry is None:
                raise BagWriteError(f"topic {topic} was not added; call add_topic({topic!r}, type, qos) first")
            log, pub = _ns("log_time_ns", log_time_ns), _ns("publish_time_ns", publish_time_ns)
            if self._should_split(log):
                self._guarded(self._split)
            channel = self._file.channels[topic]
            self._guarded(lambda: self._file.write(channel, data, log, pub))
            entry.count += 1

    def _should_split(self, log_time_ns: int) -> bool:
        f = self._file
        if f.message_count == 0:
            return False
        by_size = self._split_size is not None and f.size >= self._split_size
        by_time = self._split_ns is not None and f.start_ns is not None and log_time_ns - f.start_ns > self._split_ns
        return by_size or by_time

    def _split(self) -> None:
        self._done.append(self._file.stats())
        self._file.close(self._metadata(self._done))
        self._file = self._open_file()
        for topic in self._topics.values():
            self._file.add_channel(topic.channel())

    def _metadata(self, files: list[FileStats]) -> dict[str, object]:
        topics = [TopicStats(t.name, t.type, t.qos_text, t.schema.type_hash, t.count) for t in self._topics.values()]
        return bag_metadata(files=files, topics=topics, custom_data=self._custom_data, ros_distro=ROS_DISTRO)

    def flush(self) -> None:
        """Finish the chunk being filled and hand it to the OS, so it survives a crash of this process.

        Not an fsync: the data is safe from a killed process, not from a power cut. Each flush ends a
        chunk, so flushing much more often than ``chunk_interval_s`` costs compression ratio.
        """
        with self._lock:
            self._check_open()
            self._guarded(self._file.flush)

    def close(self) -> None:
        """Finish the last file (summary, index, metadata record) and write metadata.yaml; idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            files = [*self._done, self._file.stats()]
            metadata = self._metadata(files)
            self._guarded(lambda: self._file.close(metadata))
            self._done = files
            self._guarded(lambda: write_metadata_file(self.path, metadata))

    def abort(self) -> None:
        """Stop without finishing the bag; idempotent, never raises.

        For after a refused write (disk full, file-size limit): finishing would write a summary behind a
        possibly torn chunk and fail again. The file is closed as it is; every chunk written before stays
        readable (``sava bag info`` says "unfinished") and ``sava bag repair`` adds the index, summary and
        metadata.yaml once there is room. The chunk being filled is lost.
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._file.abort()

    def _check_open(self) -> None:
        if self._closed:
            raise BagWriteError(f"bag {self.path} is closed; open a new BagWriter to record more")

    def _guarded(self, action: Callable[[], object]) -> None:
        """Run a disk action, turning an OSError (disk full, removed directory) into a BagWriteError."""
        try:
            action()
        except BagError:
            raise
        except OSError as err:
            raise BagWriteError(f"writing bag {self.path} failed: {err}") from err

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if isinstance(exc, BagWriteError):
            self.abort()  # a refused write: finishing would only fail again and hide the first error
        else:
            self.close()
