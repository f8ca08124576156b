"""Read rosbag2 MCAP bags (a bag directory or a single ``.mcap`` file), damaged ones included.

Messages come in file order (a recorder writes them in receive order), files in the order
metadata.yaml lists them (or by their ``_N`` suffix when it is missing). A damaged bag still yields
every message that can be read; the problems are collected while reading and, with ``strict=True``
(the default), raised as one :class:`BagError` after the last good message.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from mcap.records import Schema as McapSchema
from mcap_ros2.decoder import DecoderFactory

from sava_ros.bag._mcap import (
    ChannelRecord,
    MessageRecord,
    Scanner,
    SchemaRecord,
    Summary,
    check_magic,
    read_summary,
)
from sava_ros.bag.errors import (
    BagCorruptError,
    BagNotFoundError,
    BagSchemaError,
    BagTruncatedError,
    NotABagError,
)
from sava_ros.bag.metadata import METADATA_FILE, SERIALIZATION_FORMAT, dump_yaml, read_metadata_file
from sava_ros.errors import BagError
from sava_ros.paths import UnsafePathError, confined

ProblemKind = Literal["truncated", "corrupt", "missing"]


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: raw CDR ``data``, receive time ``log_time_ns``, send time ``publish_time_ns``."""

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag, with its message count."""

    name: str
    type: str
    message_count: int
    serialization_format: str = SERIALIZATION_FORMAT
    type_hash: str = ""
    offered_qos_profiles: str = ""  # YAML text as in the MCAP channel metadata


@dataclass(frozen=True)
class BagProblem:
    """What is wrong where: ``kind`` truncated/corrupt/missing, in ``file`` at byte ``offset``."""

    kind: ProblemKind
    file: str
    offset: int
    detail: str

    def __str__(self) -> str:
        where = f" at byte {self.offset}" if self.offset >= 0 else ""
        return f"{self.file}{where}: {self.detail}"


def problems_error(bag: Path, problems: list[BagProblem], *, messages_read: int | None = None) -> BagError:
    """One error for a list of problems: the most severe class, the first detail, and what to do."""
    corrupt = [p for p in problems if p.kind == "corrupt"]
    missing = [p for p in problems if p.kind == "missing"]
    first = (corrupt or missing or problems)[0]
    more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
    read = f"; {messages_read} readable message(s) were read" if messages_read is not None else ""
    if corrupt:
        return BagCorruptError(
            f"bag {bag} is damaged: {first}{more}{read}; damaged chunks are skipped, "
            f"`sava bag repair {bag}` writes a clean copy of everything readable"
        )
    if missing:
        return BagNotFoundError(f"bag {bag} is incomplete: {first}{more}{read}; restore the missing file")
    return BagTruncatedError(
        f"bag {bag} is unfinished: {first}{more}{read}; the writer was probably killed, "
        f"run `sava bag repair {bag}` to rebuild its index and metadata.yaml"
    )


_SPLIT_INDEX = re.compile(r"_(\d+)\.mcap$")


def _file_order(path: Path) -> tuple[int, str]:
    match = _SPLIT_INDEX.search(path.name)
    return (int(match.group(1)) if match else -1, path.name)


class Bag:
    """An opened bag; create it with :func:`open_bag`.

    ``files`` are the ``.mcap`` files in reading order, ``metadata`` the parsed metadata.yaml (``None``
    for a single file or when it is missing or unreadable), ``problems_on_open`` what was already wrong
    before reading (metadata.yaml missing or bad, a listed file missing) and ``problems`` everything found
    by the last :meth:`messages` pass.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.metadata: dict[str, Any] | None = None
        self.problems: list[BagProblem] = []
        self.problems_on_open: list[BagProblem] = []
        self.files: list[Path] = self._resolve()
        self._schemas: dict[str, SchemaRecord] = {}
        self._decoders: dict[str, Any] = {}
        self._factory = DecoderFactory()

    @property
    def bag_dir(self) -> Path | None:
        """The bag directory, or ``None`` when a single ``.mcap`` file was opened."""
        return self.path if self.path.is_dir() else None

    def _resolve(self) -> list[Path]:
        path = self.path
        if not path.exists():
            raise BagNotFoundError(f"{path} does not exist; give a bag directory or an .mcap file")
        if path.is_file():
            if path.name == METADATA_FILE:
                self.path = path = path.parent
            else:
                if not check_magic(path):
                    raise NotABagError(f"{path} is not an MCAP file (no MCAP magic); give a rosbag2 MCAP bag")
                return [path]
        mcaps = []
        for found in sorted(path.glob("*.mcap"), key=_file_order):
            try:
                mcaps.append(confined(path, found.name, what="bag file"))
            except UnsafePathError as err:
                self.problems_on_open.append(BagProblem("corrupt", found.name, -1, f"ignored: {err}"))
        if (path / METADATA_FILE).exists():
            try:
                self.metadata = read_metadata_file(path)
                listed = [
                    confined(path, rel, what=f"{METADATA_FILE}: relative_file_paths entry")
                    for rel in self.metadata["relative_file_paths"]
                ]
            except UnsafePathError as err:  # nothing outside the bag is ever read or rewritten
                self.metadata = None
                self.problems_on_open.append(
                    BagProblem("corrupt", METADATA_FILE, -1, f"ignored: {err}; reading the bag's own .mcap files")
                )
            except BagError as err:
                self.problems_on_open.append(BagProblem("corrupt", METADATA_FILE, -1, str(err)))
            else:
                for f in listed:
                    if not f.is_file():
                        self.problems_on_open.append(BagProblem("missing", f.name, -1, "listed but not found"))
                return [f for f in listed if f.is_file()]
        if not mcaps:
            raise NotABagError(f"{path} holds neither {METADATA_FILE} nor .mcap files; it is not a rosbag2 bag")
        if self.metadata is None and not self.problems_on_open:
            self.problems_on_open.append(
                BagProblem("truncated", METADATA_FILE, -1, "missing (the recording was not closed)")
            )
        return mcaps

    def messages(self, topics: Iterable[str] | None = None, *, strict: bool = True) -> Iterator[BagMessage]:
        """Every readable message (only ``topics`` if given), then raise the bag's problems if ``strict``."""
        wanted = None if topics is None else set(topics)
        self.problems = list(self.problems_on_open)
        count = 0
        for file in self.files:
            scanner = Scanner(file)
            schemas: dict[int, SchemaRecord] = {}
            channels: dict[int, ChannelRecord] = {}
            unknown_channels: set[int] = set()
            try:
                for rec in scanner.records():
                    if isinstance(rec, MessageRecord):
                        channel = channels.get(rec.channel_id)
                        if channel is None:
                            unknown_channels.add(rec.channel_id)
                        elif wanted is None or channel.topic in wanted:
                            schema = schemas.get(channel.schema_id)
                            count += 1
                            yield BagMessage(
                                channel.topic,
                                schema.name if schema else "",
                                rec.data,
                                rec.log_time,
                                rec.publish_time,
                            )
                    elif isinstance(rec, SchemaRecord):
                        schemas[rec.id] = rec
                        self._schemas.setdefault(rec.name, rec)
                    elif isinstance(rec, ChannelRecord):
                        channels[rec.id] = rec
            except OSError as err:
                self.problems.append(BagProblem("missing", file.name, -1, f"cannot be read: {err}"))
            self.problems.extend(BagProblem(p.kind, file.name, p.offset, p.detail) for p in scanner.problems)
            if unknown_channels:
                self.problems.append(
                    BagProblem(
                        "corrupt",
                        file.name,
                        -1,
                        f"messages on undeclared channel(s) {sorted(unknown_channels)}",
                    )
                )
        if strict and self.problems:
            raise problems_error(self.path, self.problems, messages_read=count)

    def decoded(self, topics: Iterable[str] | None = None, *, strict: bool = True) -> Iterator[tuple[BagMessage, Any]]:
        """Like :meth:`messages`, each paired with the decoded message object (mcap_ros2 dynamic type)."""
        for message in self.messages(topics, strict=strict):
            yield message, self.decode(message)

    def decode(self, message: BagMessage) -> Any:
        """Decode a message read from this bag using the schema stored in the bag."""
        decoder = self._decoders.get(message.type)
        if decoder is None:
            schema = self._schemas.get(message.type)
            if schema is None:
                raise BagSchemaError(f"bag {self.path} has no schema for {message.type!r}; it cannot be decoded")
            try:
                decoder = self._factory.decoder_for(
                    SERIALIZATION_FORMAT,
                    # mcap_ros2 caches decoders by schema id, and ids repeat across files: give each
                    # type its own id (we cache by type name ourselves)
                    McapSchema(
                        id=len(self._decoders) + 1, name=schema.name, encoding=schema.encoding, data=schema.data
                    ),
                )
            except Exception as err:  # the vendored msg parser raises assorted errors on bad text
                raise BagSchemaError(f"schema of {message.type} in {self.path} does not parse: {err}") from err
            if decoder is None:
                raise BagSchemaError(f"{message.type} uses schema encoding {schema.encoding!r}; only ros2msg decodes")
            self._decoders[message.type] = decoder
        try:
            return decoder(message.data)
        except Exception as err:  # a CDR buffer that does not match its schema raises struct/index errors
            raise BagCorruptError(
                f"a {message.type} message on {message.topic} at log time {message.log_time_ns} "
                f"does not decode: {err!r}; the bag or the recorder is damaged"
            ) from err

    def summaries(self) -> list[Summary | None]:
        """The summary section of each file, ``None`` for a file that has none (unfinished)."""
        return [read_summary(f) for f in self.files]

    def topics(self) -> list[TopicInfo]:
        """Every topic with its message count: from metadata.yaml, else the summaries, else a scan."""
        if self.metadata is not None:
            return [
                TopicInfo(
                    name=t["topic_metadata"]["name"],
                    type=t["topic_metadata"]["type"],
                    message_count=int(t["message_count"]),
                    serialization_format=t["topic_metadata"].get("serialization_format", SERIALIZATION_FORMAT),
                    type_hash=t["topic_metadata"].get("type_description_hash", ""),
                    offered_qos_profiles=_qos_text(t["topic_metadata"].get("offered_qos_profiles", "")),
                )
                for t in self.metadata["topics_with_message_count"]
            ]
        return scanned_topics(file_overview(f, s) for f, s in zip(self.files, self.summaries(), strict=True))


def scanned_topics(overviews: Iterable[FileOverview]) -> list[TopicInfo]:
    """Every topic the files declare, with the messages they hold (summed over the files)."""
    found: dict[str, TopicInfo] = {}
    counts: dict[str, int] = {}
    for overview in overviews:
        for channel, type_name in overview.channels:
            found.setdefault(channel.topic, _topic_info(channel, type_name))
        for topic, n in overview.counts.items():
            counts[topic] = counts.get(topic, 0) + n
    return [
        TopicInfo(t.name, t.type, counts.get(t.name, 0), t.serialization_format, t.type_hash, t.offered_qos_profiles)
        for t in found.values()
    ]


def _topic_info(channel: ChannelRecord, type_name: str) -> TopicInfo:
    return TopicInfo(
        name=channel.topic,
        type=type_name,
        message_count=0,
        serialization_format=channel.message_encoding,
        type_hash=channel.metadata.get("topic_type_hash", ""),
        offered_qos_profiles=channel.metadata.get("offered_qos_profiles", ""),
    )


def _qos_text(value: Any) -> str:
    """metadata.yaml holds a list (version 9) or a YAML string (older); return the string form."""
    if isinstance(value, str):
        return value
    return dump_yaml(value).rstrip("\n") if value else ""


@dataclass
class FileOverview:
    """Channels, per-topic counts and log-time span of one file, from its summary or by scanning it."""

    channels: list[tuple[ChannelRecord, str]]  # channel, type name
    counts: dict[str, int]
    start_ns: int
    end_ns: int
    compressions: set[str]
    problems: list[BagProblem]
    has_summary: bool


def file_overview(file: Path, summary: Summary | None) -> FileOverview:
    """What one file holds; scans it (reading every record) only when it has no summary."""
    if summary is not None and summary.message_count is not None:
        pairs = [
            (ch, summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else "")
            for ch in summary.channels.values()
        ]
        counts = {ch.topic: summary.channel_message_counts.get(ch.id, 0) for ch in summary.channels.values()}
        return FileOverview(
            pairs,
            counts,
            summary.message_start_time,
            summary.message_end_time,
            set(summary.chunk_compressions),
            [],
            True,
        )
    schemas: dict[int, str] = {}
    channels: dict[int, ChannelRecord] = {}
    counts = {}
    start, end = None, None
    scanner = Scanner(file)
    for rec in scanner.records():
        if isinstance(rec, MessageRecord) and rec.channel_id in channels:
            topic = channels[rec.channel_id].topic
            counts[topic] = counts.get(topic, 0) + 1
            start = rec.log_time if start is None else min(start, rec.log_time)
            end = rec.log_time if end is None else max(end, rec.log_time)
        elif isinstance(rec, SchemaRecord):
            schemas[rec.id] = rec.name
        elif isinstance(rec, ChannelRecord):
            channels[rec.id] = rec
    problems = [BagProblem(p.kind, file.name, p.offset, p.detail) for p in scanner.problems]
    return FileOverview(
        [(ch, schemas.get(ch.schema_id, "")) for ch in channels.values()],
        counts,
        start or 0,
        end or 0,
        scanner.chunk_compressions,
        problems,
        False,
    )


def open_bag(path: str | Path) -> Bag:
    """Open a rosbag2 bag directory, its ``metadata.yaml``, or a single ``.mcap`` file for reading.

    Raises :class:`BagNotFoundError` if nothing is there and :class:`NotABagError` if it is not a
    bag; damage inside is reported while reading (see :meth:`Bag.messages`).
    """
    return Bag(Path(path))
