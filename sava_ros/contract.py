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
- ``/sava/state_estimate``: the layout of ``/sava/state``, every entry finite (the estimator's output on a
  rig, whose own ``/sava/state`` has NaN where it cannot measure); the controller reads it with
  ``state_topic:=/sava/state_estimate``.
- ``/sava/valve_cmd``: entries ``valve_seat``, ``valve_suspension``, position = commanded area [m^2];
  stamp = the stamp of the state it answers, so latency is readable from a log alone.

Times: bag and message times are integer nanoseconds, core times float seconds; convert only with
:func:`ns_from_s` and :func:`s_from_ns`.
"""

from __future__ import annotations

import dataclasses
import json
import signal
from dataclasses import dataclass

import numpy as np

from sava_ros.bag.qos import QosSpec as QosSpec
from sava_ros.models.layout import ACTUATORS, VALVES, ModelKind, StateLayout, layout_for
from sava_ros.models.params import PlantParams, from_dict, to_dict
from sava_ros.plant import kernels as K
from sava_ros.plant.step import pack
from sava_ros.timebase import NS_PER_S as NS_PER_S  # re-exported: the contract is where nodes look
from sava_ros.timebase import Mode as Mode  # re-exported: defined with the time base, costs no numpy
from sava_ros.timebase import ns_from_s as ns_from_s
from sava_ros.timebase import ns_from_stamp as ns_from_stamp
from sava_ros.timebase import s_from_ns as s_from_ns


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
#: Lockstep: the plant publishes /clock every this many periods (10 ms of sim time at 1 kHz): enough for tools
#: that follow sim time and for the road node, which streams ROAD_LOOKAHEAD periods ahead of it. The nodes
#: themselves run on the stamps of the messages, not on /clock (no per-step traffic nobody needs).
CLOCK_EVERY = 10
#: Lockstep: periods the road node publishes ahead of the last /clock (well inside the topic's depth).
ROAD_LOOKAHEAD = 50
#: /clock in lockstep: reliable (compatible with rclpy's time-source subscription) and as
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
STATE_ESTIMATE = Topic(
    "/sava/state_estimate",
    JOINT_STATE,
    CONTROL_QOS,
    "once per rig sample while the estimate is healthy (none while it is not)",
    "as /sava/state",
    "full state completed by sava-estimator from the rig's /sava/state; stamp = the sample's stamp",
)
CLOCK = Topic(
    "/clock",
    "rosgraph_msgs/msg/Clock",
    CLOCK_QOS,
    "every CLOCK_EVERY control periods (lockstep only)",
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
#: The plant's DiagnosticStatus name on /diagnostics (its values: ``PlantSummary.diagnostics()``); the
#: Foxglove layout plots its latency and guard state by this name.
PLANT_STATUS = "sava/plant"
ESTOP = Topic(
    "/sava/estop",
    "std_msgs/msg/Bool",
    ESTOP_QOS,
    "on change",
    "-",
    "true forces the fail-safe valve opening until a false arrives",
)


def input_qos(topic: Topic, *, realtime: bool, keep: int = 1) -> QosSpec:
    """QoS a node subscribes to a control-loop input with. Lockstep: the topic's own (deep: nothing may be
    lost). Realtime: keep only the newest ``keep`` samples, so a node that fell behind acts on the present,
    never works through a backlog of old states or commands (history is not part of QoS compatibility); a
    polled input that takes everything at each tick keeps a few periods (``keep`` > 1)."""
    return dataclasses.replace(topic.qos, history="keep_last", depth=keep) if realtime else topic.qos


def recorder_qos(qos: QosSpec) -> QosSpec:
    """What a listener that must keep up with everything (the recorder, the live view) subscribes with: the
    topic's QoS with a reader queue at least ``RECORDER_DEPTH`` deep."""
    return dataclasses.replace(qos, history="keep_last", depth=max(qos.depth, RECORDER_DEPTH))


ALL_TOPICS: tuple[Topic, ...] = (ROAD, STATE, STATE_ESTIMATE, VALVE_CMD, CLOCK, DIAGNOSTICS, ESTOP)
TOPICS_BY_NAME: dict[str, Topic] = {t.name: t for t in ALL_TOPICS}

ROAD_ENTRY = "road"
#: metadata.yaml custom_data key under which the graph runner stores the run's description (JSON).
RUN_INFO_KEY = "sava_run"


@dataclass(frozen=True)
class RunInfo:
    """What a recorded run was: stored with every bag the graph runner records (``RUN_INFO_KEY``), so the
    analysis of a bag needs no guessing (plant parameters, controller, case, road, mode)."""

    params: PlantParams
    controller: str
    case: str
    road: str
    speed_kmh: float
    seed: int
    mode: Mode
    duration: float
    rig: str = ""
    """The valve driver's backend when a rig stood in for the plant (``sava graph --rig sim|serial``): its
    /sava/state is what the rig measured and /sava/state_estimate the full state; "" = the plant node."""

    def to_json(self) -> str:
        doc = {**dataclasses.asdict(self), "params": to_dict(self.params), "mode": self.mode.value}
        return json.dumps(doc, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> RunInfo:
        """Raises ValueError / KeyError / TypeError for a description that is not one of ours."""
        doc = json.loads(text)
        return cls(
            params=from_dict(PlantParams, doc["params"]),
            controller=str(doc["controller"]),
            case=str(doc["case"]),
            road=str(doc["road"]),
            speed_kmh=float(doc["speed_kmh"]),
            seed=int(doc["seed"]),
            mode=Mode(doc["mode"]),
            duration=float(doc["duration"]),
            rig=str(doc.get("rig", "")),  # bags recorded before rigs existed have none
        )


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


class StateWriter:
    """Writes the /sava/state arrays of a state into preallocated arrays (a codec's views, on the plant's hot
    path): the compiled kinematics kernel fills the bodies in place, the actuators and valves follow.

    Layout: ``state_names(layout)``; position = body positions, strokes, valve areas; velocity = body
    velocities, stroke rates, 0; effort = absolute accelerations, dP, 0.
    """

    def __init__(self, params: PlantParams, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> None:
        self.layout = layout_for(params.model)
        self.names = state_names(self.layout)
        n = len(self.names)
        if not (len(position) == len(velocity) == len(effort) == n):
            raise ValueError(f"/sava/state arrays need {n} entries each")
        nb = len(self.layout.bodies)
        self._p = pack(params)
        self._iso = self.layout.kind is ModelKind.ISO
        self.position, self.velocity, self.effort = position, velocity, effort
        self._bodies = (position[:nb], velocity[:nb], effort[:nb])
        b = self.layout.body_names
        self._seat, self._sprung, self._unsprung = b.index("seat"), b.index("sprung"), b.index("unsprung")
        self._nb = nb
        lay = self.layout
        self._dp, self._av = (lay.dp1, lay.dp2), (lay.av1, lay.av2)

    def write(self, x: np.ndarray, xd: float) -> None:
        """The arrays of state ``x`` with road displacement ``xd`` at the same instant (tyre force)."""
        pos, vel, eff = self.position, self.velocity, self.effort
        K.body_kinematics(x, xd, self._p, self._iso, *self._bodies)
        nb, seat, sprung, unsprung = self._nb, self._seat, self._sprung, self._unsprung
        pos[nb] = pos[seat] - pos[sprung]
        pos[nb + 1] = pos[sprung] - pos[unsprung]
        vel[nb] = vel[seat] - vel[sprung]
        vel[nb + 1] = vel[sprung] - vel[unsprung]
        eff[nb], eff[nb + 1] = x[self._dp[0]], x[self._dp[1]]
        pos[nb + 2], pos[nb + 3] = x[self._av[0]], x[self._av[1]]
        vel[nb + 2] = vel[nb + 3] = eff[nb + 2] = eff[nb + 3] = 0.0


def pack_state(params: PlantParams, x: np.ndarray, road: tuple[float, float], stamp_ns: int) -> JointArrays:
    """The /sava/state arrays of state ``x`` with road sample (x_d, x'_d) (needed for the accelerations)."""
    n = len(state_names(layout_for(params.model)))
    writer = StateWriter(params, np.empty(n), np.empty(n), np.empty(n))
    writer.write(np.asarray(x, dtype=float), float(road[0]))
    return JointArrays(writer.names, writer.position, writer.velocity, writer.effort, stamp_ns)


class StateReader:
    """The state vector from /sava/state arrays in the plant's own entry order (the controller's hot path);
    a message in another order goes through :func:`unpack_state` by name."""

    def __init__(self, layout: StateLayout) -> None:
        self.layout = layout
        self.names = state_names(layout)
        k = {n: i for i, n in enumerate(self.names)}
        self._pos_to = np.array([ip for _b, ip, _iv in layout.bodies] + [layout.av1, layout.av2])
        self._pos_from = np.array([k[b] for b, _ip, _iv in layout.bodies] + [k[v] for v in VALVE_ENTRIES])
        self._vel_to = np.array([iv for _b, _ip, iv in layout.bodies if iv is not None])
        self._vel_from = np.array([k[b] for b, _ip, iv in layout.bodies if iv is not None])
        self._dp_to = np.array([layout.dp1, layout.dp2])
        self._dp_from = np.array([k[a] for a in ACTUATOR_ENTRIES])

    def read(self, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray, out: np.ndarray) -> np.ndarray:
        out[self._pos_to] = position[self._pos_from]
        out[self._vel_to] = velocity[self._vel_from]
        out[self._dp_to] = effort[self._dp_from]
        return out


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
