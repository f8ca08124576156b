"""``sava bag play``: republish a bag's messages with their recorded timing, as ``ros2 bag play`` does.

The raw CDR bytes go out unchanged (an rclpy publisher given ``bytes`` publishes them as they are:
``Publisher.publish`` calls ``publish_raw`` for bytes in Jazzy), each message at its log-time offset from
the bag's first message divided by ``rate``, on a publisher with the QoS the recorder stored in
``offered_qos_profiles``. ``clock_hz`` publishes ``/clock`` with the bag time at a fixed wall rate, as
rosbag2's ``--clock``. A damaged bag plays every readable message and reports what was wrong.

:class:`Player` works on any node, so ``sava bag verify-controller --ros`` plays the recorded states to a
controller process through the same code (:func:`controller_commands`).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from sava_ros.bag import Bag, BagMessage, open_bag
from sava_ros.bag.reader import problems_error
from sava_ros.contract import CLOCK, NS_PER_S, STATE, VALVE_CMD, QosSpec, unpack_command
from sava_ros.errors import GraphError, ParameterError
from sava_ros.files import YamlRefusedError, load_yaml
from sava_ros.models.params import PlantParams
from sava_ros.nodes.messages import clock_msg, from_msg, qos_profile
from sava_ros.nodes.runtime import message_class
from sava_ros.realtime.clock import sleep_until_ns
from sava_ros.runconfig import ControllerRunConfig, PlantRunConfig, PlayOptions, RoadRunConfig

#: Longest wait at the end of a playback for the subscribers to acknowledge the last messages [s].
ACK_TIMEOUT_S = 5.0
#: Longest single sleep of the player [s]: a Ctrl-C is handled between two sleeps.
SLEEP_SLICE_S = 0.05
#: Depth used when a recorded profile gives none (discovery reports history 'unknown', depth 0).
DEFAULT_DEPTH = 10


@dataclass
class PlayReport:
    """What a playback did."""

    published: dict[str, int] = field(default_factory=dict)
    clock_ticks: int = 0
    skipped_topics: dict[str, str] = field(default_factory=dict)
    """Topic -> why it was not played."""
    passes: int = 0
    max_lag_s: float = 0.0
    """Largest delay of a publication behind its schedule [s]."""
    interrupted: bool = False
    problem: str = ""
    """What was wrong with a damaged bag (one line), empty for a sound one."""

    @property
    def total(self) -> int:
        return sum(self.published.values())


def qos_from_offered(text: str) -> QosSpec:
    """The QoS to publish a topic with, from its recorded ``offered_qos_profiles`` YAML.

    As rosbag2's player adapts to several publishers: reliable only if every profile was, transient_local
    only if every one was; history and depth of the first profile, a default depth where it was unknown.
    """
    try:
        profiles = load_yaml(text) if text else None
    except YamlRefusedError:
        profiles = None
    if not isinstance(profiles, list) or not profiles or not all(isinstance(p, dict) for p in profiles):
        return QosSpec()
    reliable = all(p.get("reliability") == "reliable" for p in profiles)
    latched = all(p.get("durability") == "transient_local" for p in profiles)
    first = profiles[0]
    depth = first.get("depth")
    history = "keep_all" if first.get("history") == "keep_all" else "keep_last"
    return QosSpec(
        reliability="reliable" if reliable else "best_effort",
        durability="transient_local" if latched else "volatile",
        history=history,
        depth=int(depth) if isinstance(depth, int) and depth > 0 else DEFAULT_DEPTH,
    )


class Player:
    """Publishes the messages of ``bag`` on ``node`` with their recorded timing (see :class:`PlayOptions`)."""

    def __init__(self, node: Node, bag: Bag, options: PlayOptions) -> None:
        self.node = node
        self.bag = bag
        self.options = options
        self.report = PlayReport()
        known = {t.name: t for t in bag.topics()}
        wanted = list(options.topics) or list(known)
        unknown = [t for t in wanted if t not in known]
        if unknown:
            raise ParameterError(
                "topics",
                f"{', '.join(unknown)} not in bag {bag.path}; it holds {', '.join(sorted(known)) or 'no topics'}",
            )
        self.publishers: dict[str, Publisher] = {}
        for name in wanted:
            if options.clock_hz > 0 and name == CLOCK.name:
                self.report.skipped_topics[name] = "replaced by the player's own /clock (--clock)"
                continue
            try:
                cls = message_class(known[name].type)
            except (ImportError, AttributeError, ValueError) as err:
                self.report.skipped_topics[name] = f"type {known[name].type} is not installed ({err})"
                continue
            qos = qos_profile(qos_from_offered(known[name].offered_qos_profiles))
            self.publishers[name] = node.create_publisher(cls, name, qos)
        self.clock_pub = (
            node.create_publisher(Clock, CLOCK.name, qos_profile(CLOCK.qos)) if options.clock_hz > 0 else None
        )

    def wait_for_subscribers(self, spin: Callable[[], None] | None = None) -> None:
        """Block until every publisher has ``wait_for_subscribers`` matched subscriptions (GraphError after
        ``wait_timeout``); ``spin`` runs while waiting (e.g. a launcher's health check)."""
        need = self.options.wait_for_subscribers
        deadline = time.monotonic() + self.options.wait_timeout
        pubs = [*self.publishers.values(), *([self.clock_pub] if self.clock_pub else [])]
        while any(p.get_subscription_count() < need for p in pubs):
            if time.monotonic() > deadline:
                missing = [p.topic_name for p in pubs if p.get_subscription_count() < need]
                raise GraphError(
                    f"no {need} subscriber(s) on {', '.join(missing)} after "
                    f"{self.options.wait_timeout:g} s; start them first or drop --wait-for-subscribers"
                )
            if spin is not None:
                spin()
            time.sleep(0.01)

    def play(self, before_publish: Callable[[BagMessage], None] | None = None) -> PlayReport:
        """Play the bag (again and again with ``loop``) until its end; Ctrl-C ends it cleanly."""
        try:
            while True:
                self._play_once(before_publish)
                self.report.passes += 1
                if not self.options.loop or self.report.problem:
                    break
            self.flush()
        except KeyboardInterrupt:
            self.report.interrupted = True
        return self.report

    def flush(self) -> bool:
        """Wait (up to ACK_TIMEOUT_S) until reliable subscribers have acknowledged everything published:
        destroying the node earlier drops what is still queued in the middleware."""
        timeout = Duration(nanoseconds=round(ACK_TIMEOUT_S * NS_PER_S))
        pubs = [*self.publishers.values(), *([self.clock_pub] if self.clock_pub else [])]
        return all([p.wait_for_all_acked(timeout) for p in pubs])

    def _play_once(self, before_publish: Callable[[BagMessage], None] | None) -> None:
        opts = self.options
        offset_ns = round(opts.start_offset * NS_PER_S)
        scale = 1.0 / NS_PER_S / opts.rate if math.isfinite(opts.rate) else 0.0  # wall s per bag ns
        start: float | None = None  # wall time of bag time t0 + offset: set once skipping is over
        t0: int | None = None
        next_tick = 0  # /clock ticks published so far in this pass
        for message in self.bag.messages(strict=False):
            t0 = message.log_time_ns if t0 is None else t0
            rel = message.log_time_ns - t0 - offset_ns
            if rel < 0:
                continue
            if start is None:
                start = time.perf_counter() - rel * scale
            pub = self.publishers.get(message.topic)
            if pub is None:
                continue
            due = start + rel * scale
            next_tick = self._sleep_until(due, start, t0 + offset_ns, next_tick)
            if before_publish is not None:
                before_publish(message)
            pub.publish(bytes(message.data))
            self.report.published[message.topic] = self.report.published.get(message.topic, 0) + 1
            self.report.max_lag_s = max(self.report.max_lag_s, time.perf_counter() - due)
        if self.bag.problems:
            self.report.problem = str(problems_error(self.bag.path, self.bag.problems, messages_read=self.report.total))

    def _sleep_until(self, due: float, start: float, bag_start_ns: int, tick: int) -> int:
        """Sleep until ``due`` (perf_counter time), publishing the /clock ticks that fall before it; returns
        the number of ticks published in this pass."""
        period = 1.0 / self.options.clock_hz if self.clock_pub is not None else 0.0
        while True:
            now = time.perf_counter()
            tick_at = start + tick * period if self.clock_pub is not None else math.inf
            if tick_at <= min(due, now):
                bag_ns = bag_start_ns + round((tick_at - start) * self.options.rate * NS_PER_S)
                self.clock_pub.publish(clock_msg(bag_ns))  # type: ignore[union-attr]
                self.report.clock_ticks += 1
                tick += 1
            elif due <= now:
                return tick
            else:
                # to the absolute deadline (perf_counter is CLOCK_MONOTONIC on Linux), in slices of at most
                # SLEEP_SLICE_S so that Ctrl-C, whose handler runs between two slices, stays prompt
                wake = min(due, tick_at, now + SLEEP_SLICE_S)
                sleep_until_ns(round(wake * NS_PER_S))


@contextlib.contextmanager
def ros_session(name: str, env: Mapping[str, str] | None = None) -> Iterator[Node]:
    """rclpy initialised (in the environment ``env`` if given, e.g. a private domain) with one node.

    rclpy installs no signal handlers: SIGINT and SIGTERM raise KeyboardInterrupt (a playback stops between
    two messages), so a stopped player still shuts rclpy down cleanly.
    """
    saved = {k: os.environ.get(k) for k in (env or {})}
    removed = {
        k: os.environ[k]
        for k in ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER")
        if env is not None and k in os.environ and k not in env
    }
    os.environ.update(env or {})
    for k in removed:
        del os.environ[k]
    # set both explicitly: a process started in the background inherits SIGINT ignored, and Python then
    # installs no KeyboardInterrupt handler of its own
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    old_term = signal.signal(signal.SIGTERM, _interrupt)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node(name)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        signal.signal(signal.SIGTERM, old_term)
        signal.signal(signal.SIGINT, old_int)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        os.environ.update(removed)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def play_bag(
    path: str | Path,
    options: PlayOptions,
    *,
    announce: Callable[[str], None] | None = None,
    on_message: Callable[[BagMessage], None] | None = None,
) -> PlayReport:
    """``sava bag play``: play the bag at ``path`` in the current ROS environment; ``announce`` gets one line
    when the playback starts, ``on_message`` each message just before it is published (progress)."""
    bag = open_bag(path)
    with ros_session("sava_player") as node:
        player = Player(node, bag, options)
        try:  # a Ctrl-C at any point from here on is a clean stop, also between the announcement and play()
            if options.wait_for_subscribers:
                player.wait_for_subscribers()
            if announce is not None:
                announce(
                    f"playing {len(player.publishers)} topic(s) of {bag.path} at rate {options.rate:g}"
                    f"{', looping' if options.loop else ''}; Ctrl-C stops"
                )
            return player.play(on_message)
        except KeyboardInterrupt:
            player.report.interrupted = True
            return player.report


#: States played ahead of the controller's answers (well inside the state topic's queue depth).
IN_FLIGHT = 20


def controller_commands(
    path: str | Path,
    params: PlantParams,
    *,
    controller: str,
    case: str,
    gains_file: str = "",
    timeout: float = 30.0,
    log: Callable[[str], None] | None = None,
) -> dict[int, np.ndarray]:
    """The real controller node's answers to the recorded states: stamp [ns] -> areas.

    Starts ``sava_ros.nodes.controller`` (lockstep, ``params``, ``controller``, ``case``, ``gains_file``) as
    a process in a private DDS domain,
    plays the bag's /sava/state to it through :class:`Player` (at most IN_FLIGHT unanswered states
    ahead, so nothing is dropped however fast the controller runs) and collects its /sava/valve_cmd.
    A state it does not answer within ``timeout`` ends the run with the answers so far.
    """
    from sava_ros.graph.domain import allocate_domain
    from sava_ros.graph.launcher import Launcher, NodeSpec, node_argv

    answers: dict[int, np.ndarray] = {}
    bag = open_bag(path)
    with tempfile.TemporaryDirectory(prefix="sava_verify_") as tmp, allocate_domain() as lease:
        params_file = write_controller_params(
            Path(tmp) / "params.yaml", params, controller=controller, case=case, gains_file=gains_file
        )
        spec = NodeSpec("controller", node_argv("sava_ros.nodes.controller", params_files=[params_file]))
        env = lease.env()
        with (
            Launcher([spec], env=env, sink=log or (lambda _line: None)) as graph,
            ros_session("sava_verify", env) as node,
        ):
            executor = SingleThreadedExecutor()
            executor.add_node(node)

            def on_command(msg: JointState) -> None:
                arrays = from_msg(msg)
                answers.setdefault(arrays.stamp_ns, unpack_command(arrays))

            node.create_subscription(JointState, VALVE_CMD.name, on_command, qos_profile(VALVE_CMD.qos))
            player = Player(
                node,
                bag,
                PlayOptions(rate=math.inf, topics=(STATE.name,), wait_for_subscribers=1, wait_timeout=timeout),
            )

            def spin() -> None:
                graph.check()
                executor.spin_once(timeout_sec=0.01)

            player.wait_for_subscribers(spin)
            deadline = time.monotonic() + timeout
            while node.count_publishers(VALVE_CMD.name) < 1:
                if time.monotonic() > deadline:
                    raise GraphError(f"the controller node published no {VALVE_CMD.name} within {timeout:g} s")
                spin()
            sent = 0

            def gate(_message: BagMessage) -> None:
                nonlocal sent
                wait_for(lambda: sent - len(answers) < IN_FLIGHT)
                sent += 1

            def wait_for(done: Callable[[], bool]) -> bool:
                limit = time.monotonic() + timeout
                while not done():
                    if time.monotonic() > limit:
                        return False
                    spin()
                return True

            report = player.play(gate)
            if report.interrupted:
                raise KeyboardInterrupt
            wait_for(lambda: len(answers) >= sent)
            executor.remove_node(node)
    return answers


def write_controller_params(path: Path, params: PlantParams, *, controller: str, case: str, gains_file: str) -> Path:
    """A ``--params-file`` for the controller node: the plant parameters and its run options (lockstep)."""
    from sava_ros.graph.runner import GraphConfig, write_params_file

    cfg = GraphConfig(
        params=params,
        plant=PlantRunConfig(),
        road=RoadRunConfig(),
        controller=ControllerRunConfig(controller=controller, case=case, gains_file=gains_file),
    )
    return write_params_file(cfg, path)
