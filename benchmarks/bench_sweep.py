"""Benchmark of ``sava sweep``: points/s on 1 and 2 local workers, their ratio, and the engine's cost per task.

A 64-point grid (8 A_vmin ratios x 8 bulk moduli, Lyapunov case 4, white noise of DURATION s) runs into a
temporary directory on a local cluster of 1 and then 2 workers (cluster start-up and the workers' first
compiled-kernel load are outside the timing). In the same process one bare ``simulate`` call of the same
run and one in-process point (its run, the passive run and the metrics) are timed (median of REPEATS
after a warm-up). The engine's cost per task is measured directly, as the round trip of TASKS no-op
tasks (each sending a point and returning a row of the sweep's size) on the 1-worker cluster, and printed
against the bare ``simulate`` call. The machine is shared, so the share of the wall time each worker
process held a core is measured too, and the ratio is also printed at equal core share.

Run: .venv/bin/python benchmarks/bench_sweep.py   (note ``uptime`` beside the figures: the machine is shared)
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from sava_ros.control.registry import make_controller
from sava_ros.road import make_road
from sava_ros.sim.simulate import simulate
from sava_ros.studies.engine import open_engine
from sava_ros.studies.spec import RunPoint, SweepSpec, parse_spec
from sava_ros.studies.sweep import METRICS, run_batch, run_sweep

DURATION = 60.0  # s per run
REPEATS = 5
#: No-op tasks timed for the engine's round trip.
TASKS = 200
#: The issue's aim for 2 workers against 1 on the 2-core machine.
TARGET_RATIO = 1.7


def spec() -> SweepSpec:
    return parse_spec(
        {
            "base": {"road": "white-noise", "duration": DURATION, "case": "both"},
            "axes": {
                "sava.A_vmin_ratio": [0.2, 0.225, 0.25, 0.275, 0.3, 0.35, 0.4, 0.45],
                "fluid.beta": [0.5e9, 0.75e9, 1.0e9, 1.25e9, 1.5e9, 1.75e9, 2.0e9, 2.5e9],
            },
        }
    )


def median_time(fn: object) -> float:
    times = []
    for _ in range(REPEATS + 1):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return statistics.median(times[1:])


def _warm() -> int:
    """Load the compiled kernels on a worker (numba's cache), as its first point would."""
    run_batch(spec().points()[:1])
    return os.getpid()


def _echo(pt: RunPoint) -> list[dict[str, Any]]:
    """A no-op task with the sweep's traffic: a point in, a row of the same size out."""
    return [{"point": pt.index, **dict.fromkeys(METRICS, 0.0), "error": ""}]


def _cpu() -> float:
    return time.process_time()


def sweep_time(workers: int) -> tuple[float, int, float, float]:
    """Wall time [s] and tasks of the 64-point sweep on ``workers`` local workers, the round trip [s] of
    one no-op task on the same cluster, and the share of the wall time the workers had a core: below 1
    they waited for a core (other users of the machine) or for the engine."""
    s = spec()
    with open_engine(workers=workers) as engine, tempfile.TemporaryDirectory() as tmp:
        engine.client.run(_warm)
        cpu0 = engine.client.run(_cpu)
        t0 = time.perf_counter()
        outcome = run_sweep(s, Path(tmp), engine, report=False)
        elapsed = time.perf_counter() - t0
        cpu1 = engine.client.run(_cpu)
        busy = sum(cpu1[a] - cpu0[a] for a in cpu0) / (elapsed * workers)
        points = s.points()[:1] * TASKS
        list(engine.map(_echo, points))  # warm-up
        t0 = time.perf_counter()
        list(engine.map(_echo, points))
        per_task = (time.perf_counter() - t0) / TASKS
    assert len(outcome.frame) == 64 and (outcome.frame["error"] == "").all()
    return elapsed, outcome.tasks, per_task, busy


def main() -> int:
    pt = spec().points()[0]
    params = pt.plant()
    road = make_road(pt.road, speed_kmh=pt.speed_kmh, duration=pt.duration, seed=pt.seed)
    bare = median_time(lambda: simulate(params, road, make_controller("lyapunov", params, "both"), duration=DURATION))
    point = median_time(lambda: run_batch([pt]))
    n = len(spec().points())
    one, tasks1, task_cost, busy1 = sweep_time(1)
    two, tasks2, _, busy2 = sweep_time(2)
    pps1, pps2 = n / one, n / two
    print(f"bare simulate ({DURATION:g} s white noise, Lyapunov case 4, lumped): {bare * 1e3:.1f} ms")
    print(f"one point in-process (run + passive run + metrics): {point * 1e3:.1f} ms")
    print(f"1 worker : {pps1:.2f} points/s ({one:.2f} s, {tasks1} tasks, worker on a core {busy1:.0%} of the time)")
    print(f"2 workers: {pps2:.2f} points/s ({two:.2f} s, {tasks2} tasks, workers on a core {busy2:.0%} of the time)")
    print(f"ratio 2/1 workers: {pps2 / pps1:.2f}x (aim >= {TARGET_RATIO}x)")
    print(
        f"engine round trip per task ({TASKS} no-op tasks, 1 worker): {task_cost * 1e3:.2f} ms = "
        f"{task_cost / bare:.3f} bare simulate calls; per point with batches of {n // tasks1}: "
        f"{task_cost / (n // tasks1) * 1e3:.2f} ms"
    )
    print(
        f"ratio at equal core share (points per second a worker held a core): {(pps2 / busy2) / (pps1 / busy1):.2f}x"
        " -- what the ratio would be on cores no one else uses"
    )
    print(f"load: {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
