"""The core's plant behind the backend interface: a rig simulator for bench-less testing.

``SimBackend`` owns a :class:`~sava_ros.plant.step.Plant` and a road and advances the plant by one control
period on every :meth:`write_areas` (lockstep with the driver: deterministic, never late). Its samples
hold only what a rig measures (strokes, stroke rates, dP, accelerations of seat/sprung/unsprung and,
optionally, valve area feedback), seen through :class:`~sava_ros.estimation.sensors.SensorModel`:
``sensor_model="ideal"`` (exact channels, the default) or ``"rig"`` (noise, bias, LVDT steps, one sample
of latency), plus optional per-channel white noise, so a driver, an estimator and a controller see on
the bench what they will see on the rig.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from collections.abc import Mapping

import numpy as np

from sava_ros.contract import ns_from_s
from sava_ros.errors import ParameterError
from sava_ros.estimation.sensors import SensorModel, ideal_channels
from sava_ros.files import quote
from sava_ros.hardware.base import CHANNELS, BackendBase, Fault, Sample
from sava_ros.hardware.errors import HardwareError
from sava_ros.hardware.options import SENSOR_MODELS, SimOptions
from sava_ros.models.params import PlantParams
from sava_ros.plant.step import Plant
from sava_ros.road import make_road
from sava_ros.road.base import RoadProfile


class SimBackend(BackendBase):
    """A simulated rig: ``write_areas`` steps the plant one control period, ``read_sample`` returns it.

    ``road`` is a :func:`~sava_ros.road.make_road` spec (or a built profile); ``noise`` maps channel names
    (:data:`~sava_ros.hardware.base.CHANNELS`) to the standard deviation of white sensor noise in the
    channel's unit; ``valve_feedback=False`` models valves without position feedback (NaN areas).
    Defaults are those of :class:`~sava_ros.hardware.options.SimOptions`.
    """

    def __init__(
        self,
        params: PlantParams | None = None,
        *,
        road: str | RoadProfile = SimOptions.road,
        speed_kmh: float = SimOptions.speed_kmh,
        duration: float = SimOptions.duration,
        seed: int = SimOptions.seed,
        noise: Mapping[str, float] | None = None,
        valve_feedback: bool = SimOptions.valve_feedback,
        sensor_model: str = SimOptions.sensor_model,
        x0: np.ndarray | None = None,
    ) -> None:
        self.params = PlantParams() if params is None else params
        self.road = (
            make_road(road, speed_kmh=speed_kmh, duration=duration, seed=seed) if isinstance(road, str) else road
        )
        self._noise_std = np.zeros(len(CHANNELS))
        for name, std in (noise or {}).items():
            if name not in CHANNELS:
                raise ParameterError(f"noise.{name}", f"unknown channel; valid: {', '.join(CHANNELS)}")
            if not (np.isfinite(std) and std >= 0):
                raise ParameterError(f"noise.{name}", f"must be a finite standard deviation >= 0, got {quote(std)}")
            self._noise_std[CHANNELS.index(name)] = std
        if sensor_model not in SENSOR_MODELS:
            raise ParameterError(
                "sensor_model", f"must be one of {', '.join(SENSOR_MODELS)}, got {quote(sensor_model)}"
            )
        sensors = dataclasses.replace(SENSOR_MODELS[sensor_model], valve_feedback=valve_feedback)
        self.sensors = SensorModel(self.params, sensors, seed=seed, extra_noise=self._noise_std)
        self._x0 = x0
        self.plant = Plant(self.params, x0)
        self._queue: deque[Sample] = deque()
        self._open = False

    def open(self) -> None:
        """Restart the simulated rig at its initial state and queue the sample of t = 0."""
        self.plant = Plant(self.params, self._x0)
        self.sensors.reset()
        self._queue.clear()
        self._open = True
        self._queue.append(self._measure())

    def close(self) -> None:
        self._open = False
        self._queue.clear()

    def write_areas(self, areas: np.ndarray, t: float) -> None:
        """Hold ``areas`` over one control period and queue the sample at its end (``t`` is not used:
        the plant keeps its own time, ``plant.t``)."""
        if not self._open:
            raise HardwareError("SimBackend is not open; call open() or use it as a context manager")
        self.plant.advance(areas, self.road.sample(self.plant.t))
        self._queue.append(self._measure())

    def read_sample(self, timeout: float) -> Sample | None:
        """The oldest unread sample, or None at once (the simulation produces samples only on writes)."""
        return self._queue.popleft() if self._queue else None

    def faults(self) -> list[Fault]:
        return []  # the simulated rig is healthy; the fake serial device simulates faults

    def diagnostics(self) -> dict[str, str]:
        return {
            "backend": "sim",
            "model": str(self.params.model),
            "road": self.road.name,
            "steps": str(self.plant.step_index),
            "sim_time_s": f"{self.plant.t:.6f}",
        }

    def channels(self) -> np.ndarray:
        """The exact (len(CHANNELS),) measurement of the current plant state (no sensor model)."""
        return ideal_channels(
            self.params,
            self.plant.x,
            self.road.sample(self.plant.t),
            valve_feedback=self.sensors.sensors.valve_feedback,
        )

    def _measure(self) -> Sample:
        values = self.sensors.measure(self.plant.x, self.road.sample(self.plant.t))
        return Sample.from_channels(
            values,
            t_device_ns=ns_from_s(self.plant.t),
            t_host_ns=time.time_ns(),
            seq=self.plant.step_index,
            cmd_seq=self.plant.step_index or None,
        )
