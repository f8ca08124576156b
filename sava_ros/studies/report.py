"""The report of a sweep: main effects per axis, a heat map of two axes and the comfort vs tyre-force front.

compute (tables from the results frame) -> figures (functions that take the frame and return a figure,
matplotlib imported inside) -> report.md. Nothing here runs a simulation.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from sava_ros.errors import StudyError
from sava_ros.studies.spec import SweepSpec
from sava_ros.studies.sweep import METRICS

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

#: A sampled (continuous) axis is cut into this many quantile bins for its main effect and heat map.
BINS = 5
#: The handling metric of the Pareto front (against the spec's comfort metric).
TYRE = "tyre_rms"
#: Rows of the best-points table.
TOP = 5


def levels(frame: pd.DataFrame, axis: str) -> pd.Series:
    """The level of each row on ``axis``: its value, or its bin when the axis was sampled over a range."""
    import pandas as pd

    col = frame[axis]
    if col.dtype.kind in "if" and col.nunique() > 2 * BINS:
        return pd.qcut(col, BINS, duplicates="drop")  # equal counts: right for log axes and for lhs
    return col


def main_effects(frame: pd.DataFrame, axis: str, metric: str) -> pd.DataFrame:
    """Mean, min and max of ``metric`` at each level of ``axis`` (averaged over the other axes)."""
    ok = frame[frame["error"] == ""]
    grouped = ok.groupby(levels(ok, axis), observed=True)[metric]
    return grouped.agg(["mean", "min", "max", "count"])


def heat_table(frame: pd.DataFrame, x: str, y: str, metric: str) -> pd.DataFrame:
    """Mean ``metric`` over the levels of two axes (rows ``y``, columns ``x``)."""
    ok = frame[frame["error"] == ""]
    return ok.groupby([levels(ok, y), levels(ok, x)], observed=True)[metric].mean().unstack()


def pareto_front(frame: pd.DataFrame, metric: str, other: str = TYRE) -> pd.DataFrame:
    """Points no other point beats on both ``metric`` and ``other`` (both minimised), by ``metric``."""
    ok = frame[frame["error"] == ""].sort_values([metric, other], kind="stable")
    keep, best = [], float("inf")
    for i, v in zip(ok.index, ok[other], strict=True):
        if v < best:
            keep.append(i)
            best = float(v)
    return ok.loc[keep]


def _figure(title: str) -> tuple[Figure, Any]:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.2))
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.2, top=0.9)
    ax = fig.add_subplot()
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    return fig, ax


def main_effects_figure(frame: pd.DataFrame, axes: list[str], metric: str) -> Figure:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    width = 3.2 * len(axes)
    fig = Figure(figsize=(width, 3.4))
    fig.subplots_adjust(left=0.8 / width, right=0.98, bottom=0.22, top=0.85, wspace=0.35)
    for i, axis in enumerate(axes):
        ax = fig.add_subplot(1, len(axes), i + 1)
        eff = main_effects(frame, axis, metric)
        x = range(len(eff))
        ax.errorbar(x, eff["mean"], yerr=[eff["mean"] - eff["min"], eff["max"] - eff["mean"]], marker="o", capsize=3)
        ax.set_xticks(list(x), [_label(v) for v in eff.index], rotation=30, fontsize=7)
        ax.set_title(axis, fontsize=9)
        ax.grid(True, alpha=0.3)
        if i == 0:
            ax.set_ylabel(f"{metric} [{METRICS[metric]}]")
    fig.suptitle(f"Main effects on {metric} (mean, min-max over the other axes)", fontsize=10)
    return fig


def heat_map_figure(frame: pd.DataFrame, x: str, y: str, metric: str) -> Figure:
    table = heat_table(frame, x, y, metric)
    fig, ax = _figure(f"mean {metric} [{METRICS[metric]}]")
    ax.grid(False)
    image = ax.imshow(table.to_numpy(dtype=float), origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(table.shape[1]), [_label(v) for v in table.columns], rotation=30, fontsize=7)
    ax.set_yticks(range(table.shape[0]), [_label(v) for v in table.index], fontsize=7)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    fig.colorbar(image, ax=ax)
    return fig


def pareto_figure(frame: pd.DataFrame, metric: str) -> Figure:
    ok = frame[frame["error"] == ""]
    front = pareto_front(frame, metric)
    fig, ax = _figure(f"comfort vs handling: {metric} against tyre-force RMS")
    ax.scatter(ok[metric], ok[TYRE], s=12, color="tab:grey", label="points")
    ax.plot(front[metric], front[TYRE], "o-", color="tab:red", label="Pareto front")
    ax.set_xlabel(f"{metric} [{METRICS[metric]}]")
    ax.set_ylabel(f"tyre-force RMS [{METRICS[TYRE]}]")
    ax.legend(fontsize=8)
    return fig


def _label(v: Any) -> str:
    if hasattr(v, "left"):  # a bin
        return f"{v.left:.3g}-{v.right:.3g}"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _markdown_table(frame: pd.DataFrame, columns: list[str]) -> list[str]:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for _, row in frame.iterrows():
        lines.append("| " + " | ".join(_label(row[c]) for c in columns) + " |")
    return lines


def report_markdown(spec: SweepSpec, frame: pd.DataFrame, figures: list[str]) -> str:
    metric = spec.metric
    axes = [a.name for a in spec.axes]
    failed = frame[frame["error"] != ""]
    b = spec.base
    lines = [
        f"# Sweep{': ' + spec.name if spec.name else ''}",
        "",
        f"{len(frame)} points ({spec.design} design"
        + (f", {spec.samples} samples, seed {spec.seed}" if spec.design != "grid" else "")
        + f") over {', '.join(axes)}. Base run: model {b.model}, controller {b.controller}, case {b.case}, "
        f"road {b.road} at {b.speed_kmh:g} km/h (seed {b.seed}), {b.duration:g} s"
        + (f", fixed {', '.join(f'{k}={v}' for k, v in b.parameters)}" if b.parameters else "")
        + ". Metrics over the whole run; reductions against both valves passive at the same point. "
        "Every row is in results.parquet / results.csv; column units are in docs/studies.md.",
        "",
    ]
    if len(failed):
        lines += [f"**{len(failed)} point(s) failed** (NaN metrics; the error is in the `error` column):", ""]
        lines += [f"- point {r['point']}: {r['error']}" for _, r in failed.head(10).iterrows()]
        lines.append("")
    ok = frame[frame["error"] == ""]
    if len(ok):
        best = ok.sort_values(metric, kind="stable").head(TOP)
        lines += [f"## Best {min(TOP, len(ok))} points by {metric}", ""]
        lines += _markdown_table(best, ["point", *axes, metric, f"{metric}_reduction", TYRE, "tyre_rms_change"])
        spans = sorted(
            (
                (float(main_effects(frame, a, metric)["mean"].max() - main_effects(frame, a, metric)["mean"].min()), a)
                for a in axes
            ),
            reverse=True,
        )
        lines += ["", f"## Main effects on {metric} [{METRICS[metric]}]", ""]
        lines += [
            "Axes by how far their level moves the mean "
            + metric
            + ": "
            + ", ".join(f"{a} ({span:.3g} {METRICS[metric]})" for span, a in spans)
            + ".",
            "",
        ]
        for axis in axes:
            eff = main_effects(frame, axis, metric).reset_index()
            eff.columns = [axis, "mean", "min", "max", "count"]
            lines += [f"### {axis}", "", *_markdown_table(eff, list(eff.columns)), ""]
        front = pareto_front(frame, metric)
        lines += [f"## Pareto front: {metric} vs {TYRE} (both minimised)", ""]
        lines += _markdown_table(front, ["point", *axes, metric, TYRE, "stroke_usage_seat", "stroke_usage_suspension"])
        rattle = ok[(ok["stroke_usage_seat"] > 1) | (ok["stroke_usage_suspension"] > 1)]
        lines += ["", f"{len(rattle)} point(s) exceed the rattle space (stroke usage > 1).", ""]
    lines += ["## Figures", "", *[f"![{f}]({f})" for f in figures], ""]
    return "\n".join(lines)


def write_report(spec: SweepSpec, frame: pd.DataFrame, out: Path) -> list[Path]:
    """report.md and the figures into ``out``; the heat map needs two axes, every figure a finished point."""
    axes = [a.name for a in spec.axes]
    ok = frame[frame["error"] == ""]
    figures: dict[str, Figure] = {}
    if len(ok):
        figures["main_effects.png"] = main_effects_figure(frame, axes, spec.metric)
        figures["pareto.png"] = pareto_figure(frame, spec.metric)
        if len(axes) >= 2:
            figures["heat_map.png"] = heat_map_figure(frame, axes[0], axes[1], spec.metric)
    paths = []
    try:
        for name, fig in figures.items():
            fig.savefig(out / name, dpi=110)
            paths.append(out / name)
        report = out / "report.md"
        report.write_text(report_markdown(spec, frame, list(figures)), encoding="utf-8")
    except OSError as err:
        raise StudyError(f"cannot write the report into {out}: {err.strerror or err}") from err
    return [report, *paths]
