"""Bags of offline simulations, written exactly as the graph's recorder would see a lockstep run.

Each control period k publishes /clock, /sava/state, /sava/road and the answering /sava/valve_cmd, all
stamped t_k; the messages are real JointState/Clock/DiagnosticArray messages serialized by rclpy (tests
may import rclpy; the analysis may not).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message

from sava_ros.bag import BagWriter
from sava_ros.contract import (
    CLOCK,
    DIAGNOSTICS,
    NS_PER_S,
    ROAD,
    STATE,
    VALVE_CMD,
    ns_from_s,
    pack_command,
    pack_road,
    pack_state,
)
from sava_ros.control import make_controller
from sava_ros.models.params import PlantParams
from sava_ros.nodes.messages import clock_msg, time_msg, to_msg
from sava_ros.road import make_road
from sava_ros.sim.result import SimResult
from sava_ros.sim.simulate import simulate

#: Wall-clock start of the synthetic recordings [ns] (2026-01-01T00:00:00Z).
T0_NS = 1_767_225_600 * NS_PER_S
#: Wall time one lockstep period takes in the synthetic recordings [ns].
WALL_PERIOD_NS = 400_000
#: Transport delay publish -> recorder [ns].
DELAY_NS = 20_000
#: Controller time from receiving a state to publishing its command [ns].
COMPUTE_NS = 90_000

CommandEdit = Callable[[int, np.ndarray], np.ndarray]


def run(
    model: str = "lumped",
    road: str = "swell",
    controller: str = "lyapunov",
    case: str = "both",
    duration: float = 1.0,
    seed: int = 0,
) -> SimResult:
    params = PlantParams.default(model)
    profile = make_road(road, speed_kmh=50.0, duration=duration, seed=seed)
    return simulate(params, profile, make_controller(controller, params, case), duration=duration)


def diagnostics(stamp_ns: int, name: str, values: dict[str, str]) -> DiagnosticArray:
    status = DiagnosticStatus(level=b"\x00", name=name, message="running", hardware_id="sava_ros")
    status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    msg = DiagnosticArray()
    msg.header.stamp = time_msg(stamp_ns)
    msg.status = [status]
    return msg


def write_run_bag(
    path: Path,
    result: SimResult,
    *,
    edit: CommandEdit | None = None,
    skip_commands: frozenset[int] = frozenset(),
    wall_period_ns: int = WALL_PERIOD_NS,
    realtime: bool = False,
    plant_values: dict[str, str] | None = None,
    **writer_options: object,
) -> Path:
    """Record ``result`` as the graph would in lockstep (``realtime``: no /clock, every message stamped
    with its wall send time, commands with their state's); ``edit(k, areas)`` alters the k-th command;
    ``plant_values`` add to (or replace) the plant's final diagnostics values."""
    with BagWriter(path, **writer_options) as w:  # type: ignore[arg-type]
        for topic in (CLOCK, STATE, ROAD, VALVE_CMD, DIAGNOSTICS):
            w.add_topic(topic.name, topic.type, topic.qos)

        def put(topic: str, msg: object, sent: int) -> None:
            w.write(topic, serialize_message(msg), log_time_ns=sent + DELAY_NS, publish_time_ns=sent)

        for k in range(len(result.t)):
            wall = T0_NS + k * wall_period_ns
            stamp = wall + 2_000 if realtime else ns_from_s(float(result.t[k]))
            road = (float(result.road[k, 0]), float(result.road[k, 1]))
            if not realtime:
                put(CLOCK.name, clock_msg(stamp), wall)
            put(ROAD.name, to_msg(pack_road(road, wall + 1_000 if realtime else stamp)), wall + 1_000)
            put(STATE.name, to_msg(pack_state(result.params, result.x[k], road, stamp)), wall + 2_000)
            if k not in skip_commands:
                areas = result.cmd[k] if edit is None else edit(k, result.cmd[k].copy())
                put(VALVE_CMD.name, to_msg(pack_command(areas, stamp)), wall + 2_000 + DELAY_NS + COMPUTE_NS)
        end = T0_NS + len(result.t) * wall_period_ns
        plant = {"steps": str(len(result.t)), **(plant_values or {})}
        put(DIAGNOSTICS.name, diagnostics(end, "sava/plant", plant), end)
        put(DIAGNOSTICS.name, diagnostics(end, "sava/controller", {"commands": str(len(result.t))}), end + 10)
    return path
