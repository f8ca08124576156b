"""The graph's topic contract: every topic's name, type, QoS, rate and units, in one place.

Pure data (no rclpy import): the nodes turn :class:`QosSpec` into ``rclpy.qos.QoSProfile``, the bag
package writes it into ``offered_qos_profiles``, the docs (``docs/interfaces.md``) describe it. No topic
string appears anywhere else in the package.

Message layouts (all ``sensor_msgs/msg/JointState``, so any Jazzy install can talk to the graph):

- ``/sava/road``: one entry ``road``: position = road displacement x_d [m], velocity = x'_d [m/s].
- ``/sava/state``: one entry per body (position [m], velocity [m/s], effort = absolute acceleration
  [m/s^2]; NaN for TEST 2's massless seat node),
  per actuator ``sava_seat``/``sava_suspension`` (position = stroke [m], velocity = relative
  velocity [m/s], effort = differential pressure dP [Pa]) and per valve ``valve_seat``/``valve_suspension``
  (position = actual orifice area [m^2]). Stamp = the plant's time of the state.
- ``/sava/valve_cmd``: entries ``valve_seat``, ``valve_suspension``, position = commanded area [m^2];
  stamp = the stamp of the state it answers, so latency is readable from a log alone.

Times: bag and message times are integer nanoseconds, core times float seconds; convert only with
:func:`ns_from_s` and :func:`s_from_ns`.
"""

from __future__ import annotations

import dataclasses
import signal
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from sava_ros.bag.qos import QosSpec as QosSpec
from sava_ros.models.layout import ACTUATORS, VALVES, StateLayout, layout_for
from sava_ros.models.params import PlantParams
from sava_ros.plant.step import body_kinematics
from sava_ros.timebase import NS_PER_S as NS_PER_S  # re-exported: the contract is where nodes look
from sava_ros.timebase import ns_from_s as ns_from_s
from sava_ros.timebase import ns_from_stamp as ns_from_stamp
from sava_ros.timebase import s_from_ns as s_from_ns


class Mode(StrEnum):
    """How the graph keeps time: ``lockstep`` (sim time carried by the stamps; every period waits for its
    messages, so a run equals the offline simulation bit for bit) or ``realtime`` (wall clock, for HIL)."""

    LOCKSTEP = "lockstep"
    REALTIME = "realtime"


@dataclass(frozen=True)
class Topic:
    name: str
    type: str  # "pkg/msg/Type", as rosbag2 writes it
    qos: QosSpec
    rate: str  # human description of when it is published
    units: str
    description: str


#: Lockstep must not lose a message: reliable with a deep writer history on the control loop topics, so a
#: subscriber (the recorder) that falls up to a second behind at 1 kHz still gets every sample.
CONTROL_QOS = QosSpec(reliability="reliable", durability="volatile", history="keep_last", depth=1000)
#: Diagnostics are periodic summaries; losing one is harmless.
DIAG_QOS = QosSpec(reliability="reliable", durability="volatile", history="keep_last", depth=10)
#: /clock, one tick per period in lockstep: reliable (compatible with rclpy's time-source subscription) and as
#: deep as the control topics so that a recorder lagging for a moment loses nothing.
CLOCK_QOS = QosSpec(reliability="reliable", durability="volatile", history="keep_last", depth=1000)
#: What the recorder subscribes with: a deep reader queue (history is not part of QoS compatibility), so a
#: burst it cannot write at once waits in the queue instead of being overwritten.
RECORDER_DEPTH = 100_000
#: An emergency stop latches: late joiners must see it.
ESTOP_QOS = QosSpec(reliability="reliable", durability="transient_local", history="keep_last", depth=1)

JOINT_STATE = "sensor_msgs/msg/JointState"

ROAD = Topic(
    "/sava/road",
    JOINT_STATE,
    CONTROL_QOS,
    "once per control period",
    "position m, velocity m/s",
    "road input x_d, x'_d under the tyre (entry 'road')",
)
STATE = Topic(
    "/sava/state",
    JOINT_STATE,
    CONTROL_QOS,
    "once per control period",
    "bodies m, m/s, m/s^2; actuators m, m/s, Pa; valves m^2",
    "full plant state, self-describing by entry name",
)
VALVE_CMD = Topic(
    "/sava/valve_cmd",
    JOINT_STATE,
    CONTROL_QOS,
    "once per control period",
    "position m^2",
    "commanded orifice area of each valve, stamped with the answered state's stamp",
)
CLOCK = Topic(
    "/clock",
    "rosgraph_msgs/msg/Clock",
    CLOCK_QOS,
    "once per control period (lockstep only)",
    "ns",
    "simulation time owned by the plant in lockstep mode",
)
DIAGNOSTICS = Topic(
    "/diagnostics",
    "diagnostic_msgs/msg/DiagnosticArray",
    DIAG_QOS,
    "1 Hz",
    "-",
    "rates, deadline misses, latency, rejected commands, watchdog state",
)
ESTOP = Topic(
    "/sava/estop",
    "std_msgs/msg/Bool",
    ESTOP_QOS,
    "on change",
    "-",
    "true forces the fail-safe valve opening until a false arrives",
)


def input_qos(topic: Topic, *, realtime: bool) -> QosSpec:
    """QoS a node subscribes to a control-loop input with. Lockstep: the topic's own (deep: nothing may be
    lost). Realtime: keep only the newest sample, so a node that fell behind acts on the present, never
    works through a backlog of old states or commands (history is not part of QoS compatibility)."""
    return dataclasses.replace(topic.qos, history="keep_last", depth=1) if realtime else topic.qos


ALL_TOPICS: tuple[Topic, ...] = (ROAD, STATE, VALVE_CMD, CLOCK, DIAGNOSTICS, ESTOP)
TOPICS_BY_NAME: dict[str, Topic] = {t.name: t for t in ALL_TOPICS}

ROAD_ENTRY = "road"
#: metadata.yaml custom_data key under which the graph runner stores the run's description (JSON).
RUN_INFO_KEY = "sava_run"

#: Process contract between the launcher and a node: on this signal a sava node writes every thread's
#: Python stack to its log (the launcher sends it, before SIGKILL, to a node that ignored SIGINT/SIGTERM).
STACK_DUMP_SIGNAL = signal.SIGUSR1

# --- /sava/state, /sava/road and /sava/valve_cmd entry layouts (pure: arrays in, arrays out) -------------

#: The message entries of the valves and actuators are the layout's names (defined once, in models.layout).
VALVE_ENTRIES: tuple[str, str] = VALVES
ACTUATOR_ENTRIES: tuple[str, str] = ACTUATORS

#: Every sensor channel a rig can have, in the order the serial protocol's SAMPLE and sensor mask use
#: (bit k of the mask = channel k). Units: strokes m, stroke rates m/s, dP Pa, accelerations m/s^2, areas m^2.
#: Defined here (below hardware and estimation) so the rig backends and the state estimator share it.
CHANNELS: tuple[str, ...] = (
    "stroke_seat",
    "stroke_suspension",
    "stroke_rate_seat",
    "stroke_rate_suspension",
    "dp_seat",
    "dp_suspension",
    "acc_seat",
    "acc_sprung",
    "acc_unsprung",
    "area_seat",
    "area_suspension",
)
#: Bodies with an accelerometer channel, in CHANNELS order (names as in ``StateLayout.bodies``).
ACCEL_BODIES: tuple[str, str, str] = ("seat", "sprung", "unsprung")


@dataclass(frozen=True)
class JointArrays:
    """The four parallel arrays of a JointState message, plus its stamp."""

    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    stamp_ns: int


def state_names(layout: StateLayout) -> tuple[str, ...]:
    """Entry names of /sava/state for a model: bodies, then actuators, then valves."""
    return (*layout.body_names, *ACTUATOR_ENTRIES, *VALVE_ENTRIES)


def pack_state(params: PlantParams, x: np.ndarray, road: tuple[float, float], stamp_ns: int) -> JointArrays:
    """The /sava/state arrays of state ``x`` with road sample (x_d, x'_d) (needed for the accelerations)."""
    lay = layout_for(params.model)
    pos_b, vel_b, acc_b = body_kinematics(params, x, road[0])
    s1, s2 = (
        pos_b[lay.body_names.index("seat")] - pos_b[lay.body_names.index("sprung")],
        pos_b[lay.body_names.index("sprung")] - pos_b[lay.body_names.index("unsprung")],
    )
    v_seat, v_sprung, v_unsprung = (vel_b[lay.body_names.index(b)] for b in ("seat", "sprung", "unsprung"))
    position = np.concatenate([pos_b, [s1, s2], [x[lay.av1], x[lay.av2]]])
    velocity = np.concatenate([vel_b, [v_seat - v_sprung, v_sprung - v_unsprung], [0.0, 0.0]])
    effort = np.concatenate([acc_b, [x[lay.dp1], x[lay.dp2]], [0.0, 0.0]])
    return JointArrays(state_names(lay), position, velocity, effort, stamp_ns)


def unpack_state(layout: StateLayout, msg: JointArrays) -> np.ndarray:
    """State vector from /sava/state arrays, by entry name (order and extra entries do not matter).

    Raises KeyError naming the first missing entry.
    """
    index = {n: k for k, n in enumerate(msg.names)}
    x = np.zeros(layout.size)
    for body, ip, iv in layout.bodies:
        k = index[body]
        x[ip] = msg.position[k]
        if iv is not None:
            x[iv] = msg.velocity[k]
    x[layout.dp1] = msg.effort[index[ACTUATOR_ENTRIES[0]]]
    x[layout.dp2] = msg.effort[index[ACTUATOR_ENTRIES[1]]]
    x[layout.av1] = msg.position[index[VALVE_ENTRIES[0]]]
    x[layout.av2] = msg.position[index[VALVE_ENTRIES[1]]]
    return x


def pack_command(areas: np.ndarray, stamp_ns: int) -> JointArrays:
    """/sava/valve_cmd arrays: commanded areas [m^2] (seat, suspension), stamped with the answered state."""
    a = np.asarray(areas, dtype=float)
    return JointArrays(VALVE_ENTRIES, a.copy(), np.zeros(0), np.zeros(0), stamp_ns)


def unpack_command(msg: JointArrays) -> np.ndarray:
    """Areas (seat, suspension) from /sava/valve_cmd by entry name; NaN for a missing entry so that the
    safety layer rejects it (a command is never silently completed)."""
    index = {n: k for k, n in enumerate(msg.names)}
    out = np.full(2, np.nan)
    for i, name in enumerate(VALVE_ENTRIES):
        k = index.get(name)
        if k is not None and k < len(msg.position):
            out[i] = msg.position[k]
    if len(msg.names) != len(msg.position):
        out[:] = np.nan
    return out


def pack_road(sample: tuple[float, float], stamp_ns: int) -> JointArrays:
    return JointArrays((ROAD_ENTRY,), np.array([sample[0]]), np.array([sample[1]]), np.zeros(0), stamp_ns)


def unpack_road(msg: JointArrays) -> tuple[float, float]:
    k = msg.names.index(ROAD_ENTRY)
    return (float(msg.position[k]), float(msg.velocity[k]))
