"""``sava graph``: run the ROS 2 node graph (road, controller, plant, recorder) and summarise the run;
``--rig sim`` puts the valve driver on the simulated rig and the estimator in the plant's place, ``--rig
serial --device PORT`` the driver on a serial device (a rig, or the fake device on a pty)."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from sava_ros.cli.options import field_type
from sava_ros.cli.simulate import add_run_arguments, params_from_args
from sava_ros.errors import SavaError
from sava_ros.paths import new_output_dir
from sava_ros.progress import WallClockStatus, echo
from sava_ros.timebase import Mode

if TYPE_CHECKING:
    from sava_ros.graph.runner import GraphConfig, GraphRun
    from sava_ros.runconfig import FoxgloveRunConfig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "graph",
        help="run the ROS 2 node graph, optionally recording to a bag",
        description="Start the road, controller and plant nodes (and a recorder with --bag) in a "
        "private DDS domain, run for --duration of simulated time, stop cleanly.",
    )
    add_run_arguments(p)
    p.add_argument(
        "--mode",
        choices=[m.value for m in Mode],
        default=None,
        help="lockstep: sim time, deterministic, as fast as the graph allows; realtime: wall clock "
        "(default lockstep; with --rig, realtime, the only mode it runs in)",
    )
    p.add_argument(
        "--rig",
        choices=["sim", "serial"],
        default=None,
        help="sim: the valve driver on the simulated rig (sensor model 'rig': what a rig measures) "
        "instead of the plant, with sava-estimator completing its state for the controller; serial: the "
        "driver on the serial device at --device (docs/estimation.md section 8)",
    )
    p.add_argument(
        "--device",
        default=None,
        metavar="PORT",
        help="--rig serial: the device's port (e.g. /dev/serial/by-id/...; the fake device prints one)",
    )
    p.add_argument(
        "--baudrate",
        type=field_type("sava_ros.hardware.options:SerialOptions", "baudrate"),
        default=None,
        help="--rig serial: UART speed (default: the valve driver's serial.baudrate parameter)",
    )
    p.add_argument("--bag", type=Path, default=None, help="record every topic into this bag directory")
    p.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    p.add_argument(
        "--foxglove",
        nargs="?",
        const=DEFAULT_FOXGLOVE,
        default=None,
        metavar="HOST:PORT",
        help=f"serve every topic live to the Foxglove app (sava-foxglove) on HOST:PORT (default {DEFAULT_FOXGLOVE}); "
        "open ws://HOST:PORT in Foxglove with config/foxglove_layout.json (docs/observability.md)",
    )
    p.add_argument("--single-process", action="store_true", help="run all nodes in one process (one runtime)")
    p.add_argument(
        "--rt",
        action="store_true",
        help="real-time hygiene: CPU affinity, SCHED_FIFO, mlockall, GC frozen "
        "(docs/ros_runtime.md; what the system refuses is reported and skipped)",
    )
    p.add_argument(
        "--command-timeout",
        type=field_type("sava_ros.runconfig:PlantRunConfig", "command_timeout"),
        default=None,
        help="plant watchdog [s] (default: the plant's command_timeout parameter, docs/node_parameters.md)",
    )
    p.add_argument("--quiet", action="store_true", help="do not echo the nodes' logs")
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no live status line (shown only when stderr is a terminal: the wall time of the run so far)",
    )
    p.add_argument(
        "--monitor",
        action="store_true",
        help="run `sava monitor` in the graph's domain while the graph runs (the run waits for it to "
        "listen; the nodes' logs are not echoed on a terminal, where the live table is)",
    )
    p.add_argument(
        "--allow-degraded",
        action="store_true",
        help="exit 0 even when control did not happen (too few steps under an accepted command: "
        "sava_ros.sim.loops.CONTROLLED_FRACTION; or steps on a stale road); default: exit 3",
    )
    p.set_defaults(func=run)


#: Where ``--foxglove`` without a value serves: the Foxglove app's default WebSocket address (the defaults
#: of FoxgloveRunConfig, written out so that ``--help`` needs no parameter module; a test ties them).
DEFAULT_FOXGLOVE = "127.0.0.1:8765"


def foxglove_from_arg(value: str | None) -> FoxgloveRunConfig | None:
    """``--foxglove HOST:PORT`` (or ``PORT``, or ``[v6addr]:PORT``) as the node's run options."""
    if value is None:
        return None
    from sava_ros.runconfig import FoxgloveRunConfig

    host, sep, port = value.rpartition(":")
    if not sep:
        host, port = FoxgloveRunConfig.host, value
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not 0 <= number <= 65535:
        raise SavaError(f"--foxglove {value}: give HOST:PORT, a port of 0-65535, e.g. --foxglove {DEFAULT_FOXGLOVE}")
    return FoxgloveRunConfig(host=host.strip("[]") or FoxgloveRunConfig.host, port=number)


def config_from_args(args: argparse.Namespace) -> GraphConfig:
    from sava_ros.control.registry import make_controller
    from sava_ros.graph.runner import GraphConfig, RigConfig, with_rt_preset
    from sava_ros.hardware.options import SerialOptions, SimOptions
    from sava_ros.road import make_road
    from sava_ros.runconfig import (
        ControllerRunConfig,
        DriverRunConfig,
        EstimatorRunConfig,
        PlantRunConfig,
        RecorderRunConfig,
        RoadRunConfig,
    )

    timeout = PlantRunConfig.command_timeout if args.command_timeout is None else args.command_timeout
    params = params_from_args(args)
    make_controller(args.controller, params, args.case)  # fail here, not in a node, on a bad name
    make_road(args.road, speed_kmh=args.speed_kmh, duration=args.duration, seed=args.seed)
    recorder = None
    if args.bag is not None:  # the runner records the run's description with it
        recorder = RecorderRunConfig(path=str(args.bag.resolve()), compression=args.compression)
    rig = getattr(args, "rig", None)
    mode = Mode(args.mode or (Mode.REALTIME.value if rig else Mode.LOCKSTEP.value))
    rig_cfg = None
    device = getattr(args, "device", None)
    if device is not None and rig != "serial":
        raise SavaError("--device names the port of a serial rig; add --rig serial")
    if rig is not None:
        sim = serial = None
        if rig == "sim":
            sim = SimOptions(
                road=args.road, speed_kmh=args.speed_kmh, duration=args.duration, seed=args.seed, sensor_model="rig"
            )
        else:
            if not device:
                raise SavaError("--rig serial needs the device's port: --device PATH (e.g. /dev/ttyACM0)")
            baud = SerialOptions.baudrate if args.baudrate is None else args.baudrate
            serial = SerialOptions(port=device, baudrate=baud)
        rig_cfg = RigConfig(
            driver=DriverRunConfig(
                backend=rig,
                rate_hz=params.integration.control_rate_hz,
                command_timeout=timeout,
                duration=args.duration,
            ),
            estimator=EstimatorRunConfig(mode=mode, command_timeout=timeout),
            sim=sim,
            serial=serial,
        )
    cfg = GraphConfig(
        params=params,
        plant=PlantRunConfig(mode=mode, duration=args.duration, command_timeout=timeout),
        controller=ControllerRunConfig(mode=mode, controller=args.controller, case=args.case),
        road=RoadRunConfig(
            mode=mode,
            road=args.road,
            speed_kmh=args.speed_kmh,
            duration=args.duration,
            seed=args.seed,
            rate_hz=params.integration.control_rate_hz,
        ),
        recorder=recorder,
        rig=rig_cfg,
        foxglove=foxglove_from_arg(getattr(args, "foxglove", None)),
    )
    return with_rt_preset(cfg) if args.rt else cfg


def format_rig_summary(run: GraphRun) -> str:
    """The summary of a ``--rig`` run: the driver's, estimator's and controller's own counts."""
    d, e, c = (run.nodes[k].report for k in ("valve_driver", "estimator", "controller"))
    lines = [
        f"rig run: {d.get('writes')} valve writes, {d.get('samples')} samples; estimator: {e.get('updates')} "
        f"updates, {e.get('published')} estimates published, {e.get('withheld')} withheld, gated "
        f"{e.get('gated_samples')}, missing {e.get('missing_samples')}, healthy {e.get('healthy')}; controller: "
        f"{c.get('commands')} commands, {c.get('stale_skips')} stale skips; DDS domain {run.domain_id}",
        f"estimator: {e.get('reason')}",
    ]
    cpu = run.cpu_per_period_us()
    lines.append("CPU per period [us]: " + ", ".join(f"{k} {v:g}" for k, v in cpu.items()))
    if lost := run.unrecorded():
        lines.append("messages sent but not in the bag: " + ", ".join(f"{t} {n}" for t, n in lost.items()))
    return "\n".join(lines)


def format_summary(run: GraphRun) -> str:
    if run.plant is None:
        return format_rig_summary(run)
    s = run.plant
    lines = [
        f"{s.mode.value} run: {s.steps} steps ({s.sim_time_s} s simulated) in {s.wall_s} s wall, "
        f"{s.steps_per_s} steps/s; state-to-command latency p50 {s.latency_p50_ms} ms, "
        f"p99 {s.latency_p99_ms} ms, max {s.latency_max_ms} ms; deadline misses {s.deadline_misses} "
        f"({100 * s.deadline_miss_rate:.3f} %); commands accepted {s.commands_accepted}, "
        f"watchdog timeouts {s.watchdog_timeouts}; DDS domain {run.domain_id}"
    ]
    if s.mode is Mode.REALTIME:
        lines.append(
            f"periods without their command by the next tick: {s.periods_without_command} "
            f"({100 * s.period_without_command_rate:.3f} %)"
        )
    cpu = run.cpu_per_period_us()
    lines.append("CPU per period [us]: " + ", ".join(f"{k} {v:g}" for k, v in cpu.items()))
    if s.road_stale_steps:
        lines.append(
            f"WARNING: {s.road_stale_steps} steps ran on a stale road sample (no /sava/road within the "
            "plant's road_timeout): the road node fell behind or died; do not use this run's results"
        )
    if lost := run.unrecorded():
        lines.append("WARNING: messages sent but not in the bag: " + ", ".join(f"{t} {n}" for t, n in lost.items()))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from sava_ros.graph.runner import run_graph

    cfg = config_from_args(args)
    if args.bag is not None:
        new_output_dir(args.bag, flag="--bag")
    if cfg.foxglove is not None:
        from sava_ros.graph.runner import check_port_free

        check_port_free(cfg.foxglove.host, cfg.foxglove.port)  # before it tells anyone to connect
        where = (
            cfg.foxglove.url()
            if cfg.foxglove.port
            else f"{cfg.foxglove.url()} (a free port: see the sava_foxglove log)"
        )
        print(
            f"Foxglove live view: open {where} in the Foxglove app (Open connection -> Foxglove WebSocket), "
            "layout config/foxglove_layout.json",
            file=sys.stderr,
            flush=True,
        )
    from sava_ros.graph.domain import allocate_domain
    from sava_ros.graph.runner import NodesUp

    on_terminal_monitor = args.monitor and sys.stdout.isatty()  # the live table owns the terminal
    # wall time against what to expect: lockstep runs as fast as the graph allows; both start up first
    expect = "realtime run" if cfg.mode is Mode.REALTIME else "simulated, lockstep"
    status = WallClockStatus(
        desc="sava graph",
        postfix=f"(nodes starting, then {args.duration:g} s {expect})",
        enabled=False if (args.no_progress or on_terminal_monitor) else None,
    )
    quiet = args.quiet or on_terminal_monitor
    sink: Callable[[str], None] = (lambda line: None) if quiet else (lambda line: echo(line, status.bar))
    with allocate_domain() as lease:
        echo(watch_hint(lease.domain_id), status.bar)
        with Monitor(lease.domain_id) if args.monitor else contextlib.nullcontext() as monitor, status:
            if monitor is not None:  # the run waits for it to subscribe; it starts once the nodes are up
                cfg = dataclasses.replace(cfg, watchers=cfg.watchers + 1)
                sink = NodesUp(cfg, monitor.start, sink)
            result = run_graph(cfg, sink=sink, single_process=args.single_process, lease=lease)
    print(format_summary(result))
    if args.bag is not None:
        from sava_ros.bag import format_info, info

        print(format_info(info(args.bag)))
    problem = degraded(result)
    if problem:
        print(
            f"ERROR: {problem}: this run's results do not describe the controlled system "
            "(pass --allow-degraded to accept it)",
            file=sys.stderr,
        )
        return 0 if args.allow_degraded else EXIT_DEGRADED
    return 0


def watch_hint(domain_id: int) -> str:
    """The line ``sava graph`` starts with: where the run is and how to look at it while it runs."""
    return (
        f"graph in DDS domain {domain_id} (localhost only); watch it with `sava topic list --domain {domain_id}`, "
        f"`sava monitor --domain {domain_id}`"
    )


class Monitor:
    """``sava monitor --domain N`` as a child process: :meth:`start` it (once the graph's nodes are up,
    ``NodesUp``), and leaving the ``with`` block stops it with SIGINT."""

    def __init__(self, domain_id: int) -> None:
        self.domain_id = domain_id
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        argv = [sys.executable, "-m", "sava_ros.cli.main", "monitor", "--domain", str(self.domain_id)]
        self.proc = subprocess.Popen(argv)

    def __enter__(self) -> Monitor:
        return self

    def __exit__(self, *_exc: object) -> None:
        if self.proc is None:
            return
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=MONITOR_STOP_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


#: How long the monitor gets to end after the run [s].
MONITOR_STOP_S = 10.0
#: Exit code of a run that completed but whose control did not happen (``--allow-degraded`` turns it to 0).
EXIT_DEGRADED = 3


def degraded(run: GraphRun) -> str:
    """Why the run's control did not happen (empty when it did)."""
    from sava_ros.sim.loops import degraded_reason

    s = run.plant
    if s is None:  # a --rig run: the valve driver's guard has the figures
        return ""
    return degraded_reason(
        s.steps, s.commands_accepted, s.road_stale_steps, why_unaccepted=f" ({s.watchdog_timeouts} watchdog timeouts)"
    )
