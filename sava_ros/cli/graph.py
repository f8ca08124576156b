"""``sava graph``: run the ROS 2 node graph (road, controller, plant, recorder) and summarise the run;
``--rig sim`` puts the valve driver on the simulated rig and the estimator in the plant's place."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sava_ros.cli.options import field_type
from sava_ros.cli.simulate import add_run_arguments, params_from_args
from sava_ros.contract import Mode
from sava_ros.control.registry import make_controller
from sava_ros.errors import SavaError
from sava_ros.graph.runner import GraphConfig, GraphRun, RigConfig, run_graph, with_rt_preset
from sava_ros.hardware.options import SimOptions
from sava_ros.road import make_road
from sava_ros.runconfig import (
    ControllerRunConfig,
    DriverRunConfig,
    EstimatorRunConfig,
    PlantRunConfig,
    RecorderRunConfig,
    RoadRunConfig,
)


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
        choices=["sim"],
        default=None,
        help="sim: the valve driver on the simulated rig (sensor model 'rig': what a rig measures) "
        "instead of the plant, with sava-estimator completing its state for the controller "
        "(docs/estimation.md section 8)",
    )
    p.add_argument("--bag", type=Path, default=None, help="record every topic into this bag directory")
    p.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    p.add_argument("--single-process", action="store_true", help="run all nodes in one process (one runtime)")
    p.add_argument(
        "--rt",
        action="store_true",
        help="real-time hygiene: CPU affinity, SCHED_FIFO, mlockall, GC frozen "
        "(docs/ros_runtime.md; what the system refuses is reported and skipped)",
    )
    p.add_argument(
        "--command-timeout",
        type=field_type(PlantRunConfig, "command_timeout"),
        default=PlantRunConfig.command_timeout,
        help="plant watchdog [s] (default %(default)s)",
    )
    p.add_argument("--quiet", action="store_true", help="do not echo the nodes' logs")
    p.add_argument(
        "--allow-degraded",
        action="store_true",
        help=f"exit 0 even when control did not happen (fewer than {100 * CONTROLLED_FRACTION:g} %% of "
        "the steps under an accepted command, or steps on a stale road); default: exit 3",
    )
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace) -> GraphConfig:
    params = params_from_args(args)
    make_controller(args.controller, params, args.case)  # fail here, not in a node, on a bad name
    make_road(args.road, speed_kmh=args.speed_kmh, duration=args.duration, seed=args.seed)
    recorder = None
    if args.bag is not None:  # the runner records the run's description with it
        recorder = RecorderRunConfig(path=str(args.bag.resolve()), compression=args.compression)
    rig = getattr(args, "rig", None)
    mode = Mode(args.mode or (Mode.REALTIME.value if rig else Mode.LOCKSTEP.value))
    rig_cfg = None
    if rig == "sim":
        sim = SimOptions(
            road=args.road, speed_kmh=args.speed_kmh, duration=args.duration, seed=args.seed, sensor_model="rig"
        )
        rig_cfg = RigConfig(
            driver=DriverRunConfig(
                backend="sim",
                rate_hz=params.integration.control_rate_hz,
                command_timeout=args.command_timeout,
                duration=args.duration,
            ),
            sim=sim,
            estimator=EstimatorRunConfig(mode=mode, command_timeout=args.command_timeout),
        )
    cfg = GraphConfig(
        params=params,
        plant=PlantRunConfig(mode=mode, duration=args.duration, command_timeout=args.command_timeout),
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
    cfg = config_from_args(args)
    if args.bag is not None:
        try:
            args.bag.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise SavaError(f"cannot create the bag's directory {args.bag.parent}: {err.strerror}") from err
    sink = (lambda line: None) if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    result = run_graph(cfg, sink=sink, single_process=args.single_process)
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


#: A run in which fewer than this share of the steps had an accepted command did not test the controller.
CONTROLLED_FRACTION = 0.9
#: Exit code of a run that completed but whose control did not happen (``--allow-degraded`` turns it to 0).
EXIT_DEGRADED = 3


def degraded(run: GraphRun) -> str:
    """Why the run's control did not happen (empty when it did)."""
    s = run.plant
    if s is None:  # a --rig run: the valve driver's guard has the figures
        return ""
    if s.steps and s.commands_accepted < CONTROLLED_FRACTION * s.steps:
        return (
            f"only {s.commands_accepted} of {s.steps} steps had an accepted valve command "
            f"({s.watchdog_timeouts} watchdog timeouts)"
        )
    if s.road_stale_steps:
        return f"{s.road_stale_steps} steps ran on a stale road sample"
    return ""
