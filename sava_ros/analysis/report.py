"""Writers of ``sava reproduce``: ``report.md``, ``results.json`` and the figures, from a Reproduction.

``results.json`` has exactly the keys ``tables`` (Tables 2-9: ``paper`` and ``ours``, case "2"-"4" ->
[peak %, RMS %] rounded to 0.1), ``comfort`` and ``controllers``. It holds no time stamp and no path, so
the same seed gives the same bytes.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sava_ros.analysis import figures as F
from sava_ros.analysis import tables as T
from sava_ros.analysis.experiments import PAPER_CONTROLLER
from sava_ros.analysis.metrics import Offset
from sava_ros.analysis.paper import TABLES, TABLES_BY_NUMBER, Kind, Road
from sava_ros.analysis.reproduction import DIFFERENCE_POINTS, Difference, Reproduction
from sava_ros.control.lyapunov import DEFAULT_GAINS_FILE, default_gains
from sava_ros.errors import SavaError
from sava_ros.models.layout import ModelKind
from sava_ros.models.params import PlantParams
from sava_ros.paths import output_dir
from sava_ros.road.swell import RideSwell

if TYPE_CHECKING:
    from matplotlib.figure import Figure

REPO_DOCS = Path(__file__).resolve().parents[2] / "docs"
#: Sensitivity variants named in every explanation because they limit the valve switching.
SWITCHING_VARIANTS = ("valve lag 5 ms", "control 200 Hz")
#: A mean stroke beyond this fraction of the half stroke is reported as a static offset of the loop.
OFFSET_FRACTION = 0.05
#: A reduction must exceed this [%] to count (it must not print as +0.0 in the 0.1 % rounding).
MIN_REDUCTION = 0.05
#: A switching variant that moves a cell this many points toward the paper is named as the cause.
SWITCHING_EFFECT_POINTS = 10.0


def _pct(x: float) -> float:
    return round(x, 1) + 0.0  # + 0.0 turns -0.0 into 0.0


def _sig(x: float) -> float:
    return float(f"{x:.4g}")


def results_json(rep: Reproduction) -> dict[str, Any]:
    """The machine-readable results (shape documented in the module docstring)."""
    tables = {
        str(n): {
            "paper": {str(c): list(v) for c, v in t.spec.paper.items()},
            "ours": {str(c): [_pct(p), _pct(r)] for c, (p, r) in t.reductions().items()},
        }
        for n, t in rep.tables.items()
    }
    comfort: dict[str, Any] = {}
    for row in rep.comfort:
        cell = comfort.setdefault(row.model.value, {}).setdefault(row.road.value, {}).setdefault(row.column, {})
        cell[str(row.case.number)] = {
            "wk_rms": _sig(row.comfort.wk_rms),
            "vdv": _sig(row.comfort.vdv),
            "wk_rms_reduction": _pct(row.reduction[0]),
            "vdv_reduction": _pct(row.reduction[1]),
        }
    controllers: dict[str, Any] = {}
    for c in rep.controllers:
        cell = controllers.setdefault(c.model.value, {}).setdefault(c.road.value, {}).setdefault(c.controller, {})
        cell[str(c.case.number)] = {
            "seat_peak_reduction": _pct(c.seat_reduction[0]),
            "seat_rms_reduction": _pct(c.seat_reduction[1]),
            "wk_rms": _sig(c.comfort.wk_rms),
            "vdv": _sig(c.comfort.vdv),
            "tyre_rms_change": _pct(c.tyre_change),
            "stroke_usage": [round(u, 3) for u in c.stroke_usage],
            "switching_rate": [round(s, 1) for s in c.switching],
            "stroke_offset_mm": [round(1e3 * m, 2) + 0.0 for m in c.offset.stroke],
        }
    return {"tables": tables, "comfort": comfort, "controllers": controllers}


FigureBuilder = Callable[[Reproduction], "Figure"]


def _swell(model: ModelKind, column: str, fig: int, what: str, ylabel: str) -> FigureBuilder:
    return lambda rep: F.time_response_figure(
        rep.swell_runs[model],
        column,
        window=rep.config.metrics.window,
        ylabel=ylabel,
        title=f"Fig. {fig}: {what} to a ride swell at {rep.config.speed_kmh:g} km/h",
    )


def _transfer(model: ModelKind, column: str, fig: int, what: str, ylabel: str) -> FigureBuilder:
    return lambda rep: F.transmissibility_figure(
        rep.transfers[(model, column)],
        band=rep.config.metrics.band,
        ylabel=ylabel,
        title=f"Fig. {fig}: {what} to a road velocity input (H1)",
    )


FIGURES: dict[str, FigureBuilder] = {
    "fig05_seat_accel_swell.png": _swell(
        ModelKind.LUMPED, "a_a", 5, "Seat acceleration response", "seat acceleration a_a [m/s^2]"
    ),
    "fig06_seat_deflection_swell.png": _swell(
        ModelKind.LUMPED, "stroke1", 6, "Seat relative displacement", "seat deflection x_a - x_s [m]"
    ),
    "fig07_road_velocity_spectrum.png": lambda rep: F.road_spectrum_figure(
        *rep.road_psd, band=rep.config.metrics.band, title="Fig. 7: spectrum of the white-noise velocity input"
    ),
    "fig08_seat_accel_transmissibility.png": _transfer(
        ModelKind.LUMPED, "a_a", 8, "Seat acceleration", "|a_a / v_d| [(m/s^2)/(m/s)]"
    ),
    "fig09_seat_deflection_transmissibility.png": _transfer(
        ModelKind.LUMPED, "stroke1", 9, "Seat relative displacement", "|(x_a - x_s) / v_d| [s]"
    ),
    "fig10_tire_force_transmissibility.png": _transfer(
        ModelKind.LUMPED, "F_tire", 10, "Tyre-force variation", "|F_tire / v_d| [N/(m/s)]"
    ),
    "fig12_upper_mass_accel_swell.png": _swell(
        ModelKind.ISO, "a_h", 12, "Upper-mass acceleration", "upper-mass acceleration a_h [m/s^2]"
    ),
    "fig13_lower_mass_accel_swell.png": _swell(
        ModelKind.ISO, "a_b", 13, "Lower-mass acceleration", "lower-mass acceleration a_b [m/s^2]"
    ),
    "fig14_upper_mass_transmissibility.png": _transfer(
        ModelKind.ISO, "a_h", 14, "Upper-mass acceleration", "|a_h / v_d| [(m/s^2)/(m/s)]"
    ),
    "fig15_lower_mass_transmissibility.png": _transfer(
        ModelKind.ISO, "a_b", 15, "Lower-mass acceleration", "|a_b / v_d| [(m/s^2)/(m/s)]"
    ),
}


def swell_checks(rep: Reproduction) -> list[tuple[int, str, bool]]:
    """The must-hold swell results (Tables 2, 3, 6, 7): cases 2 and 3 reduce, case 4 reduces most."""
    out = []
    for spec in TABLES:
        if spec.road is not Road.SWELL:
            continue
        red = rep.tables[spec.number].reductions()
        for j, col in enumerate(("peak", "RMS")):
            out.append(
                (
                    spec.number,
                    f"{col}: cases 2, 3 reduce ({red[2][j]:+.1f}, {red[3][j]:+.1f} %)",
                    red[2][j] > MIN_REDUCTION and red[3][j] > MIN_REDUCTION,
                )
            )
            out.append(
                (
                    spec.number,
                    f"{col}: case 4 largest ({red[4][j]:+.1f} vs {red[2][j]:+.1f}, {red[3][j]:+.1f} %)",
                    red[4][j] > max(red[2][j], red[3][j]),
                )
            )
    return out


def explain(d: Difference, rep: Reproduction) -> str:
    """A short reason for one >10-point difference, stated from the sensitivity runs and switching rates."""
    spec = TABLES_BY_NUMBER[d.table]
    lo, hi = d.spread
    head = (
        f"- **Table {d.table}, case {d.case}, {d.column}**: ours {d.ours:+.1f} %, paper {d.paper:.0f} % "
        f"({d.ours - d.paper:+.1f} points). "
    )
    if d.within_spread:
        why = (
            f"The assumptions the paper omits can account for it: over the sensitivity runs this cell spans "
            f"{lo:+.1f} … {hi:+.1f} %, and *{d.closest[0]}* gives {d.closest[1]:+.1f} %. "
        )
    else:
        unknown = (
            "the Lyapunov weights (the paper gives no Q), the swell's shape beyond its height and "
            "length (Fig. 4 is missing)"
            if spec.kind is Kind.TIME
            else "the Lyapunov weights (the paper gives no Q), the paper's undefined band and 'RMS' of a "
            "transfer function"
        ) + ", or a combination of omitted values a one-at-a-time sweep does not cover"
        why = (
            f"No single omitted parameter of the sweep closes the gap (the cell spans {lo:+.1f} … {hi:+.1f} %; "
            f"closest *{d.closest[0]}* {d.closest[1]:+.1f} %), so it lies in what else the paper leaves "
            f"open: {unknown}. "
        )
    j = 0 if d.column == "peak" else 1
    slow = {
        s.variant.name: s.tables[d.table][d.case][j]
        for s in rep.sensitivity
        if s.variant.name in SWITCHING_VARIANTS and s.error is None and d.table in s.tables
    }
    switching = [f"*{name}* {value:+.1f} %" for name, value in slow.items()]
    gain = max((abs(d.ours - d.paper) - abs(v - d.paper) for v in slow.values()), default=0.0)
    if gain >= SWITCHING_EFFECT_POINTS:
        switching.append(
            f"slower switching closes {gain:.0f} points of the gap, so the valve switching "
            "transients (pressure steps of the stiff oil column) shape this cell"
        )
    seed = (
        ""
        if d.seed_delta is None
        else f"Another white-noise seed moves this cell by {d.seed_delta:+.1f} points (statistical spread). "
    )
    valves = f"The valves switch {d.switching[0]:.0f}/s (seat) and {d.switching[1]:.0f}/s (suspension) in this run" + (
        f"; with slower switching: {'; '.join(switching)}." if switching else "."
    )
    return head + why + seed + valves + offset_sentence(d.offset)


def offset_sentence(off: Offset) -> str:
    """Says when a SAVA of the run holds a static offset (more than OFFSET_FRACTION of its half stroke)."""
    held = [(name, i) for i, name in enumerate(("seat", "suspension")) if off.fraction[i] > OFFSET_FRACTION]
    if not held:
        return ""
    parts = [
        f"the {name} SAVA sits {1e3 * off.stroke[i]:+.1f} mm off centre ({100 * off.fraction[i]:.0f} % of "
        f"its half stroke) held by a mean force of {off.force[i]:+.0f} N"
        for name, i in held
    ]
    return (
        " In the second half of this run " + "; ".join(parts) + ": the bistate loop has settled in another "
        "equilibrium (§4: the system 'may have more than one equilibrium point'), which depends on the "
        "input's history and changes the cell."
    )


def _assumptions() -> list[str]:
    """Every parameter marked 'assumed' in sava_ros/models/params.py, with its default and reason."""
    lines = []
    p = PlantParams()
    for group in ("fluid", "sava_seat", "sava_suspension", "integration"):
        obj = getattr(p, group)
        for f in dataclasses.fields(obj):
            if f.metadata.get("source") == "assumed":
                lines.append(
                    f"- `{group}.{f.name}` = {getattr(obj, f.name):.4g} {f.metadata['unit']}: {f.metadata['doc']}"
                )
    sw = RideSwell()
    lines.append(
        f"- ride swell (Fig. 4 missing): (1 - cos) bump, height {sw.height:g} m, length {sw.length:g} m, "
        f"after {sw.delay:g} s of flat road (see docs/roads.md)"
    )
    return lines


def _link(out: Path, doc: str) -> str:
    target = REPO_DOCS / doc
    try:
        return f"[docs/{doc}]({os.path.relpath(target, out.resolve())})"
    except ValueError:
        return f"docs/{doc}"


def _header(rep: Reproduction, out: Path) -> list[str]:
    """Title, the run's settings and where the experiments and the model are defined."""
    cfg, m = rep.config, rep.config.metrics
    gains = default_gains()
    source = (
        f"sava_ros/data/{DEFAULT_GAINS_FILE.name}"
        if DEFAULT_GAINS_FILE.exists()
        else f"built-in defaults (no sava_ros/data/{DEFAULT_GAINS_FILE.name})"
    )
    return [
        "# sava reproduce: Mo, Sunwoo & Patten, SAVA seat/suspension control, Tables 2-9",
        "",
        f"Seed {cfg.seed}; speed {cfg.speed_kmh:g} km/h; swell runs {cfg.swell_duration:g} s (peak/RMS window "
        f"{m.window[0]:g}-{m.window[1]:g} s); white-noise runs {cfg.noise_duration:g} s; H1 bins "
        f"~{m.resolution_hz:g} Hz; analysis band {m.band[0]:g}-{m.band[1]:g} Hz. Paper controller: Lyapunov "
        f"bistate with gains from {source} ({gains.provenance.get('method', 'no provenance')}). Reductions are "
        "100 (1 - case / case 1) in percent; positive = better than the passive design.",
        "",
        f"Experiment definitions: {_link(out, 'experiments.md')}; model and assumptions: {_link(out, 'model.md')}.",
        "",
    ]


def _check_lines(rep: Reproduction) -> list[str]:
    """The must-hold checks: swell reductions, valve limits, rattle space and static offsets."""
    md = ["## Must-hold checks", ""]
    for number, text, ok in swell_checks(rep):
        md.append(f"- {'PASS' if ok else 'FAIL'} Table {number} {text}")
    md.append(
        f"- {'PASS' if rep.max_command_excess == 0.0 else 'FAIL'} every valve command of the grid lies "
        f"in [A_vmin, A_vmax] (largest excess {rep.max_command_excess:.3g} A_vmax)"
    )
    if rep.rattle:
        for key, usage in rep.rattle:
            md.append(
                f"- RATTLE SPACE EXCEEDED: {key.model.value} {key.road.value} {key.controller} case "
                f"{key.case.number}: stroke usage seat {usage[0]:.2f}, suspension {usage[1]:.2f}"
            )
    else:
        md.append("- PASS no run of the grid exceeds the rattle space (stroke usage <= 1 for both SAVAs)")
    over = [s for s in rep.sensitivity if s.error is None and s.max_stroke_usage > 1.0]
    for s in over:
        md.append(
            f"- RATTLE SPACE EXCEEDED in sensitivity variant *{s.variant.name}*: stroke usage {s.max_stroke_usage:.2f}"
        )
    for c in rep.controllers:
        if c.controller == PAPER_CONTROLLER and max(c.offset.fraction) > OFFSET_FRACTION:
            md.append(
                f"- STATIC OFFSET: {c.model.value} {c.road.value} case {c.case.number}: mean stroke seat "
                f"{1e3 * c.offset.stroke[0]:+.1f} mm, suspension {1e3 * c.offset.stroke[1]:+.1f} mm "
                f"(second half of the run; {100 * max(c.offset.fraction):.0f} % of a half stroke)"
            )
    md.append("")
    return md


def _paper_tables(rep: Reproduction) -> list[str]:
    """Tables 2-9, each with its signal and figure, the paper's reductions beside ours."""
    figs = {int(name[3:5]): name for name in FIGURES}
    md = ["## Tables 2-9: the paper's reductions beside ours", ""]
    for n, t in rep.tables.items():
        spec = t.spec
        md += [
            f"### Table {n}: {spec.title}",
            "",
            f"{spec.model.value} model, {spec.road.value} road, signal `{spec.column}`, "
            f"{'time response' if spec.kind is Kind.TIME else 'transmissibility from road velocity'}; "
            f"figure: [{figs[spec.figure]}]({figs[spec.figure]}).",
            "",
            T.paper_table(t),
            "",
        ]
    return md


def _sensitivity_lines(rep: Reproduction) -> list[str]:
    """The sensitivity table and the variants that could not run."""
    md = [
        "",
        "## Sensitivity to the parameters the paper omits",
        "",
        "Reductions (peak/RMS %, cases 2 · 3 · 4) of each table with one assumption changed; same seed and "
        "durations as above. *infeasible*: the passive opening falls outside [A_vmin, A_vmax].",
        "",
        T.sensitivity_table(rep.sensitivity, rep.tables),
        "",
    ]
    for s in rep.sensitivity:
        if s.error is not None:
            md.append(f"- *{s.variant.name}*: {s.error}")
    return md


def _beyond_the_paper(rep: Reproduction) -> list[str]:
    """Ride comfort and the controller comparison."""
    m = rep.config.metrics
    return [
        "",
        "## Ride comfort (ISO 2631-1, beyond the paper)",
        "",
        "Wk-weighted RMS acceleration and vibration dose value of the seat (TEST 1: a_a; TEST 2: a_h and "
        f"a_b), Lyapunov controller; swell over the {m.window[0]:g}-{m.window[1]:g} s window, white noise over "
        "the whole run.",
        "",
        T.comfort_table(rep.comfort),
        "",
        "## Controller comparison (beyond the paper)",
        "",
        "Every registered controller on cases 2-4. Seat acceleration (a_a; TEST 2: a_h) peak and RMS of the "
        "time signal against case 1; tyre-force RMS change (positive = worse handling); stroke usage = peak "
        "|stroke| / half stroke, (!) marks a rattle-space excess; switches per second of each valve; mean "
        "stroke (static offset) of each SAVA over the second half of the run.",
        "",
        T.controller_table(rep.controllers),
        "",
    ]


def _assumption_lines(rep: Reproduction, out: Path) -> list[str]:
    """The omitted values this reproduction assumes, and why the analysis band is what it is."""
    m = rep.config.metrics
    return [
        "## Assumptions",
        "",
        f"The paper omits these values; the reasons are in {_link(out, 'model.md')}.",
        "",
        *_assumptions(),
        "",
        "## Analysis band",
        "",
        f"{m.band[0]:g}-{m.band[1]:g} Hz holds the sprung-mass (~1.3 Hz), seat (~3.3 Hz), ISO human (6 and "
        "9 Hz) and wheel-hop (~11.7 Hz) modes, i.e. every resonance of Figs. 8-10, 14, 15, and lies inside "
        "the white-noise road's 0.5-30 Hz band, where the input has power and H1 is well defined. Above "
        "20 Hz the transmissibilities fall by orders of magnitude and would add only estimation noise.",
        "",
    ]


def report_markdown(rep: Reproduction, out: Path) -> str:
    """The full report.md text: header, summary, checks, Tables 2-9, differences, sensitivity, comfort,
    controllers, assumptions."""
    md = _header(rep, out)
    md += ["## Summary: peak/RMS reduction [%] against case 1", "", T.summary_table(rep.tables), ""]
    md += _check_lines(rep)
    md += _paper_tables(rep)
    md += [f"## Differences of more than {DIFFERENCE_POINTS:g} points from the paper", ""]
    md += [explain(d, rep) for d in rep.differences] or ["None."]
    md += _sensitivity_lines(rep)
    md += _beyond_the_paper(rep)
    md += _assumption_lines(rep, out)
    return "\n".join(md)


def write_outputs(rep: Reproduction, out: Path) -> list[Path]:
    """Write report.md, results.json and every figure into ``out`` (which must exist)."""
    paths = []
    try:
        for name, build in FIGURES.items():
            path = out / name
            build(rep).savefig(path, dpi=110)
            paths.append(path)
        results = out / "results.json"
        results.write_text(json.dumps(results_json(rep), indent=1) + "\n")
        report = out / "report.md"
        report.write_text(report_markdown(rep, out))
    except OSError as err:
        raise SavaError(f"cannot write the report into {out}: {err.strerror or err}") from err
    return [report, results, *paths]


def prepare_out(out: Path) -> Path:
    """Create the output directory (``--out``); a file, a read-only or uncreatable path is one clear error."""
    return output_dir(out, flag="--out")
