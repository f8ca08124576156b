"""Run the node graph: road, controller, plant (and a recorder) as processes in a private DDS domain.

Pure Python (no rclpy here): it writes one ``--params-file`` from the same dataclasses the nodes
declare their parameters from, starts the nodes with :class:`~sava_ros.graph.launcher.Launcher`, waits
for the plant to finish (it ends itself after ``duration``), stops the others cleanly (the recorder
closes its bag) and returns the plant's summary. ``--single-process`` runs the same nodes in one process
(:mod:`sava_ros.nodes.graph`).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import yaml

from sava_ros.contract import Mode
from sava_ros.errors import GraphError
from sava_ros.graph.domain import allocate_domain
from sava_ros.graph.launcher import Launcher, NodeSpec, node_argv
from sava_ros.models.params import PlantParams, to_dict
from sava_ros.runconfig import ControllerRunConfig, PlantRunConfig, RecorderRunConfig, RoadRunConfig

#: Node names as the nodes name themselves (the params-file sections).
NODE_NAMES = {"plant": "sava_plant", "controller": "sava_controller", "road": "sava_road", "recorder": "sava_recorder"}
MODULES = {k: f"sava_ros.nodes.{k}" for k in NODE_NAMES}
#: Lockstep: wall time allowed per simulated second on top of the start-up allowance (a slow machine
#: runs lockstep at a few hundred steps per second).
LOCKSTEP_WALL_PER_SIM_S = 30.0
START_ALLOWANCE_S = 60.0


@dataclass(frozen=True)
class GraphConfig:
    """One run of the graph (what ``sava graph`` takes)."""

    params: PlantParams
    plant: PlantRunConfig
    controller: ControllerRunConfig
    road: RoadRunConfig
    recorder: RecorderRunConfig | None = None  # None: no bag

    @property
    def mode(self) -> Mode:
        return self.plant.mode


def _flat(obj: Any) -> dict[str, Any]:
    """Parameters of a dataclass; empty lists are left out (ROS cannot type them: the default applies)."""
    out: dict[str, Any] = {}
    for key, value in to_dict(obj).items():
        if isinstance(value, tuple | list):
            if not value:
                continue
            value = list(value)
        out[key] = value
    return out


def params_document(cfg: GraphConfig) -> dict[str, Any]:
    """The ``--params-file`` content: physical parameters for every node, run options per node."""
    lockstep = cfg.mode is Mode.LOCKSTEP
    doc: dict[str, Any] = {"/**": {"ros__parameters": {**_flat(cfg.params)}}}
    plant, controller, road = cfg.plant, cfg.controller, cfg.road
    if cfg.recorder is not None:  # nothing starts before the recorder listens too, so the bag misses nothing
        plant = dataclasses.replace(plant, min_state_subscribers=max(plant.min_state_subscribers, 2))
        controller = dataclasses.replace(controller, min_subscribers=max(controller.min_subscribers, 2))
        road = dataclasses.replace(road, min_subscribers=max(road.min_subscribers, 2))
    sections: dict[str, Any] = {"plant": plant, "controller": controller, "road": road}
    if cfg.recorder is not None:
        sections["recorder"] = cfg.recorder
    for key, run in sections.items():
        values = _flat(run)
        if key != "plant":
            values["use_sim_time"] = lockstep  # the plant owns /clock; everyone else follows it
        doc[f"/{NODE_NAMES[key]}"] = {"ros__parameters": values}
    return doc


def write_params_file(cfg: GraphConfig, path: Path) -> Path:
    def plain(o: Any) -> Any:
        if isinstance(o, dict):
            return {k: plain(v) for k, v in o.items()}
        if isinstance(o, list):
            return [plain(v) for v in o]
        return o.value if isinstance(o, Enum) else o

    path.write_text(yaml.safe_dump(plain(params_document(cfg)), sort_keys=False))
    return path


def parse_summary(lines: list[str]) -> dict[str, Any]:
    """The plant's final ``summary {json}`` log line."""
    for line in reversed(lines):
        if "summary {" in line:
            return dict(json.loads(line[line.index("summary {") + len("summary ") :]))
    raise GraphError("the plant ended without its summary line; see its log above")


def node_order(cfg: GraphConfig) -> list[str]:
    """Start order: the recorder first (so it misses nothing), the plant last."""
    return (["recorder"] if cfg.recorder is not None else []) + ["road", "controller", "plant"]


def run_graph(
    cfg: GraphConfig,
    *,
    sink: Callable[[str], None] | None = None,
    env: Mapping[str, str] | None = None,
    single_process: bool = False,
) -> dict[str, Any]:
    """Run the graph to completion; return the plant's summary. Raises GraphError when a node dies."""
    if cfg.recorder is not None and Path(cfg.recorder.path).exists() and any(Path(cfg.recorder.path).iterdir()):
        raise GraphError(f"bag directory {cfg.recorder.path} exists and is not empty; choose a new --bag name")
    timeout = START_ALLOWANCE_S + (LOCKSTEP_WALL_PER_SIM_S if cfg.mode is Mode.LOCKSTEP else 1.5) * cfg.plant.duration
    with tempfile.TemporaryDirectory(prefix="sava_graph_") as tmp, allocate_domain() as lease:
        params_file = write_params_file(cfg, Path(tmp) / "params.yaml")
        child_env = lease.env(env)
        if single_process:
            argv = (sys.executable, "-m", "sava_ros.nodes.graph", str(params_file), *node_order(cfg))
            specs = [NodeSpec("graph", argv, finishes=True)]
        else:
            specs = [
                NodeSpec(k, node_argv(MODULES[k], params_files=[params_file]), finishes=(k == "plant"))
                for k in node_order(cfg)
            ]
        with Launcher(specs, env=child_env, sink=sink) as graph:
            graph.wait(timeout=timeout)
            finisher = "graph" if single_process else "plant"
            summary = parse_summary(graph.tail(finisher))
        codes = graph.returncodes
        bad = {k: v for k, v in codes.items() if v not in (0, -2)}  # -2: stopped by our SIGINT
        if bad:
            raise GraphError(
                "nodes ended with errors after the run:\n"
                + "\n".join(_ending(name, rc, name in graph.killed, graph.tail(name)) for name, rc in bad.items())
            )
    summary["domain_id"] = lease.domain_id
    return summary


def _ending(name: str, rc: int, killed: bool, tail: list[str]) -> str:
    """How one node ended badly, with its last log lines (for a killed node: its stacks)."""
    how = "ignored SIGINT and SIGTERM and was killed" if killed else f"exited with code {rc}"
    last = "\n    ".join(tail[-40:]) or "(no output)"
    return f"  node '{name}' {how}; last lines:\n    {last}"
