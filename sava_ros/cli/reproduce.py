"""``sava reproduce``: the paper's Tables 2-9 and Figs. 5-15, plus comfort and controller comparisons."""

from __future__ import annotations

import argparse
from pathlib import Path

from sava_ros.cli.sweep import add_engine_arguments
from sava_ros.paths import output_dir


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="reproduce the paper's experiments into a report directory",
        description="Run the paper's experiment grid (TEST 1 and TEST 2, swell and white-noise "
        "roads, cases 1-4), the controller comparison and the sensitivity runs; "
        "write report.md, results.json and the figures.",
    )
    p.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    p.add_argument("--seed", type=int, default=0, help="seed of the white-noise road (default 0)")
    p.add_argument("--quick", action="store_true", help="20 s white-noise runs instead of 120 s (noisier |H|)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_engine_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    output_dir(args.out)
    from sava_ros.analysis.experiments import ExperimentConfig
    from sava_ros.analysis.pipeline import reproduce
    from sava_ros.studies.engine import open_engine

    config = ExperimentConfig.quick(seed=args.seed) if args.quick else ExperimentConfig(seed=args.seed)
    # The sensitivity variants run on the study engine; the results are the same as in one process.
    with open_engine(workers=args.workers, scheduler=args.scheduler) as engine:
        outcome = reproduce(args.out, config, progress=not args.no_progress, map_=engine.map)
    print(f"wrote {len(outcome.paths)} files into {args.out} ({outcome.n_runs} simulations) in {outcome.elapsed:.1f} s")
    return 0
