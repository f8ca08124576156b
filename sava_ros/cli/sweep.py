"""``sava sweep``: a design study (grid, random or Latin hypercube) on a local or a real Dask cluster."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sava_ros.paths import output_dir


def add_engine_arguments(p: argparse.ArgumentParser) -> None:
    """--workers / --scheduler, shared by every command that runs on the study engine."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    g.add_argument("--scheduler", metavar="ADDRESS", default=None, help="run on a Dask cluster, e.g. tcp://host:8786")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a parameter sweep (grid, random or Latin hypercube) on a Dask cluster",
        description="Run every point of SPEC.yaml (docs/studies.md) and write results.parquet, results.csv, "
        "report.md and the plots into --out. Rows are saved as they finish; --resume continues a stopped sweep.",
    )
    p.add_argument("spec", type=Path, help="sweep spec (YAML), e.g. config/sweeps/sweep_example.yaml")
    p.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    add_engine_arguments(p)
    p.add_argument("--resume", action="store_true", help="skip the points already in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sava_ros.studies.engine import open_engine
    from sava_ros.studies.spec import load_spec
    from sava_ros.studies.sweep import run_sweep

    spec = load_spec(args.spec)  # every point is checked before a cluster starts
    output_dir(args.out)
    try:
        with open_engine(workers=args.workers, scheduler=args.scheduler) as engine:
            outcome = run_sweep(spec, args.out, engine, resume=args.resume, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"sava sweep: the finished points are in {args.out}; continue with --resume", file=sys.stderr)
        raise
    failed = int((outcome.frame["error"] != "").sum())
    print(
        f"wrote {len(outcome.frame)} rows into {args.out} ({outcome.ran} simulated now in {outcome.tasks} tasks, "
        f"{failed} failed) in {outcome.elapsed:.1f} s"
    )
    return 0
