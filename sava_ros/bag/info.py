"""``sava bag info``: what a bag holds, as a result object and as ``ros2 bag info`` prints it.

Like rosbag2 (rosbag2_py/src/rosbag2_py/format_bag_metadata.cpp) the numbers come from metadata.yaml
when it exists; without it (an unfinished recording, or a single ``.mcap``) from each file's summary
section, and for a file that has none from a scan of its records. Each file is also checked for a
summary, so an incomplete copy shows up as a problem instead of passing silently.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from sava_ros.bag.metadata import STORAGE_ID
from sava_ros.bag.reader import BagProblem, TopicInfo, file_overview, open_bag, problems_error
from sava_ros.errors import BagError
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
    """Describe the bag at ``path`` (directory, its metadata.yaml, or one ``.mcap`` file)."""
    bag = open_bag(path)
    problems = list(bag.problems_on_open)
    compressions: set[str] = set()
    overviews = []
    for file, summary in zip(bag.files, bag.summaries(), strict=True):
        if bag.metadata is not None and summary is not None:
            compressions.update(summary.chunk_compressions)
            continue
        overview = file_overview(file, summary)
        overviews.append(overview)
        compressions.update(overview.compressions)
        problems.extend(overview.problems)
    topics = tuple(bag.topics())
    if bag.metadata is not None:
        meta = bag.metadata
        files = tuple(meta["relative_file_paths"])
        start = int(meta["starting_time"]["nanoseconds_since_epoch"])
        duration = int(meta["duration"]["nanoseconds"])
        count = int(meta["message_count"])
        distro = str(meta.get("ros_distro") or "")
        storage = str(meta["storage_identifier"])
    else:
        files = tuple(f.name for f in bag.files)
        spans = [(o.start_ns, o.end_ns) for o in overviews if sum(o.counts.values())]
        start = min((s for s, _ in spans), default=0)
        duration = max((e for _, e in spans), default=0) - start
        count = sum(t.message_count for t in topics)
        distro = ""
        storage = STORAGE_ID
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
    topic_lines = [
        f"Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | Serialization Format: {t.serialization_format}"
        for t in result.topics
    ]
    lines.append("Topic information: " + f"\n{pad}".join(topic_lines))
    lines.append(f"Compression:       {result.compression} (MCAP chunks)")
    lines.append("Service:           0")
    lines.append("Service information: ")
    if result.problems:
        lines.append("Problems:          " + f"\n{pad}".join(str(p) for p in result.problems))
    return "\n".join(lines) + "\n"
