"""``sava bag``: inspect, export, repair, play recorded bags and verify a controller against one.

``info``, ``export``, ``repair`` and ``verify-controller`` (in-process) are pure Python; ``play`` and
``verify-controller --ros`` need rclpy, imported inside their handlers so the rest works without ROS.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from sava_ros.cli.analyze import load_run, params_option
from sava_ros.cli.options import field_type
from sava_ros.control.registry import CONTROLLERS
from sava_ros.files import one_line
from sava_ros.progress import echo, progress_bar

if TYPE_CHECKING:
    from sava_ros.bag import BagMessage

#: Exit code of verify-controller when a command differs (2 is a user error, as everywhere in the CLI).
EXIT_MISMATCH = 1


def _info(args: argparse.Namespace) -> int:
    from sava_ros.bag import format_info, info

    result = info(args.path)
    print(format_info(result), end="")
    error = result.error()
    if error is not None:
        raise error
    return 0


def _export(args: argparse.Namespace) -> int:
    from sava_ros.bag import export_csv

    for path in export_csv(args.path, args.csv):
        print(path)
    return 0


def _repair(args: argparse.Namespace) -> int:
    from sava_ros.bag import repair

    report = repair(args.path, keep_original=not args.no_backup)
    for f in report.files:
        state = "rewritten" if f.rewritten else "sound, kept"
        print(f"{f.name}: {f.message_count} messages, {state}")
        for problem in f.problems:
            print(f"  was: {problem}")
    if report.metadata_written:
        print(f"{report.path / 'metadata.yaml'}: rebuilt")
    if not report.changed:
        print(f"{report.path}: nothing to repair")
    return 0


def _play(args: argparse.Namespace) -> int:
    from sava_ros.nodes.player import play_bag
    from sava_ros.runconfig import PlayOptions

    options = PlayOptions(
        rate=args.rate,
        loop=args.loop,
        topics=tuple(args.topics or ()),
        start_offset=args.start_offset,
        clock_hz=args.clock or 0.0,
        wait_for_subscribers=args.wait_for_subscribers,
        wait_timeout=args.wait_timeout,
    )
    bar = progress_bar(None, desc="sava bag play", unit="msg", enabled=False if args.no_progress else None)
    first_ns: list[int] = []  # log time of the first message played: bag time 0 of the count

    def played(message: BagMessage) -> None:
        if not first_ns:
            first_ns.append(message.log_time_ns)
        bar.update(1)
        bar.set_postfix_str(f"bag time {(message.log_time_ns - first_ns[0]) / 1e9:.1f} s", refresh=False)

    try:
        report = play_bag(args.path, options, announce=lambda line: echo(line, bar, file=sys.stdout), on_message=played)
    finally:
        bar.close()
    for topic, why in report.skipped_topics.items():
        print(f"sava bag play: not playing {one_line(topic)}: {one_line(why)}", file=sys.stderr)
    counts = ", ".join(f"{t}={n}" for t, n in sorted(report.published.items())) or "nothing"
    clock = f", /clock ticks={report.clock_ticks}" if options.clock_hz else ""
    ended = "stopped by Ctrl-C" if report.interrupted else f"{report.passes} pass(es)"
    print(
        f"played {report.total} messages ({counts}{clock}); {ended}; largest lag behind schedule "
        f"{1e3 * report.max_lag_s:.1f} ms"
    )
    if report.problem:
        print(f"sava bag play: warning: {report.problem}", file=sys.stderr)
    return 0


def _verify(args: argparse.Namespace) -> int:
    from sava_ros.analysis.verify import compare_commands, describe, matching_controllers, verify_controller
    from sava_ros.control.case import parse_case

    run = load_run(args.path, args.params, "bag verify-controller")
    if run.timing.mode != "lockstep":
        print(
            f"sava bag verify-controller: warning: {args.path} is a realtime recording; a command there "
            "answers the newest state, which only a memoryless controller reproduces",
            file=sys.stderr,
        )
    case = run.case if args.case is None else parse_case(args.case)
    options = {}
    if args.gains is not None:
        from sava_ros.control.lyapunov import LyapunovGains

        options["gains"] = LyapunovGains.load(args.gains)
    if args.ros:
        from sava_ros.nodes.player import controller_commands

        got = controller_commands(
            args.path,
            run.result.params,
            controller=args.controller,
            case=case.value,
            gains_file=str(args.gains.resolve()) if args.gains else "",
            timeout=args.timeout,
        )
        result = compare_commands(run, got, controller=args.controller, case=case)
    else:
        result = verify_controller(run, args.controller, case, **options)
    print(describe(result, args.path) + (" (real controller node)" if args.ros else ""))
    if result.ok:
        return 0
    others = matching_controllers(run, case, exclude=args.controller)
    if others:
        print(f"  the recorded commands are those of: {', '.join(others)} (case {case.value})")
    return EXIT_MISMATCH


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bag", help="inspect, export, repair and play rosbag2 (MCAP) bags; verify a controller")
    bag_sub = p.add_subparsers(dest="bag_command", metavar="BAG_COMMAND", required=True)

    pi = bag_sub.add_parser("info", help="print what a bag holds, like `ros2 bag info`")
    pi.add_argument("path", type=Path, help="bag directory, its metadata.yaml, or an .mcap file")
    pi.set_defaults(func=_info)

    pe = bag_sub.add_parser("export", help="write one CSV per topic with named columns")
    pe.add_argument("path", type=Path, help="bag directory or .mcap file")
    pe.add_argument("--csv", type=Path, required=True, metavar="DIR", help="output directory for the CSVs")
    pe.set_defaults(func=_export)

    pr = bag_sub.add_parser("repair", help="rebuild index, summary and metadata.yaml of an unfinished bag")
    pr.add_argument("path", type=Path, help="bag directory or .mcap file")
    pr.add_argument("--no-backup", action="store_true", help="do not keep damaged originals as *.mcap.orig")
    pr.set_defaults(func=_repair)

    pp = bag_sub.add_parser(
        "play",
        help="republish a bag's messages with their recorded timing (raw CDR)",
        description="Publish every message of the bag at its recorded log-time offset, with "
        "the recorded QoS, like `ros2 bag play`. Ctrl-C stops.",
    )
    pp.add_argument("path", type=Path, help="bag directory or .mcap file")
    pp.add_argument(
        "--rate",
        type=field_type("sava_ros.runconfig:PlayOptions", "rate"),
        default=1.0,
        help="playback speed factor (default 1)",
    )
    pp.add_argument("--loop", action="store_true", help="play again from the start at the end")
    pp.add_argument("--topics", nargs="+", metavar="T", help="play only these topics")
    pp.add_argument(
        "--start-offset",
        type=field_type("sava_ros.runconfig:PlayOptions", "start_offset"),
        default=0.0,
        metavar="S",
        help="start this many seconds into the bag (default 0)",
    )
    pp.add_argument(
        "--clock",
        type=field_type("sava_ros.runconfig:PlayOptions", "clock_hz"),
        nargs="?",
        const=100.0,
        default=None,
        metavar="HZ",
        help="publish /clock from bag time at HZ (default 100 Hz); the recorded /clock is not played",
    )
    pp.add_argument(
        "--wait-for-subscribers",
        type=field_type("sava_ros.runconfig:PlayOptions", "wait_for_subscribers"),
        default=0,
        metavar="N",
        help="wait until every played topic has N subscribers before starting (default: do not wait)",
    )
    pp.add_argument(
        "--wait-timeout",
        type=field_type("sava_ros.runconfig:PlayOptions", "wait_timeout"),
        default=10.0,
        metavar="S",
        help="give up waiting for subscribers after S seconds (default 10)",
    )
    pp.add_argument(
        "--no-progress",
        action="store_true",
        help="no live count of the messages played (shown only when stderr is a terminal)",
    )
    pp.set_defaults(func=_play)

    pv = bag_sub.add_parser(
        "verify-controller",
        help="replay a lockstep bag's states into a fresh controller and "
        "compare its commands with the recorded ones bit for bit",
        description="Exit 0 when every recorded command is reproduced, 1 on a mismatch "
        "(the first is reported), 2 on a user error.",
    )
    pv.add_argument("path", type=Path, help="bag directory or .mcap file of a lockstep graph run")
    pv.add_argument("--controller", default="lyapunov", help=f"controller: {', '.join(CONTROLLERS)} (default lyapunov)")
    pv.add_argument(
        "--case", default=None, help="passive, seat, suspension, both or 1-4 (default: read from the recorded commands)"
    )
    pv.add_argument("--gains", type=Path, default=None, help="Lyapunov gains YAML the run used (default: packaged)")
    params_option(pv)
    pv.add_argument(
        "--ros",
        action="store_true",
        help="start the real controller node in a private DDS domain and play the recorded states to it",
    )
    pv.add_argument(
        "--timeout",
        type=field_type("sava_ros.runconfig:PlayOptions", "wait_timeout"),
        default=30.0,
        help="--ros: seconds to wait for the node (default 30)",
    )
    pv.set_defaults(func=_verify)
