"""``sava simulate``: one offline run of the plant with a controller on a road, written to CSV or NPZ."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sava_ros.control.base import Case
from sava_ros.control.registry import CONTROLLERS, make_controller
from sava_ros.errors import SavaError
from sava_ros.models.layout import ModelKind
from sava_ros.models.params import PlantParams, load_params
from sava_ros.road import make_road, road_specs
from sava_ros.sim.simulate import simulate


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared by every command that sets up one run (simulate, graph)."""
    p.add_argument(
        "--model",
        choices=[m.value for m in ModelKind],
        default="lumped",
        help="lumped: TEST 1 occupant mass; iso: TEST 2 two-mass human (default lumped)",
    )
    p.add_argument("--road", default="swell", help=f"road profile: {', '.join(road_specs())} (default swell)")
    p.add_argument("--speed-kmh", type=float, default=50.0, help="vehicle speed [km/h] (default 50)")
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
    p.add_argument("--duration", type=float, default=5.0, help="simulated time [s] (default 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of random roads (default 0)")
    p.add_argument("--params", type=Path, default=None, help="YAML file overriding plant parameters")


def params_from_args(args: argparse.Namespace) -> PlantParams:
    base = load_params(args.params) if args.params else PlantParams()
    return base.replace(model=ModelKind(args.model))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run one offline simulation and write its time series",
        description="Simulate the quarter car + seat with the chosen controller on a road.",
    )
    add_run_arguments(p)
    p.add_argument("--out", type=Path, default=Path("run.csv"), help="output .csv or .npz (default run.csv)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    road = make_road(args.road, speed_kmh=args.speed_kmh, duration=args.duration, seed=args.seed)
    controller = make_controller(args.controller, params, args.case)
    result = simulate(
        params,
        road,
        controller,
        duration=args.duration,
        progress=not args.no_progress and args.duration >= 20.0,
        meta={"seed": args.seed, "speed_kmh": args.speed_kmh},
    )
    out: Path = args.out
    if out.suffix not in (".csv", ".npz"):
        raise SavaError(f"--out must end in .csv or .npz, got {out.name!r}")
    if not out.parent.exists():
        raise SavaError(f"output directory {out.parent} does not exist; create it first")
    result.to_npz(out) if out.suffix == ".npz" else result.to_csv(out)
    a = result.seat_acceleration
    u1, u2 = result.stroke_usage()
    print(
        f"{args.model} {args.road} case={args.case} controller={controller.name}: "
        f"{len(result.t)} steps, seat acceleration peak {np.max(np.abs(a)):.3f} m/s^2, "
        f"RMS {np.sqrt(np.mean(a**2)):.3f} m/s^2; stroke used seat {100 * u1:.0f} %, "
        f"suspension {100 * u2:.0f} %{'  (RATTLE SPACE EXCEEDED)' if max(u1, u2) > 1 else ''}"
    )
    print(f"wrote {out}")
    return 0
