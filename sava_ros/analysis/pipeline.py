"""``sava reproduce`` as a function: plan the runs, simulate them, summarise, write the report.

The CLI and the benchmark call :func:`reproduce`; everything it does is in the pure analysis modules.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from sava_ros.analysis.estimation import ESTIMATOR_TABLES, estimator_rows, write_estimator
from sava_ros.analysis.experiments import ExperimentConfig, RunKey, plan, run_experiments
from sava_ros.analysis.report import prepare_out, write_outputs
from sava_ros.analysis.reproduction import Reproduction, summarise
from sava_ros.analysis.sensitivity import VARIANTS, MapLike, count_runs, run_sensitivity
from sava_ros.progress import progress_bar


@dataclass(frozen=True)
class Outcome:
    reproduction: Reproduction
    paths: list[Path]
    n_runs: int
    """Simulations run (grid and sensitivity)."""
    elapsed: float
    """Wall-clock time [s] of the whole reproduction."""


def reproduce(
    out: Path,
    config: ExperimentConfig,
    *,
    progress: bool = False,
    sensitivity: bool = True,
    estimator: bool = True,
    map_: MapLike = map,
) -> Outcome:
    """Run the grid (and the sensitivity variants) and write report.md, results.json and the figures;
    with ``estimator``, also estimator.md/.json: Tables 2 and 4 with the Kalman filter in the loop.

    ``map_`` runs the sensitivity variants (the CLI passes the study engine's map); any map gives the same
    results.json, byte for byte."""
    start = time.perf_counter()
    out = prepare_out(out)
    keys = plan(config.controllers)
    variants = VARIANTS if sensitivity else ()
    n_est = len(ESTIMATOR_TABLES) if estimator else 0
    total = len(keys) + count_runs(variants) + n_est
    bar = progress_bar(total, desc="reproduce", unit="run", enabled=None if progress else False)

    def tick(_key: RunKey) -> None:
        bar.update(1)

    try:
        res = run_experiments(config, keys, on_run=tick)
        sens = run_sensitivity(config, variants, on_run=tick, map_=map_)
    finally:
        bar.close()
    rep = summarise(res, sens)
    paths = write_outputs(rep, out)
    if estimator:
        paths += write_estimator(estimator_rows(config, results=res), out)
    return Outcome(rep, paths, total, time.perf_counter() - start)
