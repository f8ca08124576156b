"""``sava analyze``: the metrics, tables and figures of ``sava reproduce``, from recorded graph runs.

Compute -> result object -> tables -> figures, as for the offline grid: each bag becomes a SimResult
(:mod:`sava_ros.analysis.recorded`); each run gets the per-run metrics of the controller comparison
(seat acceleration peak/RMS, stroke usage, ISO 2631 comfort, switching, tyre force, static offset) and
its timing; runs of the four cases of one model and road form an ``ExperimentResults`` from which the
paper's Tables 2-9, the comfort table and the controller comparison are computed by the same functions
``sava reproduce`` uses, and drawn by the same figure builders.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sava_ros.analysis.experiments import BASELINE, ExperimentConfig, ExperimentResults, RunKey
from sava_ros.analysis.metrics import (
    Comfort,
    Offset,
    comfort,
    command_excess,
    stroke_offset,
    switching_rate,
    time_metric,
    tyre_force_rms,
)
from sava_ros.analysis.paper import Road
from sava_ros.analysis.recorded import RecordedRun
from sava_ros.analysis.reproduction import (
    SEAT_COLUMN,
    Reproduction,
    second_half,
    summarise_groups,
)
from sava_ros.analysis.spectra import PeakRms
from sava_ros.contract import STATE_ESTIMATE
from sava_ros.control.base import Case
from sava_ros.errors import SavaError
from sava_ros.models.layout import ModelKind
from sava_ros.sim.result import SimResult

#: A road whose velocity is exactly zero on more than this share of the samples is a discrete event
#: (the swell: flat, bump, flat); a random road moves all the time.
SWELL_STILL_SHARE = 0.5


@dataclass(frozen=True)
class RunMetrics:
    """The per-run numbers (those of the controller comparison, as absolute values) of one recorded run."""

    run: RecordedRun
    view: SimResult
    """The result the metrics use: the recorded one, on its nominal period grid from 0 for realtime runs."""
    model: ModelKind
    road: Road
    case: Case
    controller: str
    window: tuple[float, float] | None
    """Time window of the metrics [s after the first state] (the swell window; None = whole run)."""
    seat_column: str
    seat: PeakRms
    comfort: Comfort
    stroke_usage: tuple[float, float]
    switching: tuple[float, float]
    tyre_rms: float
    command_excess: float
    offset: Offset


@dataclass(frozen=True)
class Analysis:
    """Everything ``sava analyze`` writes."""

    config: ExperimentConfig
    runs: tuple[RunMetrics, ...]
    reproduction: Reproduction | None
    """Tables, comfort and controller rows of every (model, road) with all four cases; None if none has."""
    incomplete: tuple[tuple[ModelKind, Road, tuple[Case, ...]], ...]
    """(model, road, cases present) of the groups that lack a case, so no comparison table."""


def infer_road(result: SimResult) -> Road:
    """Swell or white noise, from how often the recorded road velocity is exactly zero."""
    still = float(np.mean(result["v_d"] == 0.0)) if len(result.t) else 1.0
    return Road.SWELL if still > SWELL_STILL_SHARE else Road.WHITE_NOISE


def analysis_view(run: RecordedRun) -> SimResult:
    """The SimResult the metrics take. Lockstep stamps are the sim time itself. Realtime states are stamped
    with the wall time of their publication (jitter), while the plant integrates one fixed period
    (``integration.dt``) per tick, so the run is put on that grid from 0. The spectra and comfort filters
    need uniform sampling: when periods are missing (a damaged chunk, a late tick that caught up several),
    the view is the longest uninterrupted stretch (``run.stretch``; the run's warnings say what was lost).
    A rig run's samples are one period each, in order (host stamps jitter more), and each needs its
    estimate (:mod:`sava_ros.analysis.recorded`)."""
    if run.unestimated:
        raise SavaError(
            f"bag {run.path}: {run.unestimated} of {len(run.result.t)} rig samples have no "
            f"{STATE_ESTIMATE.name} (the estimator was unhealthy or its messages were lost), and the metrics "
            "need the full state of every period"
        )
    if run.rig and run.timing.missing_periods:
        raise SavaError(
            f"bag {run.path}: {run.timing.missing_periods} rig samples the driver counted are missing from the "
            "bag, and a rig's jittery host stamps do not say where, so the run cannot be put on its period grid"
        )
    result = run.result
    if run.stretch is not None:
        a, b = run.stretch
        result = dataclasses.replace(
            result,
            t=result.t[a:b],
            x=result.x[a:b],
            cmd=result.cmd[a:b],
            road=result.road[a:b],
            measured={k: v[a:b] for k, v in result.measured.items()},
        )
    if run.timing.mode == "lockstep":
        return result
    return dataclasses.replace(result, t=np.arange(len(result.t)) * result.params.integration.dt)


def run_metrics(
    run: RecordedRun,
    config: ExperimentConfig,
    *,
    road: Road | None = None,
    case: Case | None = None,
    controller: str = "lyapunov",
) -> RunMetrics:
    view = analysis_view(run)
    road = infer_road(view) if road is None else road
    window = config.metrics.window if road is Road.SWELL else None
    column = SEAT_COLUMN[view.params.model]
    return RunMetrics(
        run=run,
        view=view,
        model=view.params.model,
        road=road,
        case=run.case if case is None else case,
        controller=controller,
        window=window,
        seat_column=column,
        seat=time_metric(view, column, window),
        comfort=comfort(view, column, window),
        stroke_usage=view.stroke_usage(),
        switching=switching_rate(view),
        # a serial rig measures no road, so no tyre force (NaN, "—" in the report)
        tyre_rms=tyre_force_rms(view, window) if np.all(np.isfinite(view["x_d"])) else float("nan"),
        command_excess=command_excess(view),
        offset=stroke_offset(view, second_half(view)),
    )


def analyze(
    runs: Sequence[RecordedRun],
    *,
    config: ExperimentConfig | None = None,
    cases: Sequence[Case] | None = None,
    road: Road | None = None,
    controller: str = "lyapunov",
) -> Analysis:
    """Metrics of every run and, for each model and road recorded in all four cases, the comparison.

    ``cases`` (one per run) overrides the cases read from the commands; ``road`` the road read from the
    road velocity. Two runs of the same model, road and case are an error (which one would be the case?).
    """
    if cases is not None and len(cases) != len(runs):
        raise SavaError(f"--cases gives {len(cases)} case(s) for {len(runs)} bag(s); give one per bag")
    config = config or ExperimentConfig(controllers=(controller,))
    metrics = [
        run_metrics(r, config, road=road, case=None if cases is None else cases[i], controller=controller)
        for i, r in enumerate(runs)
    ]
    keyed: dict[RunKey, RunMetrics] = {}
    for m in metrics:
        key = RunKey(m.model, m.road, BASELINE if m.case is Case.PASSIVE else controller, m.case)
        if key in keyed:
            raise SavaError(
                f"bags {keyed[key].run.path} and {m.run.path} are both {m.model.value} {m.road.value} "
                f"case {m.case.number}; give each bag its case with --cases"
            )
        keyed[key] = m
    groups: dict[tuple[ModelKind, Road], set[Case]] = {}
    for key in keyed:
        groups.setdefault((key.model, key.road), set()).add(key.case)
    complete = {g for g, c in groups.items() if len(c) == len(Case)}
    incomplete = tuple((g[0], g[1], tuple(c for c in Case if c in cs)) for g, cs in groups.items() if g not in complete)
    rep = None
    if complete:
        res = ExperimentResults(config, {k: m.view for k, m in keyed.items() if (k.model, k.road) in complete})
        rep = summarise_groups(res, controller)
    return Analysis(config=config, runs=tuple(metrics), reproduction=rep, incomplete=incomplete)
