"""``sava bag export --csv``: one CSV per topic with named columns.

Every CSV starts with ``t`` (the message's own stamp, ``header.stamp``, in seconds; for messages
without a header the ``clock`` field, else the log time), ``log_time_ns`` (receive time) and
``publish_time_ns`` (send time), exact integers. Then:

- ``sensor_msgs/msg/JointState``: ``<entry>.position``, ``<entry>.velocity``, ``<entry>.effort`` for each
  entry name (e.g. ``seat.position``), for the fields that carry data, entries in first-seen order;
- anything else: its fields flattened with dots and ``[i]`` (``header.stamp.sec``,
  ``status[0].values[1].key``).

Columns are the union over all messages of a topic (a message lacking one leaves it empty), so the
bag is read twice: once for the columns, once for the rows; memory stays bounded by one message.
Floats are written with ``repr``, which round-trips exactly.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from sava_ros.bag.reader import BagMessage, open_bag
from sava_ros.paths import confined, output_dir
from sava_ros.timebase import ns_from_stamp, s_from_ns

JOINT_STATE = "sensor_msgs/msg/JointState"
_JOINT_FIELDS = ("position", "velocity", "effort")
TIME_COLUMNS = ["t", "log_time_ns", "publish_time_ns"]


def _stamp_ns(stamp: Any) -> int:
    return ns_from_stamp(stamp.sec, stamp.nanosec)


def message_time(msg: Any, message: BagMessage) -> float:
    """``t`` of a row: header stamp, else a ``clock`` field (rosgraph_msgs/Clock), else log time [s]."""
    return stamp_time_s(msg, message.log_time_ns)


def stamp_time_s(msg: Any, log_time_ns: int) -> float:
    """A decoded message's header stamp, else its ``clock`` field, else ``log_time_ns`` [s] (shared with
    ``sava topic echo --csv``)."""
    header = getattr(msg, "header", None)
    if header is not None and hasattr(header, "stamp"):
        return s_from_ns(_stamp_ns(header.stamp))
    clock = getattr(msg, "clock", None)
    if clock is not None and hasattr(clock, "sec"):
        return s_from_ns(_stamp_ns(clock))
    return s_from_ns(log_time_ns)


def is_struct(value: Any) -> bool:
    return hasattr(type(value), "__slots__") and not isinstance(value, (str, bytes))


def flatten(value: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """``(column, value)`` pairs of a decoded message, nested fields joined with ``.`` and ``[i]``."""
    if is_struct(value):
        for name in type(value).__slots__:
            yield from flatten(getattr(value, name), f"{prefix}.{name}" if prefix else name)
    elif isinstance(value, (bytes, bytearray)):
        for i, b in enumerate(value):
            yield f"{prefix}[{i}]", b
    elif isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        for i, item in enumerate(value):
            yield from flatten(item, f"{prefix}[{i}]")
    else:
        yield prefix, value


def joint_columns(msg: Any) -> Iterator[tuple[str, Any]]:
    """``(<entry>.<field>, value)`` for each named entry of a JointState and each field with data."""
    for field in _JOINT_FIELDS:
        values = list(getattr(msg, field))
        if values:
            for name, v in zip(msg.name, values, strict=False):
                yield f"{name}.{field}", v


def message_columns(msg: Any, msg_type: str) -> Iterator[tuple[str, Any]]:
    return joint_columns(msg) if msg_type == JOINT_STATE else flatten(msg)


def order_joint_columns(columns: list[str]) -> list[str]:
    """Group JointState columns by entry (seat.position, seat.velocity, …) in first-seen entry order."""
    entries: list[str] = []
    for c in columns:
        entry = c.rsplit(".", 1)[0]
        if entry not in entries:
            entries.append(entry)
    return [f"{e}.{f}" for e in entries for f in _JOINT_FIELDS if f"{e}.{f}" in columns]


def cell(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, bool):
        return str(int(value))
    return str(value)


def csv_name(topic: str) -> str:
    """File name of a topic's CSV: ``/sava/state`` -> ``sava_state.csv``."""
    return (topic.strip("/").replace("/", "_") or "root") + ".csv"


def export_csv(path: str | Path, out_dir: str | Path) -> list[Path]:
    """Write one CSV per topic of the bag into ``out_dir``; returns the files written.

    A damaged bag exports every readable message, then raises its problems (a BagError).
    """
    bag = open_bag(path)
    out = output_dir(Path(out_dir), flag="--csv")
    columns: dict[str, list[str]] = {}
    joint_topics: set[str] = set()
    seen: dict[str, set[str]] = {}
    for message, msg in bag.decoded(strict=False):
        if message.topic not in columns and message.type == JOINT_STATE:
            joint_topics.add(message.topic)
        cols = columns.setdefault(message.topic, [])
        known = seen.setdefault(message.topic, set())
        for name, _ in message_columns(msg, message.type):
            if name not in known:
                known.add(name)
                cols.append(name)
    for topic in joint_topics:
        columns[topic] = order_joint_columns(columns[topic])
    files: dict[str, Any] = {}
    writers: dict[str, Any] = {}
    written: list[Path] = []
    try:
        for message, msg in bag.decoded():
            writer = writers.get(message.topic)
            if writer is None:
                file_path = confined(out, csv_name(message.topic), what="CSV of topic")
                files[message.topic] = open(file_path, "w", newline="", encoding="utf-8")  # noqa: SIM115
                writer = csv.writer(files[message.topic])
                writer.writerow(TIME_COLUMNS + columns[message.topic])
                writers[message.topic] = writer
                written.append(file_path)
            values = dict(message_columns(msg, message.type))
            row = [repr(message_time(msg, message)), str(message.log_time_ns), str(message.publish_time_ns)]
            row += [cell(values[c]) if c in values else "" for c in columns[message.topic]]
            writer.writerow(row)
    finally:
        for f in files.values():
            f.close()
    return written
