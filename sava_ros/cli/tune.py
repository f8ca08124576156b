"""``sava tune``: search the Lyapunov design weights and write them to a gains file.

The result goes to ``./lyapunov_gains.yaml`` by default, never silently over the file the package ships (an
installed package is no place for a user's output, and a tune is minutes of work that a second one would
erase): an existing ``--out`` is refused before the search starts unless ``--force`` is given. The command
ends by saying which options read the file and how to make it the packaged default.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sava_ros.cli.sweep import add_engine_arguments
from sava_ros.errors import SavaError
from sava_ros.paths import output_file
from sava_ros.progress import Bar, progress_bar
from sava_ros.studies.settings import TuneSettings

#: Where ``sava tune`` writes without ``--out``: the working directory, beside the user's other results.
DEFAULT_OUT = Path("lyapunov_gains.yaml")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tune",
        help="tune the Lyapunov controller's weights (differential evolution)",
        description="Minimise seat acceleration on the swell and the white-noise road over the "
        "Lyapunov design weights, within the rattle space and the tyre-force margin. Writes a gains file "
        "(default ./lyapunov_gains.yaml) and prints how to use it.",
    )
    p.add_argument("--model", choices=["lumped", "iso", "both"], default="both")
    p.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        help=f"YAML file to write (default {DEFAULT_OUT}, in the working directory)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an existing --out (with --model lumped or iso: update that model's weights, keep the "
        "other's); without it an existing file is refused before the search starts",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--maxiter", type=int, default=TuneSettings.maxiter, help="generations of the search (default %(default)s)"
    )
    p.add_argument(
        "--popsize",
        type=int,
        default=TuneSettings.popsize,
        help="population size per dimension (default %(default)s)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar (shown only on a terminal)")
    add_engine_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sava_ros.control.lyapunov import DEFAULT_GAINS_FILE, LyapunovGains
    from sava_ros.studies.engine import open_engine
    from sava_ros.studies.tuning import tune

    out: Path = args.out
    if args.maxiter < 1 or args.popsize < 2:
        raise SavaError("--maxiter must be >= 1 and --popsize >= 2")
    if not out.parent.is_dir():
        raise SavaError(f"directory {out.parent} does not exist; create it or choose another --out")
    if out.is_dir():
        raise SavaError(f"--out {out} is a directory; give a file name, e.g. {out / DEFAULT_OUT}")
    if out.exists() and not args.force:
        raise SavaError(f"{out} exists; pass --force to replace it, or choose another --out")
    output_file(out)  # writable: before the tuning, a read-only --out must not cost a whole run
    models = ("lumped", "iso") if args.model == "both" else (args.model,)
    settings = TuneSettings(seed=args.seed, maxiter=args.maxiter, popsize=args.popsize)
    bars: dict[str, Bar] = {}  # one per model: its generations out of --maxiter
    enabled = False if args.no_progress else None

    def generation(model: str, best: float) -> None:
        if model not in bars:
            bars[model] = progress_bar(args.maxiter, desc=f"sava tune {model}", unit="generation", enabled=enabled)
        bars[model].update(1)
        bars[model].set_postfix_str(f"best J {best:.4f}")

    def finished(line: str) -> None:  # a model is done: its bar goes, its result line stays
        for done in bars.values():
            done.close()
        print(line, file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    try:
        with open_engine(workers=args.workers, scheduler=args.scheduler) as engine:
            gains = tune(models, settings, progress=finished, on_generation=generation, workers=engine.map)
    finally:
        for done in bars.values():
            done.close()
    if out.exists() and args.model != "both":
        old = LyapunovGains.load(out)
        gains = LyapunovGains(
            weights={**old.weights, **gains.weights}, provenance={**old.provenance, **gains.provenance}
        )
    gains.save(out)
    print(f"wrote {out} in {time.perf_counter() - t0:.0f} s")
    print(usage_hint(out, DEFAULT_GAINS_FILE), file=sys.stderr)
    return 0


def usage_hint(out: Path, packaged: Path) -> str:
    """How to use a gains file: which options read it, and how to make it the default of every command."""
    path = out.resolve()
    if path == packaged.resolve():
        return f"{path} is the packaged gains file: every command now uses these weights"
    return "\n".join(
        [
            "use it:",
            f"  sava-controller --ros-args -p gains_file:={path}   (a controller node; in a params file: gains_file)",
            f"  sava bag verify-controller BAG --gains {path}",
            "make it the default of every command (sava simulate, graph, reproduce, the nodes):",
            f"  cp {path} {packaged}",
        ]
    )
