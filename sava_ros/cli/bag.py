"""``sava bag``: inspect, export and repair recorded bags (pure Python, no ROS needed).

``play`` and ``verify-controller`` need rclpy; when they come they are added in :func:`register`
below the marked line, importing their rclpy code lazily inside their handlers so that ``info``,
``export`` and ``repair`` keep working without ROS.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sava_ros.bag import export_csv, format_info, info, repair


def _info(args: argparse.Namespace) -> int:
    result = info(args.path)
    print(format_info(result), end="")
    error = result.error()
    if error is not None:
        raise error
    return 0


def _export(args: argparse.Namespace) -> int:
    for path in export_csv(args.path, args.csv):
        print(path)
    return 0


def _repair(args: argparse.Namespace) -> int:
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


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bag", help="inspect, export and repair rosbag2 (MCAP) bags")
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

    # --- commands that need rclpy (`play`, `verify-controller`) go here ---
