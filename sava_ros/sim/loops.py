"""The plant and controller node logic without ROS: what each waits for, when it steps, what it reports.

The nodes only move messages between these objects and the topics, so the lockstep sequencing, the
watchdog and the latency bookkeeping are plain Python that tests drive directly.

Lockstep (sim time): the plant publishes the state of period k (time t_k) and steps only when it holds
the road sample and the valve command stamped t_k; the result equals the offline ``simulate`` exactly.
Realtime (wall clock): the plant steps on its own timer with the latest command (zero-order hold) and the
latest road sample; the command passes through the safety layer, whose watchdog sends the valves to the
fail-safe opening when commands stop.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from sava_ros.contract import JointArrays, ns_from_s, pack_state, s_from_ns
from sava_ros.control.base import Controller
from sava_ros.errors import ParameterError
from sava_ros.models.layout import StateLayout, layout_for
from sava_ros.models.params import PlantParams
from sava_ros.safety import CommandGuard, GuardStatus
from sava_ros.sim.step import Plant

#: Latency samples kept for the percentiles (a ring buffer: memory stays flat on long runs).
LATENCY_WINDOW = 20_000


class Mode(StrEnum):
    LOCKSTEP = "lockstep"
    REALTIME = "realtime"


class LatencyStats:
    """State-to-command latency [s] over the last LATENCY_WINDOW commands, plus counters."""

    def __init__(self) -> None:
        self._buf = np.zeros(LATENCY_WINDOW)
        self._n = 0

    def add(self, latency_s: float) -> None:
        self._buf[self._n % LATENCY_WINDOW] = latency_s
        self._n += 1

    @property
    def count(self) -> int:
        return self._n

    def percentiles(self) -> dict[str, float]:
        """p50, p99 and max [s]; NaN before the first sample."""
        if self._n == 0:
            return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
        data = self._buf[: min(self._n, LATENCY_WINDOW)]
        p50, p99 = np.percentile(data, [50, 99])
        return {"p50": float(p50), "p99": float(p99), "max": float(np.max(data))}


@dataclass
class PlantCounters:
    steps: int = 0
    deadline_misses: int = 0
    stale_commands: int = 0  # lockstep: commands stamped for another period, ignored


class PlantLoop:
    """Owns the plant, its safety layer and the period bookkeeping of the plant node."""

    def __init__(self, params: PlantParams, *, mode: Mode | str, duration: float, command_timeout: float,
                 x0: np.ndarray | None = None) -> None:
        if not duration > 0:
            raise ParameterError("duration", f"must be > 0 s, got {duration!r}")
        self.mode = Mode(mode)
        self.params = params
        self.plant = Plant(params, x0)
        self.guard = CommandGuard(params, command_timeout=command_timeout)
        self.n_steps = round(duration * params.integration.control_rate_hz)
        self.latency = LatencyStats()
        self.counters = PlantCounters()
        self._road: tuple[int, tuple[float, float]] | None = None  # (stamp_ns, sample)
        self._cmd_stamp_ns: int | None = None

    @property
    def layout(self) -> StateLayout:
        return layout_for(self.params.model)

    @property
    def t(self) -> float:
        return self.plant.t

    @property
    def t_ns(self) -> int:
        return ns_from_s(self.plant.t)

    @property
    def done(self) -> bool:
        return self.counters.steps >= self.n_steps

    def road_sample(self) -> tuple[float, float]:
        return self._road[1] if self._road is not None else (0.0, 0.0)

    def state_message(self) -> JointArrays:
        """/sava/state of the current period (stamp t_k)."""
        return pack_state(self.params, self.plant.x, self.road_sample(), self.t_ns)

    def offer_road(self, stamp_ns: int, sample: tuple[float, float]) -> None:
        if self.mode is Mode.REALTIME or stamp_ns == self.t_ns:
            self._road = (stamp_ns, sample)

    def offer_command(self, stamp_ns: int, areas: np.ndarray, now_s: float) -> bool:
        """A command answering the state stamped ``stamp_ns`` arrived at ``now_s`` (plant clock)."""
        if self.mode is Mode.LOCKSTEP and stamp_ns != self.t_ns:
            self.counters.stale_commands += 1
            return False
        accepted = self.guard.submit(areas, now_s)
        self.latency.add(now_s - s_from_ns(stamp_ns))
        if accepted:
            self._cmd_stamp_ns = stamp_ns
        return accepted

    def ready(self) -> bool:
        """Lockstep: the road sample and an accepted command for the current period are in."""
        return (not self.done and self._road is not None and self._road[0] == self.t_ns
                and self._cmd_stamp_ns == self.t_ns)

    def step(self, now_s: float | None = None) -> np.ndarray:
        """Advance one period with the valves the safety layer allows now; returns the areas applied."""
        clock = self.t if now_s is None else now_s
        areas = self.guard.output(clock)
        self.plant.advance(areas, self.road_sample())
        self.counters.steps += 1
        return areas

    def guard_status(self, now_s: float | None = None) -> GuardStatus:
        return self.guard.status(self.t if now_s is None else now_s)


class ControllerLoop:
    """The controller node's logic: the latest state, its age check, the command to publish."""

    def __init__(self, controller: Controller, layout: StateLayout, *, max_state_age: float) -> None:
        if not max_state_age > 0:
            raise ParameterError("max_state_age", f"must be > 0 s, got {max_state_age!r}")
        self.controller = controller
        self.layout = layout
        self.max_state_age = max_state_age
        self._x: np.ndarray | None = None
        self._stamp_ns = 0
        self._received_s = 0.0
        self.commands = 0
        self.stale_skips = 0

    def offer_state(self, x: np.ndarray, stamp_ns: int, now_s: float) -> None:
        self._x = x
        self._stamp_ns = stamp_ns
        self._received_s = now_s

    def state_age(self, now_s: float) -> float:
        return float("inf") if self._x is None else now_s - self._received_s

    def command(self, now_s: float) -> tuple[np.ndarray, int] | None:
        """(areas, stamp of the answered state), or None when there is no state or it is stale."""
        if self._x is None:
            return None
        if self.state_age(now_s) > self.max_state_age:
            self.stale_skips += 1
            return None
        self.commands += 1
        return self.controller.compute(s_from_ns(self._stamp_ns), self._x), self._stamp_ns
