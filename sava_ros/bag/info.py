"""``sava bag info``: what a bag holds, as a result object and as ``ros2 bag info`` prints it.

The layout is rosbag2's (rosbag2_py/src/rosbag2_py/format_bag_metadata.cpp), but the numbers are what
the files hold: every file is scanned (chunk CRCs checked), and a metadata.yaml or a summary section whose
counts contradict the records is reported as a problem, like a damaged chunk or a missing summary.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from sava_ros.bag.metadata import METADATA_FILE, STORAGE_ID
from sava_ros.bag.reader import BagProblem, TopicInfo, file_overview, open_bag, problems_error, scanned_topics
from sava_ros.errors import BagError
from sava_ros.files import QUOTE_LIMIT, one_line
from sava_ros.timebase import NS_PER_S


@dataclass(frozen=True)
class BagInfo:
    """Summary of one bag. Times are integer ns since the epoch; ``compression`` names chunk codecs."""

    path: Path
    files: tuple[str, ...]
    size_bytes: int
    storage_id: str
    ros_distro: str
    start_ns: int
    duration_ns: int
    message_count: int
    topics: tuple[TopicInfo, ...]
    compression: str
    problems: tuple[BagProblem, ...]

    @property
    def end_ns(self) -> int:
        return self.start_ns + self.duration_ns

    def error(self) -> BagError | None:
        """The problems as one error (what is wrong and what to do), or ``None`` for a sound bag."""
        return problems_error(self.path, list(self.problems)) if self.problems else None


def info(path: str | Path) -> BagInfo:
    """Describe the bag at ``path`` (directory, its metadata.yaml, or one ``.mcap`` file).

    Every file is scanned record by record (each chunk decompressed and its CRC checked), so a flipped
    bit is reported under the file it is in, and the counts printed are what the files hold. Where
    metadata.yaml or a file's summary says otherwise, that is reported as a problem of its own.
    """
    bag = open_bag(path)
    problems = list(bag.problems_on_open)
    compressions: set[str] = set()
    overviews = []
    for file, summary in zip(bag.files, bag.summaries(), strict=True):
        overview = file_overview(file, None)  # the records themselves, never only the index
        overviews.append(overview)
        compressions.update(overview.compressions)
        problems.extend(overview.problems)
        if summary is not None and summary.message_count is not None and not overview.problems:
            held = sum(overview.counts.values())
            if summary.message_count != held:
                problems.append(
                    BagProblem(
                        "corrupt",
                        file.name,
                        -1,
                        f"its summary says {summary.message_count} messages but its chunks hold {held}; "
                        f"`sava bag repair {bag.path}` rewrites it",
                    )
                )
    topics = tuple(scanned_topics(overviews))
    spans = [(o.start_ns, o.end_ns) for o in overviews if sum(o.counts.values())]
    start = min((s for s, _ in spans), default=0)
    duration = max((e for _, e in spans), default=0) - start
    count = sum(t.message_count for t in topics)
    files = tuple(f.name for f in bag.files)
    distro, storage = "", STORAGE_ID
    if bag.metadata is not None:
        meta = bag.metadata
        files = tuple(meta["relative_file_paths"])
        distro = str(meta.get("ros_distro") or "")
        storage = str(meta["storage_identifier"])
        if (contradiction := _metadata_contradiction(meta, topics)) is not None:
            problems.append(BagProblem("corrupt", METADATA_FILE, -1, contradiction))
    parts = bag.files if bag.bag_dir is None else [p for p in bag.path.iterdir() if p.is_file()]
    return BagInfo(
        path=bag.path,
        files=files,
        size_bytes=sum(p.stat().st_size for p in parts),
        storage_id=storage,
        ros_distro=distro,
        start_ns=start,
        duration_ns=duration,
        message_count=count,
        topics=topics,
        compression=", ".join(sorted(c or "none" for c in compressions)) or "none",
        problems=tuple(problems),
    )


def _metadata_contradiction(meta: dict[str, object], topics: tuple[TopicInfo, ...]) -> str | None:
    """What metadata.yaml's counts say that the files do not hold, or ``None`` when they agree."""
    held = {t.name: t.message_count for t in topics}
    listed = {
        t["topic_metadata"]["name"]: int(t["message_count"])
        for t in meta["topics_with_message_count"]  # type: ignore[attr-defined]
    }
    total = int(meta["message_count"])  # type: ignore[call-overload]
    differ = [
        f"{name} {listed.get(name, 0)} vs {held.get(name, 0)}"
        for name in sorted(set(listed) | set(held))
        if listed.get(name, 0) != held.get(name, 0)
    ]
    if not differ and total == sum(held.values()):
        return None
    detail = f" ({', '.join(differ[:5])}{', ...' if len(differ) > 5 else ''})" if differ else ""
    return (
        f"its counts contradict the files: it says {total} messages, the files hold "
        f"{sum(held.values())}{detail}; the counts above are the files' own, "
        "`sava bag repair` rewrites metadata.yaml"
    )


def format_size(n: int) -> str:
    """Bytes as ros2 bag info prints them (B, KiB, MiB… with one decimal above bytes)."""
    size, units = float(n), ["B", "KiB", "MiB", "GiB", "TiB"]
    index = 0
    while size >= 1024 and index < len(units) - 1:
        size /= 1024
        index += 1
    return f"{size:.0f} {units[index]}" if index == 0 else f"{size:.1f} {units[index]}"


def _seconds(ns: int) -> str:
    return f"{ns // NS_PER_S}.{ns % NS_PER_S:09d}"


def format_time(ns: int) -> str:
    """``Mon dd yyyy HH:MM:SS.nnnnnnnnn (sec.nsec)`` in local time, as ros2 bag info prints it."""
    t = time.localtime(ns // NS_PER_S)
    date = f"{time.strftime('%b', t)} {t.tm_mday:2d} {t.tm_year}"
    return f"{date} {time.strftime('%H:%M:%S', t)}.{ns % NS_PER_S:09d} ({_seconds(ns)})"


def format_info(result: BagInfo) -> str:
    """The text ``ros2 bag info`` prints for this bag, plus the chunk compression and any problems."""
    pad = " " * 19
    lines = ["", "Files:             " + (f"\n{pad}".join(result.files))]
    lines += [
        f"Bag size:          {format_size(result.size_bytes)}",
        f"Storage id:        {result.storage_id}",
        f"ROS Distro:        {result.ros_distro or 'unknown'}",
        f"Duration:          {_seconds(result.duration_ns)}s",
        f"Start:             {format_time(result.start_ns)}",
        f"End:               {format_time(result.end_ns)}",
        f"Messages:          {result.message_count}",
    ]
    topic_lines = [  # names and types are the file's: bounded like every quoted name
        f"Topic: {one_line(t.name, QUOTE_LIMIT)} | Type: {one_line(t.type, QUOTE_LIMIT)} | Count: {t.message_count} | "
        f"Serialization Format: {one_line(t.serialization_format, QUOTE_LIMIT)}"
        for t in result.topics
    ]
    lines.append("Topic information: " + f"\n{pad}".join(topic_lines))
    lines.append(f"Compression:       {result.compression} (MCAP chunks)")
    lines.append("Service:           0")
    lines.append("Service information: ")
    if result.problems:
        lines.append("Problems:          " + f"\n{pad}".join(one_line(str(p)) for p in result.problems))
    return "\n".join(lines) + "\n"
