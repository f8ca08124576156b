"""Benchmark of the plant integrator: 10 s of TEST 1 on the swell and on the white-noise road.

Prints the wall time and real-time factor of ``simulate`` (valves held passive, the compiled loop) and the
ratio against ``scipy.integrate.solve_ivp`` (LSODA, Radau) run in the same process on the same ODE at
matched accuracy. Accuracy = max |x_s - x_s,ref| on the 1 kHz grid relative to max |x_s,ref|, against a
reference from our scheme at 1 us steps, over the first IVP_HORIZON seconds (swell inside it). solve_ivp
gets a compiled right-hand side (numba) so that the
comparison is about the method, not Python overhead; for each solver the loosest rtol in a decade sweep
whose error is no worse than ours is timed.

Run: .venv/bin/python benchmarks/bench_core.py
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from sava_ros.control.base import FixedValves
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams
from sava_ros.plant import kernels as K
from sava_ros.plant.step import initial_state, pack
from sava_ros.road import make_road
from sava_ros.sim.result import SimResult
from sava_ros.sim.simulate import simulate

DURATION = 10.0
#: solve_ivp is timed on the first IVP_HORIZON seconds only (it is far slower); ratios are per simulated second.
IVP_HORIZON = 2.0
REPEATS = 5


@njit(cache=True)
def rhs_lumped(x: np.ndarray, xd: float, p: np.ndarray, a1: float, a2: float) -> np.ndarray:
    """Continuous-time TEST 1 right-hand side (Eqs. 1-4) with the valve areas fixed."""
    dx = np.zeros(8)
    acc = np.empty(3)
    K.lumped_accelerations(x, xd, p, acc)
    dx[0], dx[1], dx[2] = x[3], x[4], x[5]
    dx[3], dx[4], dx[5] = acc[0], acc[1], acc[2]
    q1 = p[K.P_CQ1] * a1 * math.copysign(math.sqrt(abs(x[6])), x[6])
    q2 = p[K.P_CQ2] * a2 * math.copysign(math.sqrt(abs(x[7])), x[7])
    dx[6] = p[K.P_AL1] * (p[K.P_AP1] * (x[3] - x[4]) - q1)
    dx[7] = p[K.P_AL2] * (p[K.P_AP2] * (x[4] - x[5]) - q2)
    return dx


def best_time(fn: Callable[[], object], repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bench_road(road_name: str, params: PlantParams) -> None:
    areas = hyd.passive_areas(params)
    p = pack(params)
    ref_params = params.replace(integration=dataclasses.replace(params.integration, substeps=1000))
    road = make_road(road_name, duration=DURATION, seed=1)

    def ours() -> SimResult:
        return simulate(params, road, FixedValves(params), duration=DURATION)

    ours()  # warm-up (compilation)
    t_ours = best_time(ours)
    r = ours()
    ref = simulate(ref_params, road, FixedValves(ref_params), duration=DURATION)
    keep = r.t <= IVP_HORIZON
    t_eval = r.t[keep]
    ref_xs = ref["x_s"][keep]
    scale = np.max(np.abs(ref_xs))
    err_ours = np.max(np.abs(r["x_s"][keep] - ref_xs)) / scale
    print(
        f"{road_name:12s} {'sava (compiled)':16s} {1e3 * t_ours:10.2f} {DURATION / t_ours:12.0f} "
        f"{err_ours:11.2e} {1.0:8.1f}"
    )
    x0 = initial_state(params)[:8]

    def f(t: float, x: np.ndarray) -> np.ndarray:
        return rhs_lumped(x, float(road.displacement(t)), p, areas[0], areas[1])

    for method in ("LSODA", "Radau"):
        chosen = None
        for rtol in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
            t0 = time.perf_counter()
            # max_step: without it LSODA steps over the swell, which starts after 0.2 s of flat road
            sol = solve_ivp(
                f,
                (0.0, t_eval[-1]),
                x0,
                method=method,
                t_eval=t_eval,
                rtol=rtol,
                atol=rtol * np.array([1e-2] * 3 + [1e-1] * 3 + [1e5] * 2),
                max_step=0.01,
            )
            wall = time.perf_counter() - t0
            if not sol.success:
                continue
            err = np.max(np.abs(sol.y[1] - ref_xs)) / scale
            if err <= err_ours:
                chosen = (rtol, wall, err)
                break
        if chosen is None:
            print(f"{road_name:12s} {method:16s} did not reach the accuracy of ours within rtol 1e-8")
            continue
        rtol, wall, err = chosen
        per_s = wall / IVP_HORIZON
        print(
            f"{road_name:12s} {method + f' rtol={rtol:.0e}':16s} {1e3 * per_s * DURATION:10.1f} "
            f"{1 / per_s:12.1f} {err:11.2e} {per_s * DURATION / t_ours:8.0f}"
        )


def main() -> None:
    params = PlantParams()
    print(f"10 s of TEST 1, valves passive; solve_ivp rows extrapolated from {IVP_HORIZON} s (wall per 10 s)")
    print(f"{'road':12s} {'solver':16s} {'wall [ms]':>10s} {'x real time':>12s} {'rel. error':>11s} {'ratio':>8s}")
    for road_name in ("swell", "white-noise"):
        bench_road(road_name, params)


if __name__ == "__main__":
    main()
