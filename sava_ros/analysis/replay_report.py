"""Writers of ``sava analyze``: ``report.md``, ``results.json`` and the figures, from an :class:`Analysis`.

The comparison part (Tables 2-9 of the recorded model/road groups, comfort, controllers, the paper's
figures) goes through the writers of ``sava reproduce`` (:mod:`sava_ros.analysis.tables`,
:func:`sava_ros.analysis.report.results_json`, :data:`sava_ros.analysis.report.FIGURES`); the per-run
part (metrics, timing, diagnostics, time responses) is added here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from sava_ros.analysis import figures as F
from sava_ros.analysis import tables as T
from sava_ros.analysis.metrics import MetricSettings, transfer
from sava_ros.analysis.paper import TABLES_BY_NUMBER, Road
from sava_ros.analysis.recorded import Percentiles
from sava_ros.analysis.replay import Analysis, RunMetrics
from sava_ros.analysis.report import FIGURES, results_json
from sava_ros.contract import STATE, STATE_ESTIMATE
from sava_ros.errors import SavaError
from sava_ros.models.layout import ModelKind

#: Columns of the per-run time-response figures beside the seat acceleration (the valves show in the
#: switching rates; a figure each costs more than the rest of a run's analysis).
RUN_COLUMNS = ("stroke1", "stroke2")
#: Figures of sava reproduce that are not the figure of a table: the white-noise TEST 1 runs make them.
EXTRA_FIGURE_GROUPS = {7: (ModelKind.LUMPED, Road.WHITE_NOISE), 10: (ModelKind.LUMPED, Road.WHITE_NOISE)}


def _ms(p: Percentiles) -> str:
    return "—" if p.count == 0 else f"{p.p50_ms:.3f} / {p.p99_ms:.3f} / {p.max_ms:.3f}"


def _num(x: float, fmt: str = ".4g") -> str:
    return "—" if not math.isfinite(x) else format(x, fmt)


def run_name(m: RunMetrics) -> str:
    return m.run.path.name


def runs_table(a: Analysis) -> str:
    rows = [
        [
            run_name(m),
            m.model.value,
            m.road.value,
            str(m.case.number),
            m.run.timing.mode,
            str(len(m.view.t)),
            f"{m.view.t[-1] - m.view.t[0]:.3f}",
            str(len(m.run.warnings)),
            "DEGRADED" if m.run.degraded else "ok",
        ]
        for m in a.runs
    ]
    return T.markdown_table(
        ["bag", "model", "road", "case", "mode", "states", "duration [s]", "warnings", "control"],
        rows,
        numeric_from=5,
    )


def degraded_lines(a: Analysis) -> list[str]:
    """One loud line per run whose control did not happen (the same text ``sava analyze`` prints)."""
    return [
        f"WARNING: {m.run.path}: degraded run: {m.run.degraded}; {DEGRADED_CONSEQUENCE}"
        for m in a.runs
        if m.run.degraded
    ]


#: What a degraded run means for its figures (printed after the reason).
DEGRADED_CONSEQUENCE = "its metrics do not describe the controlled system"


def metrics_table(a: Analysis) -> str:
    rows = [
        [
            run_name(m),
            m.seat_column,
            f"{m.seat.peak:.4g}",
            f"{m.seat.rms:.4g}",
            f"{m.comfort.wk_rms:.4f}",
            f"{m.comfort.vdv:.4f}",
            f"{m.stroke_usage[0]:.2f}{' (!)' if m.stroke_usage[0] > 1 else ''}",
            f"{m.stroke_usage[1]:.2f}{' (!)' if m.stroke_usage[1] > 1 else ''}",
            f"{m.switching[0]:.1f}",
            f"{m.switching[1]:.1f}",
            f"{m.tyre_rms:.4g}",
            f"{m.command_excess:.3g}",
            f"{1e3 * m.offset.stroke[0]:+.2f}",
            f"{1e3 * m.offset.stroke[1]:+.2f}",
        ]
        for m in a.runs
    ]
    header = [
        "bag",
        "seat signal",
        "peak [m/s^2]",
        "RMS [m/s^2]",
        "Wk RMS [m/s^2]",
        "VDV [m/s^1.75]",
        "stroke use seat",
        "stroke use susp.",
        "switches/s seat",
        "switches/s susp.",
        "tyre-force RMS [N]",
        "command excess [A_vmax]",
        "offset seat [mm]",
        "offset susp. [mm]",
    ]
    return T.markdown_table(header, rows, numeric_from=2)


def timing_table(a: Analysis) -> str:
    rows = []
    for m in a.runs:
        tm = m.run.timing
        state = tm.topics.get(STATE.name)
        stamp = tm.latency.get("stamp")
        rows.append(
            [
                run_name(m),
                _ms(tm.latency["log"]),
                _ms(tm.latency["publish"]),
                "—" if stamp is None else _ms(stamp),
                _num(state.rate_hz, ".1f") if state else "—",
                _num(tm.realtime_factor, ".2f"),
                str(state.gaps if state else 0),
                str(tm.missing_periods),
                str(tm.unanswered_states),
                str(tm.repeated_answers),
                str(tm.orphan_commands),
                str(tm.road_fallbacks),
            ]
        )
    header = [
        "bag",
        "latency by log time p50/p99/max [ms]",
        "by publish time [ms]",
        "receipt - stamp [ms]",
        "state rate [Hz]",
        "sim s per wall s",
        "state gaps",
        "missing periods",
        "unanswered states",
        "repeated answers",
        "orphan commands",
        "road fallbacks",
    ]
    return T.markdown_table(header, rows, numeric_from=1)


def topics_table(m: RunMetrics) -> str:
    rows = [
        [t.topic, str(t.count), _num(t.rate_hz, ".1f"), _num(t.span_s, ".3f"), _ms(t.interval), str(t.gaps)]
        for t in sorted(m.run.timing.topics.values(), key=lambda t: t.topic)
    ]
    return T.markdown_table(["topic", "messages", "rate [Hz]", "span [s]", "interval p50/p99/max [ms]", "gaps"], rows)


def diagnostics_lines(m: RunMetrics) -> list[str]:
    if not m.run.diagnostics:
        return ["- no /diagnostics recorded"]
    return [
        f'- `{d.name}` level {d.level} "{d.message}": ' + ", ".join(f"{k}={v}" for k, v in d.values.items())
        for d in sorted(m.run.diagnostics.values(), key=lambda d: d.name)
    ]


def rig_lines(a: Analysis) -> list[str]:
    """Where each figure of a rig run comes from (empty without rig runs)."""
    lines = []
    for m in a.runs:
        if not m.run.rig:
            continue
        measured = m.view.meta.get("measured", [])
        road = (
            "the simulated rig's own, rebuilt from the run description"
            if m.run.rig == "sim"
            else "not measured (tyre force NaN)"
        )
        lines.append(
            f"- {run_name(m)}: rig `{m.run.rig}`; measured ({STATE.name}): {', '.join(measured) or 'nothing'}; "
            f"from the estimate ({STATE_ESTIMATE.name}): the other columns (positions, velocities"
            f"{'' if m.seat_column in measured else ', ' + m.seat_column}"
            f"{', tyre force' if m.run.rig == 'sim' else ''}); road: {road}; "
            f"samples on the period grid by their order ({m.run.unestimated} without an estimate)"
        )
    if not lines:
        return []
    return ["## Rig runs: what was measured, what estimated", "", *lines, ""]


def report_markdown(a: Analysis) -> str:
    md = [
        "# sava analyze: recorded graph runs",
        "",
        "Metrics as in `sava reproduce` (docs/experiments.md): seat acceleration (TEST 1 a_a, TEST 2 a_h) peak "
        f"and RMS over the swell window {a.config.metrics.window[0]:g}-{a.config.metrics.window[1]:g} s after "
        "the first state (random roads: the whole run), ISO 2631-1 Wk RMS and VDV, stroke usage = peak |stroke| "
        "/ half stroke ((!) exceeds the rattle space), valve switches per second, static stroke offset over the "
        "second half. Timing from the bag: log time = recorder receipt, publish time = the sender's.",
        "",
        *[f"**{line}**\n" for line in degraded_lines(a)],
        "## Runs",
        "",
        runs_table(a),
        "",
        *rig_lines(a),
        "## Per-run metrics",
        "",
        metrics_table(a),
        "",
        "## Timing: state -> valve command latency, rates and gaps",
        "",
        timing_table(a),
        "",
    ]
    for m in a.runs:
        md += [f"### {run_name(m)}: topics and last diagnostics", "", topics_table(m), "", *diagnostics_lines(m), ""]
    rep = a.reproduction
    if rep is not None:
        md += [
            "## Comparison with case 1 (percent reduction, 100 (1 - case / case 1))",
            "",
            T.summary_table(rep.tables),
            "",
        ]
        for n, t in rep.tables.items():
            md += [f"### Table {n}: {t.spec.title}", "", T.paper_table(t), ""]
        md += [
            "## Ride comfort (ISO 2631-1)",
            "",
            T.comfort_table(rep.comfort),
            "",
            "## Controller comparison",
            "",
            T.controller_table(rep.controllers),
            "",
        ]
    for model, road, cases in a.incomplete:
        md.append(
            f"- no comparison for {model.value} {road.value}: recorded case(s) "
            f"{', '.join(str(c.number) for c in cases)}; the tables need all four"
        )
    warned = [(m, w) for m in a.runs for w in m.run.warnings]
    if warned:
        md += ["", "## Warnings", "", *[f"- {run_name(m)}: {w}" for m, w in warned]]
    return "\n".join(md) + "\n"


def results(a: Analysis) -> dict[str, Any]:
    """results.json: ``runs`` (per-run metrics and timing) and, with a comparison, the keys ``tables``,
    ``comfort``, ``controllers`` of sava reproduce's results.json."""

    def pct(p: Percentiles) -> dict[str, float | int]:
        return {"count": p.count, "p50_ms": p.p50_ms, "p99_ms": p.p99_ms, "max_ms": p.max_ms, "mean_ms": p.mean_ms}

    runs = []
    for m in a.runs:
        tm = m.run.timing
        runs.append(
            {
                "bag": str(m.run.path),
                "model": m.model.value,
                "road": m.road.value,
                "case": m.case.number,
                "mode": tm.mode,
                "states": len(m.view.t),
                "rig": m.run.rig,
                "measured": list(m.view.meta.get("measured", [])),
                "seat_column": m.seat_column,
                "seat_peak": m.seat.peak,
                "seat_rms": m.seat.rms,
                "wk_rms": m.comfort.wk_rms,
                "vdv": m.comfort.vdv,
                "stroke_usage": list(m.stroke_usage),
                "switching_rate": list(m.switching),
                "tyre_rms": m.tyre_rms,
                "command_excess": m.command_excess,
                "stroke_offset_m": list(m.offset.stroke),
                "timing": {
                    "latency": {k: pct(v) for k, v in tm.latency.items()},
                    "counts": dict(tm.counts),
                    "rates_hz": {k: v.rate_hz for k, v in tm.topics.items()},
                    "gaps": {k: v.gaps for k, v in tm.topics.items()},
                    "period_s": tm.period_s,
                    "missing_periods": tm.missing_periods,
                    "unanswered_states": tm.unanswered_states,
                    "repeated_answers": tm.repeated_answers,
                    "orphan_commands": tm.orphan_commands,
                    "road_fallbacks": tm.road_fallbacks,
                    "realtime_factor": tm.realtime_factor,
                },
                "diagnostics": {
                    d.name: {"level": d.level, "message": d.message, "values": dict(d.values)}
                    for d in m.run.diagnostics.values()
                },
                "warnings": list(m.run.warnings),
                "degraded": m.run.degraded,
            }
        )
    out: dict[str, Any] = {"runs": runs}
    if a.reproduction is not None:
        out.update(results_json(a.reproduction))
    return out


def _finite(value: Any) -> Any:
    """NaN and infinities (a rate of one message, no latency sample) as null: strict JSON has no NaN."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


def _figure_group(name: str) -> tuple[ModelKind, Road]:
    number = int(name[3:5])  # "figNN_...png", the names of report.FIGURES
    spec = next((s for s in TABLES_BY_NUMBER.values() if s.figure == number), None)
    return (spec.model, spec.road) if spec is not None else EXTRA_FIGURE_GROUPS[number]


def run_figures(m: RunMetrics, settings: MetricSettings) -> dict[str, Any]:
    """Time responses of one run (and its transmissibility on a random road), keyed by file name."""
    runs = {m.case: m.view}
    stem = m.run.path.name
    figs = {}
    for column in (m.seat_column, *RUN_COLUMNS):
        figs[f"{stem}_{column}.png"] = F.time_response_figure(
            runs,
            column,
            window=m.window,
            ylabel=f"{column} [{m.view.units(column)}]",
            title=f"{stem}: {column} ({m.model.value}, {m.road.value}, case {m.case.number})",
        )
    if m.road is Road.WHITE_NOISE and np.all(np.isfinite(m.view["v_d"])):  # a serial rig's road is unknown
        tr = transfer(m.view, m.seat_column, resolution_hz=settings.resolution_hz)
        figs[f"{stem}_{m.seat_column}_transmissibility.png"] = F.transmissibility_figure(
            {m.case: tr},
            band=settings.band,
            ylabel=f"|{m.seat_column} / v_d| [{tr.unit}]",
            title=f"{stem}: {m.seat_column} per road velocity (H1)",
        )
    return figs


def write_outputs(a: Analysis, out: Path) -> list[Path]:
    """report.md, results.json, the per-run figures and the paper's figures of the complete groups."""
    figs: dict[str, Any] = {}
    for m in a.runs:
        figs.update(run_figures(m, a.config.metrics))
    rep = a.reproduction
    if rep is not None:
        present = {(s.model, s.road) for s in (t.spec for t in rep.tables.values())}
        figs.update({name: build(rep) for name, build in FIGURES.items() if _figure_group(name) in present})
    paths = []
    try:
        for name, fig in figs.items():
            fig.savefig(out / name, dpi=110)
            paths.append(out / name)
        (out / "results.json").write_text(json.dumps(_finite(results(a)), indent=1, allow_nan=False) + "\n")
        (out / "report.md").write_text(report_markdown(a))
    except OSError as err:
        raise SavaError(f"cannot write the analysis into {out}: {err.strerror or err}") from err
    return [out / "report.md", out / "results.json", *paths]
