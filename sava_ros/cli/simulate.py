"""``sava simulate``: one offline run of the plant with a controller on a road, written to CSV or NPZ.

Like every subcommand module, it imports numpy and the simulator inside :func:`run`, so that building the
parser (``sava --help``) stays fast (tests/cli/test_lazy_imports.py).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from sava_ros.cli.options import field_type
from sava_ros.control.case import Case
from sava_ros.control.registry import CONTROLLERS
from sava_ros.errors import SavaError
from sava_ros.models.layout import ModelKind
from sava_ros.paths import output_file
from sava_ros.road.registry import road_specs

if TYPE_CHECKING:
    from sava_ros.control.base import Controller
    from sava_ros.estimation.sensors import SensorModel
    from sava_ros.models.params import PlantParams
    from sava_ros.road.base import RoadProfile
    from sava_ros.sim.simulate import EstimatedRun


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared by every command that sets up one run (simulate, graph)."""
    p.add_argument(
        "--model",
        choices=[m.value for m in ModelKind],
        default="lumped",
        help="lumped: TEST 1 occupant mass; iso: TEST 2 two-mass human (default lumped)",
    )
    p.add_argument("--road", default="swell", help=f"road profile: {', '.join(road_specs())} (default swell)")
    p.add_argument(
        "--speed-kmh",
        type=field_type("sava_ros.runconfig:RoadRunConfig", "speed_kmh"),
        default=50.0,
        help="vehicle speed [km/h] (default 50)",
    )
    p.add_argument(
        "--case",
        default="both",
        choices=[c.value for c in Case],
        help="which SAVA is controlled; the other is held passive (default both)",
    )
    p.add_argument(
        "--controller",
        default="lyapunov" if "lyapunov" in CONTROLLERS else "passive",
        help=f"controller: {', '.join(CONTROLLERS)}",
    )
    p.add_argument(
        "--duration",
        type=field_type("sava_ros.runconfig:PlantRunConfig", "duration"),
        default=5.0,
        help="simulated time [s] (default 5)",
    )
    p.add_argument(
        "--seed",
        type=field_type("sava_ros.runconfig:RoadRunConfig", "seed"),
        default=0,
        help="seed of random roads (default 0)",
    )
    p.add_argument("--params", type=Path, default=None, help="YAML file overriding plant parameters")


def params_from_args(args: argparse.Namespace) -> PlantParams:
    """The plant parameters of a run: the --params file merged onto the defaults of --model."""
    from sava_ros.models.params import PlantParams, load_params

    base = PlantParams.default(args.model)
    if args.params:
        base = load_params(args.params, base=base)
    params = base.replace(model=ModelKind(args.model))
    params.integration.periods(args.duration, name="--duration")  # at least one control period
    return params


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run one offline simulation and write its time series",
        description="Simulate the quarter car + seat with the chosen controller on a road.",
    )
    add_run_arguments(p)
    p.add_argument("--out", type=Path, default=Path("run.csv"), help="output .csv or .npz (default run.csv)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--estimator",
        choices=["none", "kalman"],
        default="none",
        help="kalman: the controller sees the Kalman estimate from the rig's sensor model (docs/estimation.md) "
        "instead of the true state (default none)",
    )
    p.add_argument(
        "--drop-channels",
        default="",
        help="with --estimator kalman: comma-separated channels the rig lacks (NaN), e.g. acc_seat,dp_seat",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from sava_ros.control.registry import make_controller
    from sava_ros.road import make_road
    from sava_ros.sim.simulate import simulate

    out: Path = args.out
    if out.suffix not in (".csv", ".npz"):
        raise SavaError(f"--out must end in .csv or .npz, got {out.name!r}")
    output_file(out)  # before the run: a bad --out must not cost it
    params = params_from_args(args)
    road = make_road(args.road, speed_kmh=args.speed_kmh, duration=args.duration, seed=args.seed)
    controller = make_controller(args.controller, params, args.case)
    meta = {"seed": args.seed, "speed_kmh": args.speed_kmh}
    estimated = None
    if args.estimator == "kalman":
        estimated = run_estimated(params, road, controller, args, meta)
        result = estimated.result
    else:
        result = simulate(
            params,
            road,
            controller,
            duration=args.duration,
            progress=not args.no_progress and args.duration >= 20.0,
            meta=meta,
        )
    result.to_npz(out) if out.suffix == ".npz" else result.to_csv(out)
    a = result.seat_acceleration
    u1, u2 = result.stroke_usage()
    print(
        f"{args.model} {args.road} case={args.case} controller={controller.name}: "
        f"{len(result.t)} steps, seat acceleration peak {np.max(np.abs(a)):.3f} m/s^2, "
        f"RMS {np.sqrt(np.mean(a**2)):.3f} m/s^2; stroke used seat {100 * u1:.0f} %, "
        f"suspension {100 * u2:.0f} %{'  (RATTLE SPACE EXCEEDED)' if max(u1, u2) > 1 else ''}"
    )
    if estimated is not None:
        c = estimated.counters
        errors = ", ".join(f"{k} {100 * v:.1f} %" for k, v in estimated.error_rms_ratio().items())
        print(f"estimation error RMS / state RMS: {errors}")
        health = "healthy" if estimated.healthy else f"NOT SUPPORTED ({estimated.reason})"
        print(f"estimator: {c.updates} updates, {c.missing_samples} missing, {c.outliers} outliers; {health}")
    print(f"wrote {out}")
    return 0


def run_estimated(
    params: PlantParams, road: RoadProfile, controller: Controller, args: argparse.Namespace, meta: dict[str, object]
) -> EstimatedRun:
    """The run with sensor model -> Kalman filter -> controller in the loop (default sensor model)."""
    from sava_ros.contract import CHANNELS
    from sava_ros.estimation.kalman import KalmanEstimator
    from sava_ros.estimation.model import MEASURED
    from sava_ros.sim.simulate import simulate_estimated

    dropped = tuple(c for c in args.drop_channels.split(",") if c)
    unknown = [c for c in dropped if c not in CHANNELS]
    if unknown:
        raise SavaError(f"--drop-channels: unknown channel {unknown[0]!r}; valid: {', '.join(CHANNELS)}")
    sensors = dropped_channels(params, dropped, seed=args.seed)
    estimator = KalmanEstimator(params, channels=tuple(c for c in MEASURED if c not in dropped))
    return simulate_estimated(
        params, road, controller, duration=args.duration, estimator=estimator, sensors=sensors, meta=meta
    )


def dropped_channels(params: PlantParams, dropped: tuple[str, ...], *, seed: int) -> SensorModel:
    """The default sensor model of a rig that lacks the ``dropped`` channels (NaN)."""
    import numpy as np

    from sava_ros.contract import CHANNELS
    from sava_ros.estimation.sensors import SensorModel

    indices = [CHANNELS.index(c) for c in dropped]

    class DroppedChannels(SensorModel):
        def measure(self, x: np.ndarray, road: tuple[float, float]) -> np.ndarray:
            y = super().measure(x, road)
            y[indices] = np.nan
            return y

    return DroppedChannels(params, seed=seed)
