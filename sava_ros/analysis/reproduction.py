"""Everything ``sava reproduce`` reports, computed from the experiment results: the result object that
the table, figure and report writers take.

* Tables 2-9 (:mod:`sava_ros.analysis.paper`), with the paper's values beside ours;
* the transfer functions and the road-velocity PSD behind Figs. 7-10, 14, 15;
* ISO 2631-1 comfort (Wk RMS and VDV) of the seat (TEST 1: a_a; TEST 2: a_h and a_b) per case and road;
* the controller comparison on cases 2-4;
* rattle-space and command-limit checks of every run, and the static stroke offset of each SAVA;
* for each table cell more than :data:`DIFFERENCE_POINTS` from the paper, its spread over the
  sensitivity variants, which backs the explanation in the report.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sava_ros.analysis.experiments import (
    CONTROLLED_CASES,
    PAPER_CONTROLLER,
    ExperimentConfig,
    ExperimentResults,
    RunKey,
)
from sava_ros.analysis.metrics import (
    Comfort,
    FloatArray,
    Offset,
    TableResult,
    Transfer,
    comfort,
    command_excess,
    compute_table,
    reduction,
    stroke_offset,
    switching_rate,
    time_metric,
    transfer,
    tyre_force_rms,
    velocity_psd,
)
from sava_ros.analysis.paper import TABLES, Kind, Road
from sava_ros.analysis.sensitivity import SEED_VARIANT, SensitivityResult
from sava_ros.analysis.spectra import PeakRms, percent_reduction
from sava_ros.control.base import Case, parse_case
from sava_ros.models.layout import ModelKind
from sava_ros.sim.result import SimResult

#: A table cell differing from the paper by more than this many percentage points gets an explanation.
DIFFERENCE_POINTS = 10.0
#: Seat accelerations of each model: the comfort table and the controller comparison.
COMFORT_COLUMNS: dict[ModelKind, tuple[str, ...]] = {ModelKind.LUMPED: ("a_a",), ModelKind.ISO: ("a_h", "a_b")}
#: The paper's seat acceleration (TEST 1 occupant, TEST 2 upper body, as SimResult.seat_acceleration).
SEAT_COLUMN: dict[ModelKind, str] = {ModelKind.LUMPED: "a_a", ModelKind.ISO: "a_h"}
#: Extra transfer function of Fig. 10 (tyre-force variation per road velocity).
TYRE_FORCE = "F_tire"


@dataclass(frozen=True)
class ComfortRow:
    model: ModelKind
    road: Road
    column: str
    case: Case
    comfort: Comfort
    reduction: tuple[float, float]
    """(Wk RMS, VDV) reduction against case 1 [%]."""


@dataclass(frozen=True)
class ControllerRow:
    model: ModelKind
    road: Road
    controller: str
    case: Case
    seat_reduction: tuple[float, float]
    """(peak, RMS) reduction of the seat acceleration (time signal) against case 1 [%]."""
    comfort: Comfort
    tyre_change: float
    """Change of the tyre-force RMS against case 1 [%] (positive = more variation, worse handling)."""
    stroke_usage: tuple[float, float]
    """Peak |stroke| / half stroke of (seat, suspension) SAVA; > 1 exceeds the rattle space."""
    switching: tuple[float, float]
    """Valve switches per second (seat, suspension)."""
    offset: Offset
    """Mean stroke and SAVA force of both SAVAs over the second half of the run."""


@dataclass(frozen=True)
class Difference:
    """One of our table cells more than DIFFERENCE_POINTS from the paper, with its sensitivity spread."""

    table: int
    case: int
    column: str
    """'peak' or 'rms'."""
    ours: float
    paper: float
    spread: tuple[float, float]
    """(min, max) of the cell over the nominal run and every feasible parameter variant [%]."""
    closest: tuple[str, float]
    """The run (variant name, or 'nominal') whose value is nearest the paper's, and that value."""
    switching: tuple[float, float]
    """Switching rates [1/s] (seat, suspension valve) of the nominal run of this cell."""
    seed_delta: float | None
    """The cell with the next white-noise seed minus ours [points]; None for the swell tables."""
    offset: Offset
    """Static offset of the nominal run of this cell (second half of the run)."""

    @property
    def within_spread(self) -> bool:
        return self.spread[0] <= self.paper <= self.spread[1]


@dataclass(frozen=True)
class Reproduction:
    config: ExperimentConfig
    tables: dict[int, TableResult]
    transfers: dict[tuple[ModelKind, str], dict[Case, Transfer]]
    """(model, output column) -> case -> H1 from road velocity (paper's controller)."""
    road_psd: tuple[FloatArray, FloatArray]
    """(f [Hz], PSD [(m/s)^2/Hz]) of the white-noise road velocity (Fig. 7)."""
    swell_runs: dict[ModelKind, dict[Case, SimResult]]
    comfort: tuple[ComfortRow, ...]
    controllers: tuple[ControllerRow, ...]
    rattle: tuple[tuple[RunKey, tuple[float, float]], ...]
    """Runs whose stroke usage exceeds 1 for either SAVA."""
    max_command_excess: float
    """Largest valve command outside [A_vmin, A_vmax] over the grid, relative to A_vmax (0 = never)."""
    sensitivity: tuple[SensitivityResult, ...]
    differences: tuple[Difference, ...]


def second_half(result: SimResult) -> tuple[float, float]:
    """Window [s] of the second half of a run: the swell has passed and decayed, a random run is settled."""
    span = float(result.t[-1] - result.t[0])
    return (0.5 * span, span)


def _window(config: ExperimentConfig, road: Road) -> tuple[float, float] | None:
    return config.metrics.window if road is Road.SWELL else None


def comfort_rows(res: ExperimentResults) -> tuple[ComfortRow, ...]:
    rows = []
    for model in res.models:
        for road in res.roads:
            runs = res.cases(model, road)
            for column in COMFORT_COLUMNS[model]:
                values = {c: comfort(runs[c], column, _window(res.config, road)) for c in Case}
                base = values[Case.PASSIVE]
                for c in Case:
                    red = reduction(PeakRms(values[c].wk_rms, values[c].vdv), PeakRms(base.wk_rms, base.vdv))
                    rows.append(ComfortRow(model, road, column, c, values[c], red))
    return tuple(rows)


def controller_rows(res: ExperimentResults) -> tuple[ControllerRow, ...]:
    rows = []
    for model in res.models:
        column = SEAT_COLUMN[model]
        for road in res.roads:
            window = _window(res.config, road)
            base = res.get(model, road, PAPER_CONTROLLER, Case.PASSIVE)
            base_seat = time_metric(base, column, window)
            base_tyre = tyre_force_rms(base, window)
            for name in res.controllers:
                for case in CONTROLLED_CASES:
                    r = res.get(model, road, name, case)
                    rows.append(
                        ControllerRow(
                            model,
                            road,
                            name,
                            case,
                            seat_reduction=reduction(time_metric(r, column, window), base_seat),
                            comfort=comfort(r, column, window),
                            tyre_change=-percent_reduction(tyre_force_rms(r, window), base_tyre),
                            stroke_usage=r.stroke_usage(),
                            switching=switching_rate(r),
                            offset=stroke_offset(r, second_half(r)),
                        )
                    )
    return tuple(rows)


def differences(
    tables: dict[int, TableResult], sensitivity: Sequence[SensitivityResult], res: ExperimentResults
) -> tuple[Difference, ...]:
    """Every cell more than DIFFERENCE_POINTS from the paper, with its spread over the variants."""
    out = []
    for number, table in tables.items():
        spec = table.spec
        for case_number, paper in spec.paper.items():
            ours = table.reductions()[case_number]
            for j, column in enumerate(("peak", "rms")):
                if abs(ours[j] - paper[j]) <= DIFFERENCE_POINTS:
                    continue
                feasible = [s for s in sensitivity if s.error is None and number in s.tables]
                candidates = [("nominal", ours[j])] + [
                    (s.variant.name, s.tables[number][case_number][j])
                    for s in feasible
                    if s.variant.name != SEED_VARIANT
                ]
                seed = [s.tables[number][case_number][j] - ours[j] for s in feasible if s.variant.name == SEED_VARIANT]
                values = [v for _, v in candidates]
                closest = min(candidates, key=lambda nv: abs(nv[1] - paper[j]))
                run = res.get(spec.model, spec.road, PAPER_CONTROLLER, parse_case(case_number))
                out.append(
                    Difference(
                        number,
                        case_number,
                        column,
                        ours[j],
                        float(paper[j]),
                        (min(values), max(values)),
                        closest,
                        switching_rate(run),
                        seed[0] if seed else None,
                        stroke_offset(run, second_half(run)),
                    )
                )
    return tuple(out)


def summarise_groups(res: ExperimentResults, controller: str = PAPER_CONTROLLER) -> Reproduction:
    """The report's numbers for every (model, road) group present in ``res`` (the full grid of
    ``sava reproduce``, or the recorded groups of ``sava analyze``), without the sensitivity study."""
    cfg = res.config
    tables: dict[int, TableResult] = {}
    transfers: dict[tuple[ModelKind, str], dict[Case, Transfer]] = {}
    swell: dict[ModelKind, dict[Case, SimResult]] = {}
    psd = (np.zeros(0), np.zeros(0))
    comfort_all: list[ComfortRow] = []
    controllers_all: list[ControllerRow] = []
    for model in res.models:
        for road in res.roads:
            keys = [k for k in res.runs if k.model is model and k.road is road]
            if not keys:
                continue
            group = ExperimentResults(cfg, {k: res.runs[k] for k in keys})
            cases = group.cases(model, road, controller)
            for spec in TABLES:
                if spec.model is model and spec.road is road:
                    tables[spec.number] = compute_table(spec, cases, cfg.metrics)
            if road is Road.SWELL:
                swell[model] = cases
            else:
                columns = [s.column for s in TABLES if s.model is model and s.kind is Kind.TRANSFER]
                if model is ModelKind.LUMPED:
                    columns.append(TYRE_FORCE)
                    psd = velocity_psd(cases[Case.PASSIVE], resolution_hz=cfg.metrics.resolution_hz)
                for column in columns:
                    transfers[(model, column)] = {
                        c: transfer(r, column, resolution_hz=cfg.metrics.resolution_hz) for c, r in cases.items()
                    }
            comfort_all += comfort_rows(group)
            controllers_all += controller_rows(group)
    rattle = tuple((k, r.stroke_usage()) for k, r in res.runs.items() if max(r.stroke_usage()) > 1.0)
    return Reproduction(
        config=cfg,
        tables=dict(sorted(tables.items())),
        transfers=transfers,
        road_psd=psd,
        swell_runs=swell,
        comfort=tuple(comfort_all),
        controllers=tuple(controllers_all),
        rattle=rattle,
        max_command_excess=max(command_excess(r) for r in res.runs.values()),
        sensitivity=(),
        differences=(),
    )


def summarise(res: ExperimentResults, sensitivity: Sequence[SensitivityResult] = ()) -> Reproduction:
    """All the report's numbers from the grid (both models, both roads) and the sensitivity runs."""
    base = summarise_groups(res)
    return dataclasses.replace(
        base, sensitivity=tuple(sensitivity), differences=differences(base.tables, sensitivity, res)
    )
