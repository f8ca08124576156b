"""Markdown tables of a :class:`~sava_ros.analysis.reproduction.Reproduction` (pure string formatting)."""

from __future__ import annotations

from collections.abc import Sequence

from sava_ros.analysis.metrics import TableResult
from sava_ros.analysis.paper import CASE_LABELS, TABLES
from sava_ros.analysis.reproduction import ComfortRow, ControllerRow
from sava_ros.analysis.sensitivity import SensitivityResult
from sava_ros.control.base import Case


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]], *, numeric_from: int = 1) -> str:
    """A GitHub markdown table; columns from ``numeric_from`` on are right-aligned."""
    align = [":---" if i < numeric_from else "---:" for i in range(len(header))]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def pct(value: float) -> str:
    return f"{value:+.1f}"


def paper_table(table: TableResult) -> str:
    """One of Tables 2-9: the paper's reductions beside ours, and our absolute peak and RMS."""
    rows = []
    for row in table.rows:
        if row.case is Case.PASSIVE:
            reds = ["—"] * 4
        else:
            paper = row.paper or (0, 0)
            reds = [f"{paper[0]}", pct(row.reduction[0]), f"{paper[1]}", pct(row.reduction[1])]
        rows.append([CASE_LABELS[row.case], *reds, f"{row.value.peak:.4g}", f"{row.value.rms:.4g}"])
    header = [
        "Design case",
        "peak red. paper %",
        "peak red. ours %",
        "RMS red. paper %",
        "RMS red. ours %",
        f"peak [{table.unit}]",
        f"RMS [{table.unit}]",
    ]
    return markdown_table(header, rows)


def summary_table(tables: dict[int, TableResult]) -> str:
    """All of Tables 2-9 in one table: paper and ours, peak/RMS reduction [%] of cases 2, 3, 4."""
    rows = []
    for n, t in tables.items():
        red = t.reductions()
        rows.append(
            [
                f"Table {n}",
                t.spec.model.value,
                t.spec.road.value,
                f"`{t.spec.column}`",
                *[f"{t.spec.paper[c][0]}/{t.spec.paper[c][1]}" for c in (2, 3, 4)],
                *[f"{red[c][0]:+.1f}/{red[c][1]:+.1f}" for c in (2, 3, 4)],
            ]
        )
    header = ["table", "model", "road", "signal", "paper c2", "paper c3", "paper c4", "ours c2", "ours c3", "ours c4"]
    return markdown_table(header, rows, numeric_from=4)


def comfort_table(rows: Sequence[ComfortRow]) -> str:
    """ISO 2631-1 Wk RMS and VDV per model, road, signal and case, with the reduction against case 1."""
    body = [
        [
            r.model.value,
            r.road.value,
            r.column,
            str(r.case.number),
            f"{r.comfort.wk_rms:.4f}",
            "—" if r.case is Case.PASSIVE else pct(r.reduction[0]),
            f"{r.comfort.vdv:.4f}",
            "—" if r.case is Case.PASSIVE else pct(r.reduction[1]),
        ]
        for r in rows
    ]
    header = ["model", "road", "signal", "case", "Wk RMS [m/s^2]", "red. %", "VDV [m/s^1.75]", "red. %"]
    return markdown_table(header, body, numeric_from=3)


def controller_table(rows: Sequence[ControllerRow]) -> str:
    """The controller comparison on cases 2-4; stroke usage above 1 is marked as a rattle-space excess."""

    def usage(u: float) -> str:
        return f"{u:.2f}{' (!)' if u > 1.0 else ''}"

    body = [
        [
            r.model.value,
            r.road.value,
            r.controller,
            str(r.case.number),
            pct(r.seat_reduction[0]),
            pct(r.seat_reduction[1]),
            f"{r.comfort.wk_rms:.4f}",
            f"{r.comfort.vdv:.4f}",
            pct(r.tyre_change),
            usage(r.stroke_usage[0]),
            usage(r.stroke_usage[1]),
            f"{r.switching[0]:.1f}",
            f"{r.switching[1]:.1f}",
            f"{1e3 * r.offset.stroke[0]:+.1f}",
            f"{1e3 * r.offset.stroke[1]:+.1f}",
        ]
        for r in rows
    ]
    header = [
        "model",
        "road",
        "controller",
        "case",
        "seat acc. peak red. %",
        "seat acc. RMS red. %",
        "Wk RMS [m/s^2]",
        "VDV [m/s^1.75]",
        "tyre-force RMS change %",
        "stroke use seat",
        "stroke use susp.",
        "switches/s seat",
        "switches/s susp.",
        "offset seat [mm]",
        "offset susp. [mm]",
    ]
    return markdown_table(header, body, numeric_from=3)


def sensitivity_table(results: Sequence[SensitivityResult], nominal: dict[int, TableResult]) -> str:
    """Per variant and table: 'peak/RMS' reductions of cases 2 · 3 · 4 (rounded to whole percent)."""

    def cell(red: dict[int, tuple[float, float]] | None) -> str:
        if red is None:
            return "n/a"
        return " · ".join(f"{red[c][0]:.0f}/{red[c][1]:.0f}" for c in (2, 3, 4))

    numbers = [t.number for t in TABLES]
    rows = [
        ["paper", "—", "—", *[cell({c: (float(p[0]), float(p[1])) for c, p in t.paper.items()}) for t in TABLES], "—"],
        ["nominal", "—", "—", *[cell(nominal[n].reductions()) for n in numbers], "—"],
    ]
    for s in results:
        if s.error is not None:
            rows.append([s.variant.name, s.variant.parameter, s.variant.value, *["infeasible"] * len(numbers), "—"])
            continue
        rows.append(
            [
                s.variant.name,
                s.variant.parameter,
                s.variant.value,
                *[cell(s.tables.get(n)) for n in numbers],
                f"{s.max_stroke_usage:.2f}",
            ]
        )
    header = ["variant", "parameter", "value", *[f"T{n}" for n in numbers], "max stroke use"]
    return markdown_table(header, rows, numeric_from=3)
