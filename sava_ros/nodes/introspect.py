"""The ROS side of ``sava topic``, ``sava node`` and ``sava monitor``: a hidden node in the graph's domain.

Each tool joins DDS domain ``domain_id`` with the graph's own discovery settings (localhost only, the
graph's RMW: :func:`sava_ros.graph.domain.isolated_env`), runs one :class:`~sava_ros.nodes.runtime.LoopNode`
on the node runtime (raw subscriptions taken with their middleware receive and send times, SIGINT ends it
cleanly) and hands every message to the pure code in :mod:`sava_ros.introspect`. The nodes are named with
a leading underscore, the ROS convention for hidden nodes, so they do not list themselves.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from sava_ros.contract import DIAGNOSTICS, QosSpec
from sava_ros.errors import GraphError
from sava_ros.graph.domain import isolated_env
from sava_ros.introspect.decode import MessageDecoder
from sava_ros.introspect.echo import CsvRows, to_yaml
from sava_ros.introspect.monitor import MonitorModel, Snapshot
from sava_ros.introspect.rate import DEFAULT_WINDOW, RateWindow
from sava_ros.nodes.runtime import LoopNode, Runtime, SignalWatcher, message_class, teardown

#: How long a tool looks for a topic (or for the graph's topics and nodes to settle) before it answers [s].
DISCOVERY_S = 5.0
#: The graph's lists are complete once they did not change for this long, after at least MIN_LOOK_S [s]:
#: a busy participant may answer only at its next announcement (Fast DDS: every 3 s); an empty list
#: waits DISCOVERY_S.
SETTLE_S = 1.0
MIN_LOOK_S = 3.0
POLL_S = 0.05
#: Reader depth of the tools: a 1 kHz topic may wait this many samples while the tool prints.
TOOL_DEPTH = 10_000
#: ``sava monitor --once``: the snapshot after this long, so every 1 Hz /diagnostics has arrived twice [s].
ONCE_AFTER_S = 2.5
#: How often the monitor looks for new topics [s].
MONITOR_DISCOVERY_S = 0.5


def normalise_topic(name: str) -> str:
    """``sava/state`` -> ``/sava/state`` (ros2 topic accepts both)."""
    return name if name.startswith("/") else f"/{name}"


def topic_types(node: LoopNode) -> dict[str, str]:
    """Every topic of the graph with its (first) type."""
    return {name: types[0] for name, types in node.get_topic_names_and_types() if types}


def node_names(node: LoopNode, *, hidden: bool = False) -> list[str]:
    """Full names of the graph's nodes (``/ns/name``), hidden ones (``_name``: the tools) only with ``hidden``."""
    out = set()
    for name, ns in node.get_node_names_and_namespaces():
        if hidden or not name.startswith("_"):
            out.add(f"{ns.rstrip('/')}/{name}")
    return sorted(out)


def settled(look: Callable[[], Any], *, min_look_s: float = MIN_LOOK_S, timeout_s: float = DISCOVERY_S) -> Any:
    """``look()`` once it is not empty and stopped changing for SETTLE_S (after ``min_look_s``), or after
    ``timeout_s`` (at least ``min_look_s`` + SETTLE_S)."""
    timeout_s = max(timeout_s, min_look_s + SETTLE_S)
    t0 = time.monotonic()
    last, since = look(), time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        time.sleep(POLL_S)
        now = look()
        if now != last:
            last, since = now, time.monotonic()
        elif now and time.monotonic() - since >= SETTLE_S and time.monotonic() - t0 >= min_look_s:
            break
    return last


def find_topic(node: LoopNode, topic: str, domain_id: int, timeout_s: float = DISCOVERY_S) -> str:
    """The type of ``topic`` once discovery found a publisher of it (so the subscription can match its
    QoS); GraphError listing the known topics if none appeared within ``timeout_s``."""
    t0 = time.monotonic()
    while True:
        types = topic_types(node)
        if topic in types and node.count_publishers(topic) > 0:
            return types[topic]
        if time.monotonic() - t0 >= timeout_s:
            if topic in types:
                raise GraphError(
                    f"topic {topic} has no publisher in DDS domain {domain_id} after {timeout_s:g} s; "
                    "start the graph (or wait longer with --timeout S)"
                )
            known = ", ".join(sorted(types)) or "none"
            raise GraphError(
                f"no topic {topic} in DDS domain {domain_id} after {timeout_s:g} s (known topics: {known}); "
                "pass the domain `sava graph` printed with --domain N"
            )
        time.sleep(POLL_S)


def adapted_qos(node: LoopNode, topic: str, *, reliable: bool = True) -> QosSpec:
    """What ``ros2 topic echo`` subscribes with: reliable only if every publisher is (and ``reliable``),
    transient local only if every publisher is (so a latched /sava/estop is seen)."""
    infos = node.get_publishers_info_by_topic(topic)
    rel = reliable and bool(infos) and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QosSpec(
        reliability="reliable" if rel else "best_effort",
        durability="transient_local" if latched else "volatile",
        history="keep_last",
        depth=TOOL_DEPTH,
    )


def _subscribable(type_name: str) -> Any:
    try:
        return message_class(type_name)
    except (ImportError, AttributeError, ValueError) as err:
        raise GraphError(f"topic type {type_name} is not installed here; sava cannot subscribe to it") from err


# ------------------------------------------------------------------------------------------ tools


class ListNode(LoopNode):
    """``sava topic list`` / ``sava node list``: waits for discovery to settle, prints, ends."""

    def __init__(
        self,
        what: str,
        *,
        show_types: bool = False,
        hidden: bool = False,
        spin_time_s: float = MIN_LOOK_S,
        out: Any = None,
    ) -> None:
        super().__init__("_sava_list")
        out = out or sys.stdout
        if what == "topics":
            found: dict[str, str] = settled(lambda: topic_types(self), min_look_s=spin_time_s)
            for name in sorted(found):
                print(f"{name} [{found[name]}]" if show_types else name, file=out)
        else:
            for name in settled(lambda: node_names(self, hidden=hidden), min_look_s=spin_time_s):
                print(name, file=out)
        out.flush()
        self.finish()


class EchoNode(LoopNode):
    """``sava topic echo``: every message as YAML (``---`` after each) or CSV rows. On SIGINT it prints
    what already arrived before it ends (the runtime's drain), so the end of a run is not cut off."""

    drains_on_stop = True

    def __init__(
        self, topic: str, domain_id: int, *, once: bool = False, csv: bool = False, timeout_s: float = DISCOVERY_S
    ) -> None:
        super().__init__("_sava_echo")
        self.topic = normalise_topic(topic)
        self.type_name = find_topic(self, self.topic, domain_id, timeout_s)
        self.decode = MessageDecoder()
        self.decode.require(self.type_name)  # before subscribing: one line naming what sava can decode
        self.once = once
        self.rows = CsvRows(self.type_name) if csv else None
        self.add_input(
            self.topic, self._on_message, qos=adapted_qos(self, self.topic), msg_type=_subscribable(self.type_name)
        )

    def _on_message(self, data: bytes, info: dict[str, int]) -> None:
        if self.finished:
            return
        msg = self.decode(self.type_name, data)
        if self.rows is not None:
            text = self.rows.text(msg, log_time_ns=info["received_timestamp"], publish_time_ns=info["source_timestamp"])
        else:
            text = to_yaml(msg)
        print(text, flush=self.once)
        if self.once:
            self.finish()


class HzNode(LoopNode):
    """``sava topic hz``: ros2 topic hz's statistics once a second (best effort: it takes any publisher),
    and once more at the end over every message since the last print (ros2 stops without it)."""

    drains_on_stop = True

    def __init__(
        self, topic: str, domain_id: int, *, window: int = DEFAULT_WINDOW, timeout_s: float = DISCOVERY_S
    ) -> None:
        super().__init__("_sava_hz")
        self.topic = normalise_topic(topic)
        type_name = find_topic(self, self.topic, domain_id, timeout_s)
        self.window = RateWindow(window)
        self._printed = 0  # messages counted at the last print
        qos = QosSpec(reliability="best_effort", durability="volatile", history="keep_last", depth=TOOL_DEPTH)
        self.add_input(self.topic, self._on_message, qos=qos, msg_type=_subscribable(type_name))
        self.every(1.0, self._print)

    def _on_message(self, _data: bytes, info: dict[str, int]) -> None:
        self.window.add(info["received_timestamp"])

    def _print(self) -> None:
        stats = self.window.stats()
        if stats is not None:
            print(stats.format(), flush=True)
        self._printed = self.window.count

    def release(self) -> None:
        """At the end (``Releasable``, before the ROS teardown): the statistics of the last messages."""
        if self.window.count > self._printed:
            self._print()


class MonitorNode(LoopNode):
    """``sava monitor``: subscribes to every topic of the graph (best effort: it never slows a publisher;
    /diagnostics reliable, as published, so a node's final status is not lost) and hands a
    :class:`Snapshot` to ``show`` once a second (``once``: one snapshot, then the end)."""

    def __init__(self, domain_id: int, show: Callable[[Snapshot], None], *, once: bool = False) -> None:
        super().__init__("_sava_monitor")
        self.domain_id = domain_id
        self.show = show
        self.model = MonitorModel(domain_id, time.time_ns())
        self.decode = MessageDecoder()
        self.known: dict[str, str] = {}
        self._discover()
        self.every(MONITOR_DISCOVERY_S, self._discover)
        if once:
            self.every(ONCE_AFTER_S, self._show_once)
        else:
            self.every(1.0, self._show, first_in_s=0.0)

    def _discover(self) -> None:
        for name, type_name in topic_types(self).items():
            if name in self.known:
                continue
            self.known[name] = type_name
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError, ValueError):
                continue  # listed with its type, no rate
            qos = QosSpec(reliability="best_effort", durability="volatile", history="keep_last", depth=TOOL_DEPTH)
            if name == DIAGNOSTICS.name:  # a few messages a second, and a node's last one is its final state
                qos = dataclasses.replace(DIAGNOSTICS.qos, depth=TOOL_DEPTH)

            def on_message(data: bytes, info: dict[str, int], topic: str = name) -> None:
                self.model.on_message(topic, info["received_timestamp"])
                if topic == DIAGNOSTICS.name:
                    self.model.on_diagnostics(self.decode(DIAGNOSTICS.type, data), info["received_timestamp"])

            self.add_input(name, on_message, qos=qos, msg_type=cls)

    def snapshot(self) -> Snapshot:
        return self.model.snapshot(time.time_ns(), nodes=node_names(self), topics=list(self.known.items()))

    def _show(self) -> None:
        self.show(self.snapshot())

    def _show_once(self) -> None:
        if not self.finished:
            self._show()
            self.finish()


# ------------------------------------------------------------------------------------------ running


def enter_domain(domain_id: int) -> None:
    """Put this process's environment on the graph's discovery settings (before rclpy.init reads them)."""
    env = isolated_env(domain_id)
    for key in set(os.environ) - set(env):
        del os.environ[key]
    os.environ.update(env)


def run_tool(domain_id: int, build: Callable[[], LoopNode]) -> int:
    """Join ``domain_id``, run the node ``build()`` makes until it finishes or SIGINT/SIGTERM, tear down.

    While the node is built (discovery: waiting for a topic) Ctrl-C is Python's KeyboardInterrupt, which
    the CLI turns into "interrupted"; from then on the runtime's handler ends the loop cleanly (an echo
    prints what had arrived). A SavaError (an unknown topic) propagates after the teardown, for the CLI to
    print as one line."""
    enter_domain(domain_id)
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO, domain_id=domain_id)
    runtime = Runtime()
    nodes: list[LoopNode] = []
    try:
        node = build()
        nodes.append(node)
        runtime.add(node)
        SignalWatcher().runtime = runtime
        runtime.run()
    finally:
        teardown(None, nodes, code=0, name="sava")
    return 0
