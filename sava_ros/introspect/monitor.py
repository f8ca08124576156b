"""``sava monitor``: one table of the running graph built only from what the graph publishes.

Topic rates come from the receive times of every topic's messages (:class:`RateWindow` over the last
``RATE_SPAN_S``); node states from the nodes' own ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``,
one status per node, named ``sava/<node>`` for the node ``sava_<node>``): level, message and the values
that say whether control is happening (state-to-command latency, deadline misses, watchdog and guard,
recorder backlog and bag size). A node that publishes no diagnostics (the road) still gets its row, from
the graph's node list.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sava_ros.introspect.rate import RateWindow

#: Rates are over the messages received in this many seconds before the snapshot: long enough to hold a
#: thousand samples of a 1 kHz topic and a 1 Hz topic's two, short enough to show a stall within seconds.
RATE_SPAN_S = 2.0
#: A status older than this is shown as stale (the nodes publish diagnostics at 1 Hz).
STALE_AFTER_S = 3.0
LEVEL_NAMES = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}  # plus GONE: no longer in the graph
#: The monitor's columns: (heading, the diagnostics keys that fill it, first present wins).
COLUMNS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("p50 ms", ("latency_p50_ms",)),
    ("p99 ms", ("latency_p99_ms",)),
    ("misses", ("deadline_misses", "missed_deadlines")),
    ("watchdog", ("watchdog_timeouts",)),
    ("guard", ("guard_state",)),
)
#: Further values shown as ``key=value`` when a node publishes them (in this order).
KEY_VALUES: tuple[str, ...] = (
    "steps",
    "steps_per_s",
    "commands",
    "stale_skips",
    "state_age_s",
    "writes",
    "samples",
    "healthy",
    "published",
    "withheld",
    "recorded",
    "backlog_ms",
    "bag_mb",
    "write_failed",
)


def level_name(level: Any) -> str:
    """DiagnosticStatus.level (a byte: int or one-byte bytes as decoded) as OK / WARN / ERROR / STALE."""
    if isinstance(level, (bytes, bytearray)):
        level = level[0] if level else 0
    return LEVEL_NAMES.get(int(level), str(level))


def node_of_status(status_name: str) -> str:
    """The node a status belongs to: ``sava/plant`` -> ``/sava_plant`` (the nodes' naming convention)."""
    return "/" + status_name.strip("/").replace("/", "_")


@dataclass(frozen=True)
class NodeStatus:
    name: str  # status name, e.g. sava/plant
    level: str
    message: str
    values: dict[str, str]
    received_ns: int


@dataclass(frozen=True)
class TopicRow:
    topic: str
    type: str
    rate_hz: float | None  # None: fewer than two messages in the span
    received: int  # messages received since the monitor started


@dataclass(frozen=True)
class NodeRow:
    node: str
    level: str  # "-" for a node without diagnostics
    message: str
    cells: tuple[str, ...]  # one per COLUMNS entry ("" when the node does not publish it)
    extra: str  # KEY_VALUES as key=value


@dataclass(frozen=True)
class Snapshot:
    domain_id: int
    elapsed_s: float
    wall_ns: int  # when it was taken (system clock, the clock of the messages' receive times)
    topics: list[TopicRow]
    nodes: list[NodeRow]

    def node(self, name: str) -> NodeRow:
        for row in self.nodes:
            if row.node == name:
                return row
        raise KeyError(name)


@dataclass
class MonitorModel:
    """What the monitor has heard so far; :meth:`snapshot` turns it into rows."""

    domain_id: int
    started_ns: int
    rate_span_s: float = RATE_SPAN_S
    rates: dict[str, RateWindow] = field(default_factory=dict)
    statuses: dict[str, NodeStatus] = field(default_factory=dict)
    seen: set[str] = field(default_factory=set)  # every node that was in the graph since the start

    def on_message(self, topic: str, received_ns: int) -> None:
        window = self.rates.get(topic)
        if window is None:
            # enough room for RATE_SPAN_S of a 5 kHz topic; older times fall out of the span anyway
            window = self.rates[topic] = RateWindow(round(5000 * self.rate_span_s), span_s=self.rate_span_s)
        window.add(received_ns)

    def on_diagnostics(self, msg: Any, received_ns: int) -> None:
        """Keep the newest status of each name from a decoded DiagnosticArray."""
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.statuses[status.name] = NodeStatus(
                status.name, level_name(status.level), status.message, values, received_ns
            )

    def _row(self, node: str, status: NodeStatus | None, now_ns: int, *, present: bool) -> NodeRow:
        if status is None:
            level, message = ("-", "(no /diagnostics heard)") if present else ("GONE", "left the graph")
            return NodeRow(node, level, message, ("",) * len(COLUMNS), "")
        cells = tuple(next((status.values[k] for k in keys if k in status.values), "") for _, keys in COLUMNS)
        extra = " ".join(f"{k}={status.values[k]}" for k in KEY_VALUES if k in status.values)
        age = (now_ns - status.received_ns) / 1e9
        level, message = status.level, status.message
        if not present:
            level, message = "GONE", f"left the graph (last: {status.level} {status.message})"
        elif age > STALE_AFTER_S:
            level, message = "STALE", f"no /diagnostics for {age:.0f} s (last: {status.message})"
        return NodeRow(node, level, message, cells, extra)

    def snapshot(self, now_ns: int, *, nodes: list[str], topics: list[tuple[str, str]]) -> Snapshot:
        """Rows for every node and topic of the graph, ``nodes`` and ``topics`` as they are now: a node that
        was seen before (or whose status was heard) and is not in ``nodes`` any more is GONE (ended or died),
        with its last values; a topic heard of stays listed."""
        by_node: dict[str, NodeStatus] = {node_of_status(s.name): s for s in self.statuses.values()}
        present = set(nodes)
        self.seen |= present
        names = sorted(self.seen | set(by_node))
        node_rows = [self._row(n, by_node.get(n), now_ns, present=n in present) for n in names]
        types = dict(topics)
        topic_rows = []
        for topic in sorted(set(types) | set(self.rates)):
            window = self.rates.get(topic)
            stats = window.stats(now_ns) if window is not None else None
            topic_rows.append(
                TopicRow(
                    topic,
                    types.get(topic, "?"),
                    stats.rate_hz if stats is not None else None,
                    window.count if window is not None else 0,
                )
            )
        return Snapshot(self.domain_id, (now_ns - self.started_ns) / 1e9, now_ns, topic_rows, node_rows)


def _rate_text(rate: float | None) -> str:
    return "-" if rate is None else f"{rate:.1f}"


def _table(headings: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headings)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return [fmt.format(*headings).rstrip(), *(fmt.format(*r).rstrip() for r in rows)]


def topic_cells(row: TopicRow) -> list[str]:
    return [row.topic, row.type, _rate_text(row.rate_hz), str(row.received)]


def node_cells(row: NodeRow) -> list[str]:
    """The row's cells, ``-`` for an empty one (so two spaces always separate two cells in plain text)."""
    return [c or "-" for c in (row.node, row.level, row.message, *row.cells, row.extra)]


TOPIC_HEADINGS = ["topic", "type", "rate Hz", "received"]
NODE_HEADINGS = ["node", "level", "message", *(h for h, _ in COLUMNS), "values"]


def render_text(snap: Snapshot) -> str:
    """The plain-text snapshot (what the monitor prints once a second when not on a terminal)."""
    lines = [
        f"sava monitor: DDS domain {snap.domain_id}, {snap.elapsed_s:.1f} s after start "
        f"(wall clock {snap.wall_ns / 1e9:.3f} s)"
    ]
    lines += _table(TOPIC_HEADINGS, [topic_cells(r) for r in snap.topics])
    lines.append("")
    lines += _table(NODE_HEADINGS, [node_cells(r) for r in snap.nodes])
    return "\n".join(lines)


def parse_text(text: str) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """A :func:`render_text` snapshot back into ({topic: cells}, {node: cells}), split on two spaces: for
    tests and scripts that read the monitor's output."""
    import re

    topics: dict[str, list[str]] = {}
    nodes: dict[str, list[str]] = {}
    target = topics
    for line in text.splitlines()[1:]:
        if not line.strip():
            target = nodes
            continue
        cells = re.split(r"\s{2,}", line.strip())
        if cells[0] in ("topic", "node"):
            continue
        target[cells[0]] = cells
    return topics, nodes


def render_rich(snap: Snapshot) -> Any:
    """The live table (``rich``; imported here so that ``sava --help`` does not pay for it)."""
    from rich.console import Group
    from rich.table import Table

    topics = Table(title=f"DDS domain {snap.domain_id}: topics ({snap.elapsed_s:.0f} s)", title_justify="left")
    for h in TOPIC_HEADINGS:
        topics.add_column(h, justify="right" if h in ("rate Hz", "received") else "left")
    for t in snap.topics:
        topics.add_row(*topic_cells(t))
    nodes = Table(title="nodes (from /diagnostics)", title_justify="left")
    for h in NODE_HEADINGS:
        nodes.add_column(h, overflow="fold")
    styles = {"OK": "green", "WARN": "yellow", "ERROR": "bold red", "STALE": "magenta", "GONE": "dim"}
    for r in snap.nodes:
        nodes.add_row(*node_cells(r), style=styles.get(r.level))
    return Group(topics, nodes)
