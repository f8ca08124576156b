"""Benchmark of the node graph (no recording): lockstep steps per second in separate processes and in one
process, and in realtime mode at 500 Hz and 1 kHz control the state-to-command latency p50/p99/max and the
deadline-miss rate. The baseline of the same run is the offline simulator (``simulate``) on the same
problem: the lockstep rows print how many times slower than the compiled loop the graph is.

Run: .venv/bin/python benchmarks/bench_graph.py [--duration S]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from sava_ros.control import make_controller
from sava_ros.graph.runner import GraphConfig, run_graph
from sava_ros.models.params import PlantParams
from sava_ros.road import make_road
from sava_ros.runconfig import ControllerRunConfig, PlantRunConfig, RoadRunConfig
from sava_ros.sim.simulate import simulate


def config(mode: str, duration: float, rate_hz: float) -> GraphConfig:
    base = PlantParams()
    params = base.replace(
        integration=dataclasses.replace(
            base.integration, control_rate_hz=rate_hz, substeps=max(1, round(10 * 1000 / rate_hz))
        )
    )
    return GraphConfig(
        params=params,
        plant=PlantRunConfig(mode=mode, duration=duration),
        controller=ControllerRunConfig(mode=mode),
        road=RoadRunConfig(mode=mode, road="white-noise", duration=duration, rate_hz=rate_hz),
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds per run")
    args = ap.parse_args()
    p = PlantParams()
    road = make_road("white-noise", duration=args.duration)
    ctrl = make_controller("lyapunov", p, "both")
    simulate(p, road, ctrl, duration=args.duration)
    t0 = time.perf_counter()
    simulate(p, road, ctrl, duration=args.duration)
    offline = round(args.duration * 1000) / (time.perf_counter() - t0)
    print(f"baseline: offline simulate, {offline:,.0f} steps/s")
    quiet = lambda line: None  # noqa: E731
    for label, single in (("lockstep, separate processes", False), ("lockstep, one process", True)):
        s = run_graph(config("lockstep", args.duration, 1000.0), sink=quiet, single_process=single)
        print(
            f"{label:32s} {s['steps_per_s']:8.0f} steps/s  (offline is {offline / s['steps_per_s']:,.0f}x faster); "
            f"round trip p50 {s['latency_p50_ms']} ms p99 {s['latency_p99_ms']} ms"
        )
    for rate in (500.0, 1000.0):
        s = run_graph(config("realtime", args.duration, rate), sink=quiet)
        print(
            f"realtime {rate:6.0f} Hz: latency p50 {s['latency_p50_ms']} ms, p99 {s['latency_p99_ms']} ms, "
            f"max {s['latency_max_ms']} ms; deadline misses {s['deadline_misses']} of {s['steps']} "
            f"({100 * s['deadline_miss_rate']:.2f} %); commands {s['commands_accepted']}"
        )


if __name__ == "__main__":
    main()
