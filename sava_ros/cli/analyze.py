"""``sava analyze``: the metrics, tables and figures of ``sava reproduce`` from recorded graph runs (bags)."""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from sava_ros.analysis.paper import Road
from sava_ros.control.case import parse_case
from sava_ros.control.registry import CONTROLLERS

if TYPE_CHECKING:
    from sava_ros.analysis.recorded import RecordedRun
    from sava_ros.models.params import PlantParams


def params_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--params",
        type=Path,
        default=None,
        metavar="YAML",
        help="plant parameters of the recorded run (default: the defaults of the model the state shows)",
    )


def load_run(path: Path, params_file: Path | None, command: str) -> RecordedRun:
    """Load a bag, printing its damage warnings as ``sava COMMAND: warning: ...`` lines on stderr."""
    from sava_ros.analysis.recorded import RecordedRunWarning, load_recorded_run
    from sava_ros.models.params import load_params

    params: PlantParams | None = load_params(params_file) if params_file is not None else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordedRunWarning)  # printed below in the CLI's format instead
        run = load_recorded_run(path, params)
    for text in run.warnings:
        print(f"sava {command}: warning: {path}: {text}", file=sys.stderr)  # texts are bounded by the loader
    return run


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "analyze",
        help="metrics, tables and figures of recorded graph runs (bags)",
        description="Analyse bags recorded from the node graph: per run the time responses, seat "
        "acceleration peak/RMS, stroke usage, ISO 2631 comfort and the latency and rate "
        "statistics; with one bag per case (1-4) of a model and road, the paper's "
        "comparison tables (percent of case 1). Writes report.md, results.json and "
        "the figures.",
    )
    p.add_argument("paths", nargs="+", type=Path, metavar="PATH", help="bag directories or .mcap files")
    p.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    p.add_argument(
        "--cases",
        nargs="+",
        default=None,
        metavar="CASE",
        help="the case of each bag (passive/seat/suspension/both or 1-4; default: read from the commands: "
        "a valve that never leaves the passive opening is not controlled)",
    )
    p.add_argument(
        "--road",
        choices=[r.value for r in Road],
        default=None,
        help="road of the runs (default: read from the recorded road velocity)",
    )
    p.add_argument(
        "--controller",
        default="lyapunov",
        choices=list(CONTROLLERS),
        help="controller the runs used, for the labels of the comparison (default lyapunov)",
    )
    params_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sava_ros.analysis.replay import analyze
    from sava_ros.analysis.replay_report import degraded_lines, write_outputs
    from sava_ros.analysis.report import prepare_out

    start = time.perf_counter()
    out = prepare_out(args.out)
    cases = None if args.cases is None else [parse_case(c) for c in args.cases]
    runs = [load_run(path, args.params, "analyze") for path in args.paths]
    result = analyze(runs, cases=cases, road=None if args.road is None else Road(args.road), controller=args.controller)
    for line in degraded_lines(result):
        print(f"sava analyze: {line}", file=sys.stderr)
    paths = write_outputs(result, out)
    tables = len(result.reproduction.tables) if result.reproduction is not None else 0
    for model, road, present in result.incomplete:
        print(
            f"sava analyze: no comparison table for {model.value} {road.value}: only case(s) "
            f"{', '.join(str(c.number) for c in present)} recorded",
            file=sys.stderr,
        )
    print(
        f"wrote {len(paths)} files into {out} ({len(runs)} run(s), {tables} comparison table(s)) in "
        f"{time.perf_counter() - start:.1f} s"
    )
    return 0
