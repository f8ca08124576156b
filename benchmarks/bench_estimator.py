"""Benchmark of one estimator update against one plant step, in the same run.

The budget is 20 us per update (1 kHz loop, issue 11). Samples are recorded once from a closed-loop swell
run (default sensor model, Lyapunov law, case 4), then fed to a fresh estimator in a timed loop, so the
timing covers exactly what a node calls: ``estimator.update(t, y, valve_areas)`` with all channels
present and the valves switching between cached patterns. The baseline is ``Plant.advance`` (one control
period of the nonlinear plant, 10 substeps) timed the same way. Machine load (``uptime``) is printed,
since the machine may be shared.

Run: .venv/bin/python benchmarks/bench_estimator.py
"""

from __future__ import annotations

import os
import subprocess
import time

import numpy as np

from sava_ros.control.registry import make_controller
from sava_ros.estimation.kalman import KalmanEstimator
from sava_ros.models.params import PlantParams
from sava_ros.plant.step import Plant
from sava_ros.road import make_road
from sava_ros.sim.simulate import simulate_estimated

DURATION = 2.0
REPEATS = 5
BUDGET_US = 20.0


def best_per_call(fn, n: int) -> float:  # type: ignore[no-untyped-def]
    """Best of REPEATS runs of ``fn(k)`` for k in range(n), per call [us]."""
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def main() -> None:
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    params = PlantParams()
    road = make_road("swell", duration=DURATION)
    run = simulate_estimated(params, road, make_controller("lyapunov", params, "both"), duration=DURATION)
    n = len(run.result.t)
    held = np.vstack([run.result.x[0, [8, 9]], run.result.cmd[:-1]])
    est = KalmanEstimator(params)
    est.warm_up()
    t, ys = run.result.t, run.samples

    def update(k: int) -> None:
        if k == 0:
            est.reset()
        est.update(float(t[k]), ys[k], held[k])

    plant = Plant(params)
    samples = [road.sample(float(tk)) for tk in t]

    def step(k: int) -> None:
        plant.advance(run.result.cmd[k], samples[k])

    update(0)
    step(0)  # compile / warm caches
    us_est = best_per_call(update, n)
    us_plant = best_per_call(step, n)
    print(f"load: {load} ({os.cpu_count()} CPUs)")
    print(f"estimator update: {us_est:.1f} us per call (budget {BUDGET_US:.0f} us), {n} calls x {REPEATS}")
    print(f"baseline Plant.advance: {us_plant:.1f} us per call; ratio {us_est / us_plant:.2f}")
    print(f"Riccati patterns solved: {est.counters.patterns_solved}")
    print("PASS" if us_est <= BUDGET_US else "OVER BUDGET")


if __name__ == "__main__":
    main()
