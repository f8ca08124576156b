"""Run the node graph: road, controller, plant (and a recorder) as processes in a private DDS domain.

Pure Python (no rclpy here): it writes one ``--params-file`` from the same dataclasses the nodes
declare their parameters from, starts the nodes with :class:`~sava_ros.graph.launcher.Launcher`, waits
for the plant to finish (it ends itself after ``duration``), stops the others cleanly (the recorder
closes its bag) and returns a :class:`GraphRun`: every node writes its run summary as JSON to the
``summary_path`` the params file gives it, and the runner reads those files (data, not log lines).
Whenever a bag is recorded, the run's description (:class:`~sava_ros.contract.RunInfo`) goes with it.
``single_process`` runs the same nodes on one runtime in one process (:mod:`sava_ros.nodes.graph`).

With a :class:`RigConfig` (``sava graph --rig sim|serial``) the plant is not started: ``sava-valve-driver``
on the ``sim`` backend with its sensor model (or on the ``serial`` backend, a device on a port) stands in for
the rig, ``sava-estimator`` completes its state and the controller reads ``/sava/state_estimate``; the driver
ends the run after ``duration`` (of simulated rig time, or of its own ticks on a serial rig).
That graph runs realtime only (the driver ticks on the wall clock; it has no lockstep protocol).

With a :class:`~sava_ros.runconfig.FoxgloveRunConfig` (``sava graph --foxglove``) ``sava-foxglove`` serves
every topic live to the Foxglove app, always as a process of its own (with ``single_process`` too: a viewer
must not share the control loop's runtime). The nodes count its subscriptions among those they wait for
at the start (as the recorder's), so a viewer sees the run from its first step; nothing ever waits for a
client.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import json
import os
import socket
import sys
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import yaml

from sava_ros.contract import DIAGNOSTICS, STATE_ESTIMATE, Mode, RunInfo
from sava_ros.errors import GraphError
from sava_ros.graph.domain import DomainLease, allocate_domain
from sava_ros.graph.launcher import Launcher, NodeSpec, node_argv
from sava_ros.hardware.options import SerialOptions, SimOptions
from sava_ros.models.params import PlantParams, to_dict
from sava_ros.runconfig import (
    ControllerRunConfig,
    DriverRunConfig,
    EstimatorRunConfig,
    FoxgloveRunConfig,
    PlantRunConfig,
    RealtimeOptions,
    RecorderRunConfig,
    RoadRunConfig,
)
from sava_ros.sim.loops import PlantSummary

#: Node names as the nodes name themselves (the params-file sections).
NODE_NAMES = {
    "plant": "sava_plant",
    "controller": "sava_controller",
    "road": "sava_road",
    "recorder": "sava_recorder",
    "valve_driver": "sava_valve_driver",
    "estimator": "sava_estimator",
    "foxglove": "sava_foxglove",
}
MODULES = {k: f"sava_ros.nodes.{k}" for k in NODE_NAMES}
#: Lockstep: wall time allowed per simulated second on top of the start-up allowance (a slow machine
#: runs lockstep at a few hundred steps per second).
LOCKSTEP_WALL_PER_SIM_S = 30.0
START_ALLOWANCE_S = 60.0


@dataclass(frozen=True)
class RigConfig:
    """``--rig``: the valve driver on a rig (``driver.backend``: the simulated one with its sensor model, or a
    serial device) and the estimator. The options of the driver's backend: ``sim`` or ``serial``."""

    driver: DriverRunConfig
    estimator: EstimatorRunConfig
    sim: SimOptions | None = None
    serial: SerialOptions | None = None

    def __post_init__(self) -> None:
        options = {"sim": self.sim, "serial": self.serial}
        if self.driver.backend not in options or options[self.driver.backend] is None:
            raise GraphError(
                f"a rig run needs the driver on the sim or serial backend with its options, got "
                f"backend {self.driver.backend!r}"
            )

    def backend_options(self) -> tuple[str, Any]:
        """(the driver's parameter prefix, the backend's options)."""
        return self.driver.backend, self.sim if self.driver.backend == "sim" else self.serial


@dataclass(frozen=True)
class GraphConfig:
    """One run of the graph (what ``sava graph`` takes)."""

    params: PlantParams
    plant: PlantRunConfig
    controller: ControllerRunConfig
    road: RoadRunConfig
    recorder: RecorderRunConfig | None = None  # None: no bag
    rig: RigConfig | None = None  # None: the plant node; else driver (sim or serial backend) + estimator
    foxglove: FoxgloveRunConfig | None = None  # None: no live view
    #: Subscribers besides the graph's own that each control-loop topic must have before the run starts
    #: (``sava graph --monitor``: the monitor sees the whole run, and never stands in for the recorder).
    watchers: int = 0

    def __post_init__(self) -> None:
        if self.rig is not None and self.mode is not Mode.REALTIME:
            raise GraphError(
                "--rig runs realtime only: the valve driver ticks on the wall clock and has no "
                "lockstep protocol; use --mode realtime (docs/estimation.md section 8)"
            )

    @property
    def mode(self) -> Mode:
        return self.plant.mode

    def run_info(self) -> RunInfo:
        """The description recorded with the bag of this run."""
        return RunInfo(
            params=self.params,
            controller=self.controller.controller,
            case=self.controller.case,
            road=self.road.road,
            speed_kmh=self.road.speed_kmh,
            seed=self.road.seed,
            mode=self.mode,
            duration=self.plant.duration if self.rig is None else self.rig.driver.duration,
            rig="" if self.rig is None else self.rig.driver.backend,
        )


@dataclass(frozen=True)
class NodeSummary:
    """One node's run summary, as it wrote it at its end (``sava_ros.nodes.runtime``)."""

    node: str
    ending: str  # "finished", "signal SIGINT", "error"
    cpu_s: float  # CPU time of the whole process (DDS threads included)
    wall_s: float
    sent: dict[str, int]  # messages published, per topic
    taken: dict[str, int]  # messages taken by the loop, per topic
    tick: dict[str, Any] | None  # tick count, missed deadlines, wake-up lateness (periodic nodes)
    runtime: dict[str, Any]
    report: dict[str, Any]

    @classmethod
    def load(cls, path: Path) -> NodeSummary:
        doc = json.loads(path.read_text())
        rt = doc["runtime"]
        return cls(
            node=doc["node"],
            ending=doc["ending"],
            cpu_s=float(rt["cpu_s"]),
            wall_s=float(rt["wall_s"]),
            sent=dict(doc["sent"]),
            taken=dict(doc["taken"]),
            tick=doc.get("tick"),
            runtime=rt,
            report=dict(doc["report"]),
        )


@dataclass(frozen=True)
class GraphRun:
    """What a graph run did: the plant's figures, every node's summary, the DDS domain it ran in."""

    plant: PlantSummary | None  # None: a --rig run (no plant node; the driver's summary is in nodes)
    nodes: dict[str, NodeSummary]
    domain_id: int
    bag: str | None = None

    @property
    def periods(self) -> int:
        """Control periods run: the plant's steps, or on a rig the driver's valve writes."""
        if self.plant is not None:
            return self.plant.steps
        return int(self.nodes["valve_driver"].report.get("writes", 0)) if "valve_driver" in self.nodes else 0

    def cpu_per_period_us(self) -> dict[str, float]:
        """Each node's process CPU time per control period [us] (at 1 kHz on 2 cores the budget is 2000 us)."""
        steps = max(1, self.periods)
        return {name: round(1e6 * n.cpu_s / steps, 1) for name, n in self.nodes.items()}

    def unrecorded(self) -> dict[str, int]:
        """Per control-loop topic: messages the nodes sent that the recorder did not record (empty: nothing
        lost). /diagnostics is left out: a node's first summary can go out before the recorder has matched
        its publisher (volatile QoS), and losing a periodic summary loses no data of the run."""
        rec = self.nodes.get("recorder")
        if rec is None:
            return {}
        recorded: dict[str, int] = rec.report.get("recorded", {})
        sent: dict[str, int] = {}
        for name, n in self.nodes.items():
            if name != "recorder":
                for topic, count in n.sent.items():
                    if topic != DIAGNOSTICS.name:
                        sent[topic] = sent.get(topic, 0) + count
        return {t: c - recorded.get(t, 0) for t, c in sent.items() if c > recorded.get(t, 0)}


#: CPUs from which ``--rt`` gives each node of a rig's chain (driver, estimator, controller) its own CPU.
RIG_OWN_CPUS = 4


def with_rt_preset(cfg: GraphConfig) -> GraphConfig:
    """``sava graph --rt``: real-time hygiene for every node (docs/ros_runtime.md has the measured effect).

    The control loop (plant and controller, which run one after the other each period) gets the last CPU
    this process may use and SCHED_FIFO (plant 80, controller 79); road (70) and recorder (no FIFO: its
    bursts must not starve anyone) get the first CPU; all lock their memory and freeze the garbage
    collector; the plant holds the CPUs out of idle states (``cpu_dma_latency`` 0) while it runs. On a single
    CPU everyone shares it.

    On a rig (``--rig``) the valve driver takes the plant's place (80, the last CPU, ``cpu_dma_latency``);
    the estimator (79) and the controller (79) each get a CPU of their own from RIG_OWN_CPUS CPUs on
    (driver, controller, estimator on the last three, recorder on the first); on fewer the estimator takes
    the first CPU: driver + controller (~0.75 ms of CPU per 1 ms period measured) and the estimator
    (~0.4 ms) do not fit one CPU together. The recorder gets FIFO 1: below the estimator it may share a
    CPU with, above the machine's other work, so the bag keeps every sample. docs/estimation.md section 8."""
    cpus = sorted(os.sched_getaffinity(0))
    loop_cpu, side_cpu = (cpus[-1],), (cpus[0],)

    def rt(run: Any, cpu: tuple[int, ...], priority: int, latency: int = -1) -> Any:
        opts = RealtimeOptions(
            cpus=cpu, priority=priority, lock_memory=True, freeze_gc=True, cpu_dma_latency_us=latency
        )
        return dataclasses.replace(run, rt=opts)

    rig = cfg.rig
    recorder_priority = 0
    controller_cpu = loop_cpu
    if rig is not None:  # the driver is the rig's clock as the plant is the simulation's
        estimator_cpu = side_cpu
        if len(cpus) >= RIG_OWN_CPUS:  # a CPU of its own for each node of the chain
            controller_cpu, estimator_cpu = (cpus[-2],), (cpus[-3],)
        rig = dataclasses.replace(
            rig, driver=rt(rig.driver, loop_cpu, 80, latency=0), estimator=rt(rig.estimator, estimator_cpu, 79)
        )
        # below the estimator it may share a CPU with, above the machine's other work: without FIFO the
        # recorder starved on that CPU and a rig bag lost a third of its samples (measured, load 6)
        recorder_priority = 1
    return dataclasses.replace(
        cfg,
        plant=rt(cfg.plant, loop_cpu, 80, latency=0),  # one process holds the system-wide request
        controller=rt(cfg.controller, controller_cpu, 79),
        road=rt(cfg.road, side_cpu, 70),
        recorder=rt(cfg.recorder, side_cpu, recorder_priority) if cfg.recorder is not None else None,
        rig=rig,
        foxglove=rt(cfg.foxglove, side_cpu, 0) if cfg.foxglove is not None else None,
    )


def _flat(obj: Any) -> dict[str, Any]:
    """Parameters of a dataclass; empty lists are left out at any depth (ROS cannot type them: the default
    applies)."""

    def clean(d: dict[str, Any]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in d.items():
            if isinstance(value, dict):
                value = clean(value)
            elif isinstance(value, tuple | list):
                if not value:
                    continue
                value = list(value)
            out[key] = value
        return out

    return clean(to_dict(obj))


def params_document(cfg: GraphConfig, summary_dir: Path | None = None) -> dict[str, Any]:
    """The ``--params-file`` content: physical parameters for every node, run options per node (and, with
    ``summary_dir``, where each node writes its run summary)."""
    doc: dict[str, Any] = {"/**": {"ros__parameters": {**_flat(cfg.params)}}}
    plant, controller, road = cfg.plant, cfg.controller, cfg.road
    # nothing starts before the recorder, the live view and the watchers listen too, so the bag and the
    # view miss nothing (only the start waits for them: a listener that dies later holds nobody)
    subs = 1 + (cfg.recorder is not None) + (cfg.foxglove is not None) + cfg.watchers
    if subs > 1:
        plant = dataclasses.replace(plant, min_state_subscribers=max(plant.min_state_subscribers, subs))
        controller = dataclasses.replace(controller, min_subscribers=max(controller.min_subscribers, subs))
        road = dataclasses.replace(road, min_subscribers=max(road.min_subscribers, subs))
    sections: dict[str, Any] = {"plant": plant, "controller": controller, "road": road}
    if cfg.rig is not None:
        del sections["plant"]
        # the controller answers the driver (and the recorder): the estimate stands between them
        sections["controller"] = dataclasses.replace(
            controller, state_topic=STATE_ESTIMATE.name, min_subscribers=controller.min_subscribers
        )
        del sections["road"]  # the simulated rig carries its own road (SimOptions.road): see node_order
        sections["estimator"] = dataclasses.replace(  # the controller, recorder, view and watchers hear every estimate
            cfg.rig.estimator, min_subscribers=max(cfg.rig.estimator.min_subscribers, subs)
        )
        # the estimator, the recorder, the view and the watchers hear the rig's first sample
        sections["valve_driver"] = dataclasses.replace(
            cfg.rig.driver, min_state_subscribers=max(cfg.rig.driver.min_state_subscribers, subs)
        )
    if cfg.recorder is not None:
        recorder = cfg.recorder
        if not recorder.run_info:  # every bag the runner records carries its run's description
            recorder = dataclasses.replace(recorder, run_info=cfg.run_info().to_json())
        sections["recorder"] = recorder
    if cfg.foxglove is not None:
        sections["foxglove"] = cfg.foxglove
    for key, run in sections.items():
        if summary_dir is not None:
            run = dataclasses.replace(run, summary_path=str(summary_dir / f"{key}.json"))
        doc[f"/{NODE_NAMES[key]}"] = {"ros__parameters": _flat(run)}
    if cfg.rig is not None:  # the driver declares its backend's options under "sim." or "serial."
        prefix, options = cfg.rig.backend_options()
        doc[f"/{NODE_NAMES['valve_driver']}"]["ros__parameters"][prefix] = _flat(options)
    return doc


def write_params_file(cfg: GraphConfig, path: Path, summary_dir: Path | None = None) -> Path:
    def plain(o: Any) -> Any:
        if isinstance(o, dict):
            return {k: plain(v) for k, v in o.items()}
        if isinstance(o, list):
            return [plain(v) for v in o]
        return o.value if isinstance(o, Enum) else o

    path.write_text(yaml.safe_dump(plain(params_document(cfg, summary_dir)), sort_keys=False))
    return path


def read_summaries(summary_dir: Path, names: list[str]) -> dict[str, NodeSummary]:
    """The summaries the nodes wrote; GraphError naming a node whose summary is missing or unreadable."""
    out: dict[str, NodeSummary] = {}
    for name in names:
        path = summary_dir / f"{name}.json"
        try:
            out[name] = NodeSummary.load(path)
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise GraphError(
                f"node '{name}' ended without a readable run summary ({path.name}: {err}); see its log above"
            ) from err
    return out


def node_order(cfg: GraphConfig) -> list[str]:
    """Start order: the live view and the recorder first (so they miss nothing), the plant (or the rig's
    driver) last."""
    first = ["foxglove"] if cfg.foxglove is not None else []
    first += ["recorder"] if cfg.recorder is not None else []
    if cfg.rig is not None:
        # no road node: the sim backend steps its own road with the rig, and a road node on the wall clock
        # would record a second road, out of step with it, for a CPU the 1 kHz loop needs
        return [*first, "controller", "estimator", "valve_driver"]
    return [*first, "road", "controller", "plant"]


def check_port_free(host: str, port: int) -> None:
    """GraphError (one line) when ``host:port`` cannot be bound, before any node starts: a taken port would
    otherwise end the live view's node only after the graph is up."""
    if port == 0:
        return
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds: TIME_WAIT is free
        try:
            sock.bind((host, port))
        except OSError as err:
            why = (
                "the port is in use (another sava-foxglove or Foxglove bridge?): stop it or choose another "
                "port (sava graph --foxglove HOST:PORT, sava-foxglove -p port:=N)"
                if err.errno == errno.EADDRINUSE
                else f"{err.strerror}: give an address of this machine, e.g. 127.0.0.1"
            )
            raise GraphError(f"cannot serve Foxglove on {host}:{port}: {why}") from err


class NodesUp:
    """A log sink (``run_graph(sink=...)``) that calls ``on_up()`` once, when every node of the run has
    logged its first line, which each node does when it is built: its DDS participant exists.

    A tool that joins the domain after that (``sava graph --monitor``, a test's ``sava topic echo``) takes
    a later participant id: with localhost-only discovery a new participant reaches the first few ids of
    the domain at once and the others only as discovery goes round, so the graph's own nodes come first.
    Every line is passed on to ``sink``."""

    def __init__(self, cfg: GraphConfig, on_up: Callable[[], None], sink: Callable[[str], None] | None = None) -> None:
        self._waiting = {f"[{NODE_NAMES[k]}]" for k in node_order(cfg)}
        self._on_up: Callable[[], None] | None = on_up
        self._sink = sink

    def __call__(self, line: str) -> None:
        if self._on_up is not None:
            self._waiting = {name for name in self._waiting if name not in line}
            if not self._waiting:
                on_up, self._on_up = self._on_up, None
                on_up()
        if self._sink is not None:
            self._sink(line)


def _ender(cfg: GraphConfig) -> str:
    """The node whose end is the end of the run."""
    return "valve_driver" if cfg.rig is not None else "plant"


def run_graph(
    cfg: GraphConfig,
    *,
    sink: Callable[[str], None] | None = None,
    env: Mapping[str, str] | None = None,
    single_process: bool = False,
    lease: DomainLease | None = None,
) -> GraphRun:
    """Run the graph to completion. Raises GraphError when a node dies or ends without its summary.

    ``lease``: run in this domain, which the caller holds (and releases), e.g. to watch the run with
    ``sava monitor --domain N`` from its start; by default the run leases one of its own."""
    if cfg.recorder is not None and Path(cfg.recorder.path).exists() and any(Path(cfg.recorder.path).iterdir()):
        raise GraphError(f"bag directory {cfg.recorder.path} exists and is not empty; choose a new --bag name")
    if cfg.rig is not None and single_process:
        raise GraphError("--rig runs as separate processes only; drop --single-process")
    if cfg.foxglove is not None:
        check_port_free(cfg.foxglove.host, cfg.foxglove.port)
    duration = cfg.rig.driver.duration if cfg.rig is not None else cfg.plant.duration
    timeout = START_ALLOWANCE_S + (LOCKSTEP_WALL_PER_SIM_S if cfg.mode is Mode.LOCKSTEP else 1.5) * duration
    held = contextlib.nullcontext(lease) if lease is not None else allocate_domain()
    with tempfile.TemporaryDirectory(prefix="sava_graph_") as tmp, held as lease:
        summary_dir = Path(tmp)
        params_file = write_params_file(cfg, summary_dir / "params.yaml", summary_dir)
        child_env = lease.env(env)
        if single_process:
            composed = [k for k in node_order(cfg) if k != "foxglove"]
            argv = (sys.executable, "-m", "sava_ros.nodes.graph", str(params_file), *composed)
            specs = [NodeSpec("graph", argv, finishes=True)]
            if cfg.foxglove is not None:
                specs.insert(0, NodeSpec("foxglove", node_argv(MODULES["foxglove"], params_files=[params_file])))
        else:
            specs = [
                NodeSpec(k, node_argv(MODULES[k], params_files=[params_file]), finishes=(k == _ender(cfg)))
                for k in node_order(cfg)
            ]
        with Launcher(specs, env=child_env, sink=sink) as graph:
            graph.wait(timeout=timeout)
        codes = graph.returncodes
        bad = {k: v for k, v in codes.items() if v not in (0, -2)}  # -2: stopped by our SIGINT
        if bad:
            raise GraphError(
                "nodes ended with errors after the run:\n"
                + "\n".join(_ending(name, rc, name in graph.killed, graph.tail(name)) for name, rc in bad.items())
            )
        nodes = read_summaries(summary_dir, node_order(cfg))
    plant = PlantSummary.from_dict(nodes["plant"].report) if "plant" in nodes else None
    return GraphRun(
        plant=plant, nodes=nodes, domain_id=lease.domain_id, bag=cfg.recorder.path if cfg.recorder is not None else None
    )


def _ending(name: str, rc: int, killed: bool, tail: list[str]) -> str:
    """How one node ended badly, with its last log lines (for a killed node: its stacks)."""
    how = "ignored SIGINT and SIGTERM and was killed" if killed else f"exited with code {rc}"
    last = "\n    ".join(tail[-40:]) or "(no output)"
    return f"  node '{name}' {how}; last lines:\n    {last}"
