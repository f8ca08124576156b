"""``sava tune``: search the Lyapunov design weights and save them where the controller loads them."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sava_ros.cli.sweep import add_engine_arguments
from sava_ros.control.lyapunov import DEFAULT_GAINS_FILE
from sava_ros.errors import SavaError
from sava_ros.paths import output_file
from sava_ros.studies.engine import open_engine
from sava_ros.studies.tuning import TuneSettings, tune


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tune",
        help="tune the Lyapunov controller's weights (differential evolution)",
        description="Minimise seat acceleration on the swell and the white-noise road over the "
        "Lyapunov design weights, within the rattle space and the tyre-force margin.",
    )
    p.add_argument("--model", choices=["lumped", "iso", "both"], default="both")
    p.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_GAINS_FILE,
        help=f"YAML file to write (default: the packaged file the controller loads, {DEFAULT_GAINS_FILE})",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--maxiter", type=int, default=TuneSettings.maxiter, help="generations of the search")
    p.add_argument("--popsize", type=int, default=TuneSettings.popsize, help="population size per dimension")
    add_engine_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.maxiter < 1 or args.popsize < 2:
        raise SavaError("--maxiter must be >= 1 and --popsize >= 2")
    output_file(args.out)  # before the tuning: a read-only --out must not cost a whole run
    models = ("lumped", "iso") if args.model == "both" else (args.model,)
    settings = TuneSettings(seed=args.seed, maxiter=args.maxiter, popsize=args.popsize)
    t0 = time.perf_counter()
    with open_engine(workers=args.workers, scheduler=args.scheduler) as engine:
        gains = tune(models, settings, progress=lambda s: print(s, file=sys.stderr), workers=engine.map)
    if args.out.exists() and args.model != "both":
        from sava_ros.control.lyapunov import LyapunovGains

        old = LyapunovGains.load(args.out)
        gains = LyapunovGains(
            weights={**old.weights, **gains.weights}, provenance={**old.provenance, **gains.provenance}
        )
    gains.save(args.out)
    print(f"wrote {args.out} in {time.perf_counter() - t0:.0f} s")
    return 0
