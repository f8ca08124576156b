"""Real CDR payloads and a known message sequence for the bag tests.

Payloads come from rclpy's own serializer on real message classes (tests may import rclpy; the bag
package may not). Also imported by the SIGKILL child process, so it has no pytest dependency.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from sava_ros.bag import BagWriter
from sava_ros.contract import CLOCK, DIAGNOSTICS, ESTOP, NS_PER_S, STATE, Topic

#: Start of the sample recordings: 2026-01-01T00:00:00Z [ns].
T0_NS = 1_767_225_600 * NS_PER_S
#: Control period of the samples [ns] (1 kHz).
PERIOD_NS = 1_000_000
#: Transport delay between publish (send) and log (receive) times in the samples [ns].
DELAY_NS = 37_000
ENTRIES = ("seat", "suspension")
SAMPLE_TOPICS: tuple[Topic, ...] = (STATE, CLOCK, DIAGNOSTICS, ESTOP)


@dataclass(frozen=True)
class Sample:
    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


def stamp(ns: int) -> tuple[int, int]:
    return ns // NS_PER_S, ns % NS_PER_S


def joint_state(i: int) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp(T0_NS + i * PERIOD_NS)
    msg.name = list(ENTRIES)
    msg.position = [0.001 * i, -0.5 * i]
    msg.velocity = [0.25 + i, 1.0 / (i + 1)]
    msg.effort = [1e5 + i, -3.5]
    return msg


def message(topic: Topic, i: int) -> Any:
    """The i-th sample message of a topic."""
    if topic.type == "sensor_msgs/msg/JointState":
        return joint_state(i)
    if topic.type == "rosgraph_msgs/msg/Clock":
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = stamp(T0_NS + i * PERIOD_NS)
        return msg
    if topic.type == "diagnostic_msgs/msg/DiagnosticArray":
        msg = DiagnosticArray()
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp(T0_NS + i * PERIOD_NS)
        msg.status = [
            DiagnosticStatus(
                level=b"\x01", name="plant", message=f"tick {i}", values=[KeyValue(key="rate", value="1000")]
            )
        ]
        return msg
    if topic.type == "std_msgs/msg/Bool":
        return Bool(data=i % 8 == 3)  # alternates on the every-fourth-sample estop topic
    raise ValueError(topic.type)


def samples(n: int, *, topics: tuple[Topic, ...] = SAMPLE_TOPICS) -> list[Sample]:
    """n messages cycling over ``topics``, 1 ms apart in log time, each sent DELAY_NS before receipt."""
    out = []
    for i in range(n):
        topic = topics[i % len(topics)]
        log = T0_NS + i * PERIOD_NS
        out.append(Sample(topic.name, topic.type, serialize_message(message(topic, i)), log, log - DELAY_NS))
    return out


def write_samples(
    path: Path, items: list[Sample], *, topics: tuple[Topic, ...] = SAMPLE_TOPICS, **options: Any
) -> Path:
    """Write ``items`` with a BagWriter (``options`` passed through) and return the bag directory."""
    with BagWriter(path, **options) as writer:
        for topic in topics:
            writer.add_topic(topic.name, topic.type, topic.qos)
        for s in items:
            writer.write(s.topic, s.data, log_time_ns=s.log_time_ns, publish_time_ns=s.publish_time_ns)
    return path


def as_tuples(messages: Any) -> list[tuple[str, str, bytes, int, int]]:
    """Comparable form of BagMessage or Sample sequences."""
    return [(m.topic, m.type, bytes(m.data), m.log_time_ns, m.publish_time_ns) for m in messages]
