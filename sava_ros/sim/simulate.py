"""The offline simulation loop: road samples in, controller in the loop, a :class:`SimResult` out.

A controller whose law is compiled (every built-in one) runs inside the compiled loop; any other object
with ``compute(t, x)`` runs in a Python loop over the same stepping kernel. Both give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from sava_ros.contract import CHANNELS
from sava_ros.control import laws as L
from sava_ros.control.base import Controller, FixedValves
from sava_ros.errors import SimulationError
from sava_ros.estimation.kalman import EstimatorCounters, EstimatorParams, KalmanEstimator
from sava_ros.estimation.sensors import SensorModel
from sava_ros.models.layout import ModelKind
from sava_ros.models.params import PlantParams
from sava_ros.plant import kernels as K
from sava_ros.plant.step import advance, body_velocities, initial_state, pack
from sava_ros.progress import Bar, progress_bar
from sava_ros.road.base import RoadProfile
from sava_ros.sim.result import SimResult

#: Control periods per compiled chunk (one progress-bar tick).
CHUNK = 1000


@njit(cache=True)
def _run_compiled(
    x: np.ndarray,
    road: np.ndarray,
    p: np.ndarray,
    g: np.ndarray,
    iso: bool,
    k0: int,
    k1: int,
    xs: np.ndarray,
    cmds: np.ndarray,
) -> bool:
    """Periods k0..k1-1 in place; returns False as soon as the state turns non-finite."""
    vel = np.empty(3)
    out = np.empty(2)
    n = x.shape[0]
    for k in range(k0, k1):
        for i in range(n):
            xs[k, i] = x[i]
        body_velocities(x, p, iso, vel)
        L.evaluate_law(x, vel, g, out)
        cmds[k, 0] = out[0]
        cmds[k, 1] = out[1]
        if iso:
            K.advance_iso(x, out[0], out[1], road[k, 0], road[k, 1], p)
        else:
            K.advance_lumped(x, out[0], out[1], road[k, 0], road[k, 1], p)
        for i in range(n):
            if not np.isfinite(x[i]):
                return False
    return True


def road_samples(road: RoadProfile, t: np.ndarray) -> np.ndarray:
    """(N, 2) array of (x_d, x'_d) at the control instants."""
    return np.column_stack([np.asarray(road.displacement(t), dtype=float), np.asarray(road.velocity(t), dtype=float)])


def _setup(
    params: PlantParams, road: RoadProfile, duration: float, x0: np.ndarray | None
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """What every simulation loop starts from: period count, control instants [s], the road sample of
    each instant (checked finite) and the initial state."""
    it = params.integration
    n = it.periods(duration)
    t = np.arange(n) * it.dt
    rs = np.ascontiguousarray(road_samples(road, t))
    if not np.all(np.isfinite(rs)):
        raise SimulationError(f"road {road.name!r} gave non-finite samples")
    return n, t, rs, initial_state(params) if x0 is None else np.array(x0, dtype=float)


def simulate(
    params: PlantParams,
    road: RoadProfile,
    controller: Controller | None = None,
    *,
    duration: float,
    x0: np.ndarray | None = None,
    progress: bool = False,
    meta: dict[str, Any] | None = None,
) -> SimResult:
    """Simulate ``duration`` seconds; the controller (default: valves fixed passive) runs each period."""
    n, t, rs, x = _setup(params, road, duration, x0)
    controller = controller if controller is not None else FixedValves(params)
    xs = np.empty((n, x.size))
    cmds = np.empty((n, 2))
    bar = _progress(n, progress)
    gains = getattr(controller, "gains", None)
    if gains is not None and getattr(controller, "params", None) == params:
        p = pack(params)
        iso = params.model is ModelKind.ISO
        for k0 in range(0, n, CHUNK):
            k1 = min(n, k0 + CHUNK)
            if not _run_compiled(x, rs, p, gains, iso, k0, k1, xs, cmds):
                raise SimulationError(f"the state became non-finite near t = {k1 * params.integration.dt:.3f} s")
            bar.update(k1 - k0)
    else:
        for k in range(n):
            xs[k] = x
            cmds[k] = controller.compute(float(t[k]), x)
            x = advance(x, cmds[k], (rs[k, 0], rs[k, 1]), params)
            if k % CHUNK == 0:
                bar.update(min(CHUNK, n - k))
    bar.close()
    info = {
        "road": road.name,
        "controller": getattr(controller, "name", type(controller).__name__),
        "case": str(getattr(getattr(controller, "case", None), "value", "")),
        "duration": duration,
    }
    info.update(meta or {})
    return SimResult(params=params, t=t, x=xs, cmd=cmds, road=rs, meta=info)


def _progress(total: int, enabled: bool) -> Bar:
    # enabled: when someone watches (a terminal); a log file gets no bar
    return progress_bar(total, desc="simulate", unit="step", enabled=None if enabled else False)


@dataclass(frozen=True)
class EstimatedRun:
    """An offline run with the estimator in the loop: the plant's result plus what the controller saw.

    ``x_hat[k]`` / ``std[k]`` are the estimate (and its steady-state standard deviation) the controller
    used at t_k, full layout vectors like ``result.x[k]``; ``samples[k]`` the rig's sample (CHANNELS order).
    """

    result: SimResult
    x_hat: np.ndarray  # (N, layout.size)
    std: np.ndarray  # (N, layout.size)
    samples: np.ndarray  # (N, len(CHANNELS))
    counters: EstimatorCounters
    healthy: bool = True  # the estimator's health after the last update
    reason: str = ""

    def error_rms_ratio(self, skip: float = 0.0) -> dict[str, float]:
        """RMS of the estimation error of every state of the paper's X over its own RMS (after ``skip`` s)."""
        lay = self.result.layout
        keep = self.result.t >= skip
        err = self.x_hat[keep] - self.result.x[keep]
        out = {}
        for k, name in enumerate(lay.names[: lay.n_paper]):
            own = float(np.sqrt(np.mean(self.result.x[keep, k] ** 2)))
            out[name] = float(np.sqrt(np.mean(err[:, k] ** 2))) / own if own > 0 else float("nan")
        return out


def simulate_estimated(
    params: PlantParams,
    road: RoadProfile,
    controller: Controller,
    *,
    duration: float,
    estimator: KalmanEstimator | None = None,
    sensors: SensorModel | None = None,
    x0: np.ndarray | None = None,
    meta: dict[str, Any] | None = None,
) -> EstimatedRun:
    """Sensor model -> estimator -> controller -> plant, one control period at a time (a Python loop).

    Each period: the sensor model turns the true state x_k into the rig's sample (noise, bias, latency);
    the estimator updates with it and the areas held over the period that just ended; the controller
    computes the command from the estimate; the plant advances with it. Defaults: the default sensor
    model (seed 0) and a filter tuned with the same sensor parameters.
    """
    n, t, rs, x = _setup(params, road, duration, x0)
    sensors = SensorModel(params) if sensors is None else sensors
    estimator = KalmanEstimator(params, EstimatorParams(sensors=sensors.sensors)) if estimator is None else estimator
    estimator.warm_up()
    lay = estimator.layout
    xs, xh, sd = np.empty((n, x.size)), np.empty((n, x.size)), np.empty((n, x.size))
    ys = np.empty((n, len(CHANNELS)))
    cmds = np.empty((n, 2))
    held = np.array([x[lay.av1], x[lay.av2]])
    for k in range(n):
        xs[k] = x
        road_k = (float(rs[k, 0]), float(rs[k, 1]))
        ys[k] = sensors.measure(x, road_k)
        xh[k], sd[k] = estimator.update(float(t[k]), ys[k], held)
        cmds[k] = controller.compute(float(t[k]), xh[k])
        x = advance(x, cmds[k], road_k, params)
        held = cmds[k]
    info = {
        "road": road.name,
        "controller": getattr(controller, "name", type(controller).__name__),
        "case": str(getattr(getattr(controller, "case", None), "value", "")),
        "duration": duration,
        "estimator": "kalman",
    }
    info.update(meta or {})
    result = SimResult(params=params, t=t, x=xs, cmd=cmds, road=rs, meta=info)
    return EstimatedRun(
        result=result,
        x_hat=xh,
        std=sd,
        samples=ys,
        counters=estimator.counters,
        healthy=estimator.healthy,
        reason=estimator.reason,
    )
