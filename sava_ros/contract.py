"""The graph's topic contract: every topic's name, type, QoS, rate and units, in one place.

Pure data (no rclpy import): the nodes turn :class:`QosSpec` into ``rclpy.qos.QoSProfile``, the bag
package writes it into ``offered_qos_profiles``, the docs (``docs/interfaces.md``) describe it. No topic
string appears anywhere else in the package.

Message layouts (all ``sensor_msgs/msg/JointState``, so any Jazzy install can talk to the graph):

- ``/sava/road``: one entry ``road``: position = road displacement x_d [m], velocity = x'_d [m/s].
- ``/sava/state``: one entry per body (position [m], velocity [m/s], effort = absolute acceleration
  [m/s^2]), per actuator ``sava_seat``/``sava_suspension`` (position = stroke [m], velocity = relative
  velocity [m/s], effort = differential pressure dP [Pa]) and per valve ``valve_seat``/``valve_suspension``
  (position = actual orifice area [m^2]). Stamp = the plant's time of the state.
- ``/sava/valve_cmd``: entries ``valve_seat``, ``valve_suspension``, position = commanded area [m^2];
  stamp = the stamp of the state it answers, so latency is readable from a log alone.

Times: bag and message times are integer nanoseconds, core times float seconds; convert only with
:func:`ns_from_s` and :func:`s_from_ns`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

NS_PER_S = 1_000_000_000


def ns_from_s(t: float) -> int:
    """Float seconds -> integer nanoseconds, rounded to the nearest ns (not truncated)."""
    return round(t * NS_PER_S)


def s_from_ns(ns: int) -> float:
    """Integer nanoseconds -> float seconds."""
    return ns / NS_PER_S


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile in the words rosbag2 uses for ``offered_qos_profiles``."""

    reliability: Literal["reliable", "best_effort"] = "reliable"
    durability: Literal["volatile", "transient_local"] = "volatile"
    history: Literal["keep_last", "keep_all"] = "keep_last"
    depth: int = 10


@dataclass(frozen=True)
class Topic:
    name: str
    type: str  # "pkg/msg/Type", as rosbag2 writes it
    qos: QosSpec
    rate: str  # human description of when it is published
    units: str
    description: str


#: Lockstep must not lose a message: reliable with a deep queue on the control loop topics.
CONTROL_QOS = QosSpec(reliability="reliable", durability="volatile", history="keep_last", depth=100)
#: Diagnostics are periodic summaries; losing one is harmless.
DIAG_QOS = QosSpec(reliability="reliable", durability="volatile", history="keep_last", depth=10)
#: /clock as rclpy's time source subscribes to it (reliable; rclpy's default clock QoS is depth 1 best effort
#: compatible, a reliable publisher is compatible with both).
CLOCK_QOS = QosSpec(reliability="reliable", durability="volatile", history="keep_last", depth=10)
#: An emergency stop latches: late joiners must see it.
ESTOP_QOS = QosSpec(reliability="reliable", durability="transient_local", history="keep_last", depth=1)

JOINT_STATE = "sensor_msgs/msg/JointState"

ROAD = Topic(
    "/sava/road", JOINT_STATE, CONTROL_QOS, "once per control period",
    "position m, velocity m/s", "road input x_d, x'_d under the tyre (entry 'road')",
)
STATE = Topic(
    "/sava/state", JOINT_STATE, CONTROL_QOS, "once per control period",
    "bodies m, m/s, m/s^2; actuators m, m/s, Pa; valves m^2",
    "full plant state, self-describing by entry name",
)
VALVE_CMD = Topic(
    "/sava/valve_cmd", JOINT_STATE, CONTROL_QOS, "once per control period",
    "position m^2", "commanded orifice area of each valve, stamped with the answered state's stamp",
)
CLOCK = Topic(
    "/clock", "rosgraph_msgs/msg/Clock", CLOCK_QOS, "once per control period (lockstep only)",
    "ns", "simulation time owned by the plant in lockstep mode",
)
DIAGNOSTICS = Topic(
    "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", DIAG_QOS, "1 Hz",
    "-", "rates, deadline misses, latency, rejected commands, watchdog state",
)
ESTOP = Topic(
    "/sava/estop", "std_msgs/msg/Bool", ESTOP_QOS, "on change",
    "-", "true forces the fail-safe valve opening until a false arrives",
)

ALL_TOPICS: tuple[Topic, ...] = (ROAD, STATE, VALVE_CMD, CLOCK, DIAGNOSTICS, ESTOP)
TOPICS_BY_NAME: dict[str, Topic] = {t.name: t for t in ALL_TOPICS}

ROAD_ENTRY = "road"
