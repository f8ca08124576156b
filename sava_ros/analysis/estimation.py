"""Tables 2 and 4 with the estimator in the loop, beside the full-state law (issue 11's acceptance).

Case 4 (both SAVAs controlled by the Lyapunov law) is run twice on each road: on the true state and on
the Kalman estimate from the default sensor model; both reductions are relative to the same passive run
(case 1 needs no state). Also the estimation error RMS of every state relative to the state's own RMS.

Run: ``.venv/bin/python -m sava_ros.analysis.estimation`` (120 s white-noise record, as ``sava reproduce``;
``--quick`` for 20 s).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from sava_ros.analysis.experiments import PAPER_CONTROLLER, ExperimentConfig, ExperimentResults, default_params
from sava_ros.analysis.metrics import reduction, table_value
from sava_ros.analysis.paper import TABLES
from sava_ros.control.base import Case
from sava_ros.control.registry import make_controller
from sava_ros.errors import SavaError
from sava_ros.estimation.kalman import EstimatorParams, KalmanEstimator
from sava_ros.estimation.sensors import SensorModel
from sava_ros.models.layout import ModelKind
from sava_ros.sim.simulate import simulate, simulate_estimated

#: The tables issue 11 accepts the estimator on (TEST 1: swell time response, white-noise transmissibility).
ESTIMATOR_TABLES = (2, 4)


@dataclass(frozen=True)
class EstimatorRow:
    """Case-4 reductions [%] (peak, RMS) of one table with full state and with the estimate."""

    table: int
    full_state: tuple[float, float]
    estimated: tuple[float, float]
    error_rms_ratio: dict[str, float]

    @property
    def difference(self) -> tuple[float, float]:
        """Estimated minus full state [points]."""
        return (self.estimated[0] - self.full_state[0], self.estimated[1] - self.full_state[1])


def estimator_rows(
    config: ExperimentConfig | None = None,
    *,
    model: ModelKind = ModelKind.LUMPED,
    results: ExperimentResults | None = None,
    road_leak_time: float | None = None,
) -> list[EstimatorRow]:
    """One row per table of :data:`ESTIMATOR_TABLES`; the passive and full-state runs are taken from
    ``results`` (a ``sava reproduce`` grid of the same config) when given, else simulated.
    ``road_leak_time`` overrides the filter's road leak (the sensitivity docs/estimation.md section 6
    reports); None keeps the default filter."""
    cfg = ExperimentConfig() if config is None else config
    params = default_params(model)
    rows = []
    for spec in (s for s in TABLES if s.number in ESTIMATOR_TABLES):
        road, duration = cfg.road(spec.road), cfg.duration(spec.road)
        if results is not None:
            passive = results.get(model, spec.road, PAPER_CONTROLLER, Case.PASSIVE)
            full = results.get(model, spec.road, PAPER_CONTROLLER, Case.BOTH)
        else:
            passive = simulate(params, road, make_controller("passive", params, Case.PASSIVE), duration=duration)
            full = simulate(params, road, make_controller(PAPER_CONTROLLER, params, Case.BOTH), duration=duration)
        law = make_controller(PAPER_CONTROLLER, params, Case.BOTH)
        sensors = SensorModel(params)
        tuning = EstimatorParams(sensors=sensors.sensors)
        if road_leak_time is not None:
            tuning = dataclasses.replace(tuning, road_leak_time=road_leak_time)
        est = simulate_estimated(
            params, road, law, duration=duration, sensors=sensors, estimator=KalmanEstimator(params, tuning)
        )
        base = table_value(passive, spec, cfg.metrics)
        rows.append(
            EstimatorRow(
                table=spec.number,
                full_state=reduction(table_value(full, spec, cfg.metrics), base),
                estimated=reduction(table_value(est.result, spec, cfg.metrics), base),
                error_rms_ratio=est.error_rms_ratio(),
            )
        )
    return rows


def markdown(rows: list[EstimatorRow]) -> str:
    """The reductions table and the error table of docs/estimation.md."""
    out = [
        "| table | full state peak / RMS [%] | estimator peak / RMS [%] | difference [points] |",
        "|---|---|---|---|",
    ]
    for r in rows:
        d = r.difference
        out.append(
            f"| {r.table} | {r.full_state[0]:.1f} / {r.full_state[1]:.1f} | {r.estimated[0]:.1f} / "
            f"{r.estimated[1]:.1f} | {d[0]:+.1f} / {d[1]:+.1f} |"
        )
    names = list(rows[0].error_rms_ratio)
    out += ["", "| table | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for r in rows:
        out.append(f"| {r.table} | " + " | ".join(f"{100 * r.error_rms_ratio[n]:.0f} %" for n in names) + " |")
    return "\n".join(out)


def leak_markdown(scan: dict[float, list[EstimatorRow]]) -> str:
    """Table 4 (white noise) against the filter's road leak: how much the law leans on the absolute
    positions that no rig channel observes."""
    out = [
        "| road_leak_time [s] | Table 4 estimator peak / RMS [%] | difference to full state [points] "
        "| x_a / x_s / x_u error |",
        "|---|---|---|---|",
    ]
    for tau, rows in scan.items():
        r = next(r for r in rows if r.table == 4)
        e = r.error_rms_ratio
        out.append(
            f"| {tau:g} | {r.estimated[0]:.1f} / {r.estimated[1]:.1f} | {r.difference[0]:+.1f} / "
            f"{r.difference[1]:+.1f} | {100 * e['x_a']:.0f} / {100 * e['x_s']:.0f} / {100 * e['x_u']:.0f} % |"
        )
    return "\n".join(out)


def write_estimator(rows: list[EstimatorRow], out: Path) -> list[Path]:
    """estimator.md and estimator.json in a reproduction directory (results.json stays as it was)."""
    md, js = out / "estimator.md", out / "estimator.json"
    md.write_text(
        "# Tables 2 and 4 with the Kalman estimator in the loop (TEST 1, case 4; docs/estimation.md)\n\n"
        + markdown(rows)
        + "\n"
    )
    data = {
        str(r.table): {
            "full_state": list(r.full_state),
            "estimated": list(r.estimated),
            "error_rms_ratio": r.error_rms_ratio,
        }
        for r in rows
    }
    js.write_text(json.dumps(data, indent=1) + "\n")
    return [md, js]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sava_ros.analysis.estimation", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="20 s white-noise record instead of 120 s")
    ap.add_argument(
        "--road-leak-time",
        type=float,
        nargs="+",
        metavar="S",
        help="instead of the tables: Table 4 for each of these filter road leaks [s] (the sensitivity table)",
    )
    args = ap.parse_args(argv)
    cfg = ExperimentConfig.quick() if args.quick else ExperimentConfig()
    if args.road_leak_time:
        try:
            scan = {tau: estimator_rows(cfg, road_leak_time=tau) for tau in args.road_leak_time}
        except SavaError as err:
            ap.error(str(err))
        sys.stdout.write(leak_markdown(scan) + "\n")
        return 0
    sys.stdout.write(markdown(estimator_rows(cfg)) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
