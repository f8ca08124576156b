"""``sava bag repair``: make an unfinished or damaged bag valid again.

A writer that was SIGKILLed leaves ``NAME_N.mcap`` files without summary, index and footer, and no
metadata.yaml. Repair scans every file; a file that is sound is kept as it is, any other is rewritten
into a fresh indexed MCAP (same layout as :class:`~sava_ros.bag.writer.BagWriter`: schemas, channels
with their QoS and type-hash metadata, chunks, summary, ``rosbag2`` metadata record) holding every
message that could be read. Then metadata.yaml is rebuilt from what the files hold. The damaged
originals are kept as ``NAME_N.mcap.orig`` unless ``keep_original=False``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import yaml

from sava_ros.bag._mcap import ChannelRecord, MessageRecord, Scanner, SchemaRecord
from sava_ros.bag.metadata import (
    SERIALIZATION_FORMAT,
    FileStats,
    TopicStats,
    bag_metadata,
    write_metadata_file,
)
from sava_ros.bag.reader import BagProblem, open_bag
from sava_ros.bag.writer import (
    CUSTOM_DATA_RECORD,
    DEFAULT_CHUNK_SIZE,
    METADATA_RECORD,
    ChannelSpec,
    Compression,
    McapFileWriter,
)

ORIGINAL_SUFFIX = ".orig"
_TMP_SUFFIX = ".repairing"


@dataclass(frozen=True)
class RepairedFile:
    """One file after repair: messages it now holds, whether it was rewritten, and what was wrong."""

    name: str
    message_count: int
    rewritten: bool
    problems: tuple[BagProblem, ...]


@dataclass(frozen=True)
class RepairReport:
    """What :func:`repair` did to a bag."""

    path: Path
    files: tuple[RepairedFile, ...]
    metadata_written: bool

    @property
    def message_count(self) -> int:
        return sum(f.message_count for f in self.files)

    @property
    def changed(self) -> bool:
        return self.metadata_written or any(f.rewritten for f in self.files)


@dataclass
class _TopicAcc:
    type: str
    qos_text: str
    type_hash: str
    serialization_format: str
    count: int = 0


def _compression_of(codecs: set[str]) -> Compression:
    """Keep the original codec when it is one we write, else zstd."""
    for codec, name in (("zstd", "zstd"), ("lz4", "lz4"), ("", "none")):
        if codec in codecs:
            return name  # type: ignore[return-value]
    return "zstd"


def _take_custom_data(custom: dict[str, str], name: str, data: dict[str, str]) -> None:
    """Collect the bag's custom_data (the run description) from a file's metadata records: the record
    written when the file was opened, or the ``rosbag2`` record of a closed file."""
    if name == CUSTOM_DATA_RECORD:
        for key, value in data.items():
            custom.setdefault(key, value)
    elif name == METADATA_RECORD:
        try:
            found = yaml.safe_load(data.get("serialized_metadata", "")) or {}
        except yaml.YAMLError:
            return
        listed = found.get("custom_data") if isinstance(found, dict) else None
        if isinstance(listed, dict):
            for key, value in listed.items():
                if isinstance(key, str) and isinstance(value, str):
                    custom.setdefault(key, value)


def _rewrite(
    src: Path,
    topics: dict[str, _TopicAcc],
    done: list[FileStats],
    custom: dict[str, str],
    *,
    chunk_size: int,
    keep_original: bool,
) -> tuple[FileStats, list[BagProblem]]:
    """Copy every readable message of ``src`` into a fresh file that replaces it."""
    probe = Scanner(src)
    for rec in probe.records():  # a cheap first pass finds the codec to keep and whether anything is wrong
        if isinstance(rec, tuple):
            _take_custom_data(custom, rec[1], rec[2])
    if probe.complete and not probe.problems:
        return _stats_of(src, topics), []
    tmp = src.with_name(src.name + _TMP_SUFFIX)
    tmp.unlink(missing_ok=True)
    out = McapFileWriter(
        tmp,
        compression=_compression_of(probe.chunk_compressions),
        chunk_size=chunk_size,
        chunk_interval_ns=None,
    )
    if custom:
        out.add_metadata(CUSTOM_DATA_RECORD, custom)
    scanner = Scanner(src)
    schemas: dict[int, SchemaRecord] = {}
    channels: dict[int, tuple[int, str]] = {}  # source channel id -> (new id, topic)
    try:
        for rec in scanner.records():
            if isinstance(rec, SchemaRecord):
                schemas[rec.id] = rec
            elif isinstance(rec, ChannelRecord):
                schema = schemas.get(rec.schema_id)
                channels[rec.id] = (out.add_channel(_channel_spec(rec, schema)), rec.topic)
                _topic_acc(topics, rec, schema)
            elif isinstance(rec, MessageRecord) and rec.channel_id in channels:
                new_id, topic = channels[rec.channel_id]
                out.write(new_id, rec.data, rec.log_time, rec.publish_time)
                topics[topic].count += 1
        stats = FileStats(src.name, *_span(out), out.message_count)
        out.close(_metadata([*done, stats], topics, custom))
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if keep_original:
        os.replace(src, src.with_name(src.name + ORIGINAL_SUFFIX))
    os.replace(tmp, src)
    return stats, [BagProblem(p.kind, src.name, p.offset, p.detail) for p in scanner.problems]


def _span(out: McapFileWriter) -> tuple[int, int]:
    s = out.stats()
    return s.start_ns, s.duration_ns


def _stats_of(src: Path, topics: dict[str, _TopicAcc]) -> FileStats:
    """Stats of a sound file, read by scanning it (its counts feed metadata.yaml)."""
    schemas: dict[int, SchemaRecord] = {}
    channels: dict[int, str] = {}
    count, start, end = 0, None, None
    for rec in Scanner(src).records():
        if isinstance(rec, SchemaRecord):
            schemas[rec.id] = rec
        elif isinstance(rec, ChannelRecord):
            channels[rec.id] = rec.topic
            _topic_acc(topics, rec, schemas.get(rec.schema_id))
        elif isinstance(rec, MessageRecord) and rec.channel_id in channels:
            topics[channels[rec.channel_id]].count += 1
            count += 1
            start = rec.log_time if start is None else min(start, rec.log_time)
            end = rec.log_time if end is None else max(end, rec.log_time)
    return FileStats(src.name, start or 0, (end or 0) - (start or 0), count)


def _channel_spec(rec: ChannelRecord, schema: SchemaRecord | None) -> ChannelSpec:
    return ChannelSpec(
        topic=rec.topic,
        schema_name=schema.name if schema else "",
        schema_encoding=schema.encoding if schema else "",
        schema_data=schema.data if schema else b"",
        metadata=rec.metadata,
        message_encoding=rec.message_encoding,
    )


def _topic_acc(topics: dict[str, _TopicAcc], rec: ChannelRecord, schema: SchemaRecord | None) -> None:
    topics.setdefault(
        rec.topic,
        _TopicAcc(
            type=schema.name if schema else "",
            qos_text=rec.metadata.get("offered_qos_profiles", ""),
            type_hash=rec.metadata.get("topic_type_hash", ""),
            serialization_format=rec.message_encoding or SERIALIZATION_FORMAT,
        ),
    )


def _metadata(files: list[FileStats], topics: dict[str, _TopicAcc], custom: dict[str, str]) -> dict[str, object]:
    return bag_metadata(
        files=files,
        topics=[
            TopicStats(name, t.type, t.qos_text, t.type_hash, t.count, t.serialization_format)
            for name, t in topics.items()
        ],
        custom_data=custom,
    )


def repair(path: str | Path, *, keep_original: bool = True, chunk_size: int = DEFAULT_CHUNK_SIZE) -> RepairReport:
    """Repair the bag at ``path`` (a bag directory, or a single ``.mcap`` file) in place.

    Files are listed from metadata.yaml if it is readable, else by their ``_N`` suffix. A sound bag is
    left untouched (``report.changed`` is False).
    """
    bag = open_bag(path)
    topics: dict[str, _TopicAcc] = {}
    done: list[FileStats] = []
    results: list[RepairedFile] = []
    # the run description: metadata.yaml's when it is readable, else what the files recorded
    listed = (bag.metadata or {}).get("custom_data")
    custom = {str(k): str(v) for k, v in listed.items()} if isinstance(listed, dict) else {}
    for src in bag.files:
        stats, problems = _rewrite(src, topics, done, custom, chunk_size=chunk_size, keep_original=keep_original)
        done.append(stats)
        results.append(RepairedFile(src.name, stats.message_count, bool(problems), tuple(problems)))
    write_meta = bag.bag_dir is not None and (bool(bag.problems_on_open) or any(r.rewritten for r in results))
    if write_meta:
        write_metadata_file(bag.path, _metadata(done, topics, custom))
    return RepairReport(bag.path, tuple(results), write_meta)
