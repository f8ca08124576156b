"""``sava sweep``: run every point of a :class:`SweepSpec` on the engine and keep one row per point.

A point is simulated with its controller and, for the reductions, with both valves passive at the same
plant, road and speed (case 1 of the paper at that point). Its row holds its inputs and the metrics of
:mod:`sava_ros.analysis.metrics` over the whole run. Rows are appended to ``DIR/rows.jsonl`` as their
task finishes (flushed and synced), so a stopped or killed sweep resumes with ``--resume`` and loses at
most the batches that were running. A row depends on its point alone (not on the worker, the batch or
the order), so the results are identical whatever the number of workers.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sava_ros.analysis.metrics import (
    comfort,
    reduction,
    stroke_offset,
    switching_rate,
    time_metric,
    tyre_force_rms,
)
from sava_ros.analysis.report import prepare_out
from sava_ros.analysis.reproduction import SEAT_COLUMN, second_half
from sava_ros.analysis.spectra import PeakRms, percent_reduction
from sava_ros.control.base import Case, parse_case
from sava_ros.control.registry import make_controller
from sava_ros.errors import SavaError, StudyError
from sava_ros.models.layout import ModelKind
from sava_ros.progress import progress_bar
from sava_ros.road import make_road
from sava_ros.sim.result import SimResult
from sava_ros.sim.simulate import simulate
from sava_ros.studies.engine import Engine
from sava_ros.studies.spec import RUN_AXES, RunPoint, SweepSpec

if TYPE_CHECKING:
    import pandas as pd

ROWS = "rows.jsonl"
MANIFEST = "sweep.json"
#: Metric columns of a row and their units (docs/studies.md explains each).
METRICS: dict[str, str] = {
    "seat_peak": "m/s^2",
    "seat_rms": "m/s^2",
    "wk_rms": "m/s^2",
    "vdv": "m/s^1.75",
    "tyre_rms": "N",
    "stroke_usage_seat": "-",
    "stroke_usage_suspension": "-",
    "switching_seat": "1/s",
    "switching_suspension": "1/s",
    "offset_seat": "m",
    "offset_suspension": "m",
    "seat_peak_reduction": "%",
    "seat_rms_reduction": "%",
    "wk_rms_reduction": "%",
    "vdv_reduction": "%",
    "tyre_rms_change": "%",
}
#: Tasks per worker the automatic batch size aims at: enough to balance the load and to lose little on
#: a stop, few enough that the scheduler's cost per task (~ms) stays small against a batch.
TASKS_PER_WORKER = 4
#: Largest automatic batch, in simulated seconds (two runs per point): keeps a task under ~10 s.
MAX_BATCH_SIM_S = 4000.0


def _simulate(pt: RunPoint) -> SimResult:
    params = pt.plant()
    road = make_road(pt.road, speed_kmh=pt.speed_kmh, duration=pt.duration, seed=pt.seed)
    controller = make_controller(pt.controller, params, parse_case(pt.case))
    return simulate(params, road, controller, duration=pt.duration)


def point_metrics(run: SimResult, passive: SimResult) -> dict[str, float]:
    """The metrics of one run over its whole record, and its changes against the passive run."""
    column = SEAT_COLUMN[ModelKind(run.params.model)]
    seat, seat0 = time_metric(run, column), time_metric(passive, column)
    wk, wk0 = comfort(run, column), comfort(passive, column)
    tyre, tyre0 = tyre_force_rms(run), tyre_force_rms(passive)
    usage = run.stroke_usage()
    switching = switching_rate(run)
    offset = stroke_offset(run, second_half(run))
    peak_red, rms_red = reduction(seat, seat0)
    wk_red, vdv_red = reduction(PeakRms(wk.wk_rms, wk.vdv), PeakRms(wk0.wk_rms, wk0.vdv))
    values = (
        seat.peak,
        seat.rms,
        wk.wk_rms,
        wk.vdv,
        tyre,
        *usage,
        *switching,
        *offset.stroke,
        peak_red,
        rms_red,
        wk_red,
        vdv_red,
        -percent_reduction(tyre, tyre0),
    )
    return {name: float(v) for name, v in zip(METRICS, values, strict=True)}


def run_point(pt: RunPoint, passive_runs: dict[RunPoint, SimResult] | None = None) -> dict[str, Any]:
    """The row of one point; a run that fails (e.g. a non-finite state) gives NaN metrics and its error.

    ``passive_runs`` caches the passive runs of a batch: points that differ only in the controller or the
    case share one (the cache changes no number, only the work)."""
    row: dict[str, Any] = {"point": pt.index, **{k: getattr(pt, k) for k in (*RUN_AXES, "duration")}}
    row.update(pt.inputs)
    try:
        key = pt.passive()
        cache = {} if passive_runs is None else passive_runs
        if key not in cache:
            cache[key] = _simulate(key)
        # case 1 holds both valves passive whatever the controller: it is the passive run itself
        run = cache[key] if parse_case(pt.case) is Case.PASSIVE else _simulate(pt)
        row.update(point_metrics(run, cache[key]))
        row["error"] = ""
    except SavaError as err:
        row.update(dict.fromkeys(METRICS, math.nan))
        row["error"] = f"{type(err).__name__}: {err}"
    return row


def run_batch(points: Sequence[RunPoint]) -> list[dict[str, Any]]:
    """One task: the rows of several points (short points are batched to keep the per-task cost small)."""
    cache: dict[RunPoint, SimResult] = {}
    return [run_point(pt, cache) for pt in points]


def batch_size(n_points: int, n_workers: int, duration: float, requested: int = 0) -> int:
    if requested:
        return requested
    balanced = math.ceil(n_points / (TASKS_PER_WORKER * n_workers))
    return max(1, min(balanced, int(MAX_BATCH_SIM_S / (2.0 * duration))))


def read_rows(path: Path) -> dict[int, dict[str, Any]]:
    """Rows already written, by point; a line cut short by a kill is dropped (its point runs again)."""
    if not path.exists():
        return {}
    rows: dict[int, dict[str, Any]] = {}
    good: list[str] = []
    lines = path.read_text(encoding="utf-8").splitlines()
    for line in lines:
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        rows[int(row["point"])] = row
        good.append(line)
    if len(good) != len(lines):
        path.write_text("".join(f"{line}\n" for line in good), encoding="utf-8")
    return rows


def _check_manifest(out: Path, spec: SweepSpec, resume: bool) -> None:
    manifest = out / MANIFEST
    if not resume:
        if (out / ROWS).exists() and (out / ROWS).stat().st_size > 0:
            raise StudyError(
                f"{out} already holds sweep results; pass --resume to continue them or choose another --out"
            )
        manifest.write_text(json.dumps({"digest": spec.digest(), "spec": spec.to_dict()}, indent=1, default=str) + "\n")
        (out / ROWS).write_text("")
        return
    try:
        digest = json.loads(manifest.read_text())["digest"]
    except (OSError, ValueError, KeyError):
        raise StudyError(f"{out} holds no sweep to resume (no readable {MANIFEST}); run without --resume") from None
    if digest != spec.digest():
        raise StudyError(f"{out} holds a sweep of another spec; run this spec into another --out (or without --resume)")


def rows_frame(rows: Sequence[dict[str, Any]]) -> pd.DataFrame:
    """The results table, one row per point in point order."""
    import pandas as pd

    frame = pd.DataFrame(sorted(rows, key=lambda r: r["point"]))
    return frame.reset_index(drop=True)


@dataclass(frozen=True)
class SweepOutcome:
    frame: pd.DataFrame
    ran: int
    """Points simulated by this call (the others were read back from an earlier, stopped run)."""
    tasks: int
    paths: list[Path]
    elapsed: float


def run_sweep(
    spec: SweepSpec,
    out: Path,
    engine: Engine,
    *,
    resume: bool = False,
    progress: bool = False,
    on_rows: Callable[[list[dict[str, Any]]], None] | None = None,
    report: bool = True,
) -> SweepOutcome:
    """Run the points not yet in ``out`` and write results.parquet, results.csv, report.md and the plots.

    ``on_rows`` is called with each finished batch after it is on disk (tests stop a sweep from it)."""
    start = time.perf_counter()
    out = prepare_out(out)
    _check_manifest(out, spec, resume)
    rows_path = out / ROWS
    done = read_rows(rows_path)
    todo = [pt for pt in spec.points() if pt.index not in done]
    size = batch_size(len(todo), engine.n_workers, spec.base.duration, spec.batch)
    batches = [todo[i : i + size] for i in range(0, len(todo), size)]
    # a bar on a terminal, nothing in a log file or a CI job
    bar = progress_bar(len(todo), desc="sweep", unit="point", enabled=None if progress else False)
    try:
        with rows_path.open("a", encoding="utf-8") as f:
            for batch_rows in engine.as_completed(run_batch, batches):
                f.write("".join(json.dumps(r) + "\n" for r in batch_rows))
                f.flush()
                os.fsync(f.fileno())
                done.update((r["point"], r) for r in batch_rows)
                bar.update(len(batch_rows))
                if on_rows is not None:
                    on_rows(batch_rows)
    except OSError as err:
        raise StudyError(f"cannot write the sweep rows into {out}: {err.strerror or err}") from err
    finally:
        bar.close()
    frame = rows_frame(list(done.values()))
    paths = write_results(frame, out)
    if report:
        from sava_ros.studies.report import write_report

        paths += write_report(spec, frame, out)
    return SweepOutcome(frame, len(todo), len(batches), paths, time.perf_counter() - start)


def write_results(frame: pd.DataFrame, out: Path) -> list[Path]:
    parquet, csv = out / "results.parquet", out / "results.csv"
    try:
        frame.to_parquet(parquet, index=False)
        frame.to_csv(csv, index=False)
    except OSError as err:
        raise StudyError(f"cannot write the results into {out}: {err.strerror or err}") from err
    return [parquet, csv]
