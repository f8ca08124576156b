"""The valve-driver node's logic without ROS: commands through the guard to a backend, samples out.

The node only moves messages: ``/sava/valve_cmd`` -> :meth:`DriverLoop.offer_command`; its control-rate
timer -> :meth:`DriverLoop.write` then :meth:`DriverLoop.poll`, each returned array set ->
``/sava/state``; :meth:`DriverLoop.report` -> ``/diagnostics``. A :class:`HardwareError` from the
backend propagates: the node moves to its error state instead of writing blind.

Times are seconds on the host clock the backends stamp samples with (``time.time()``, ROS system time),
so that the command latency, now minus the stamp of the state a command answers, is meaningful.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np

from sava_ros.contract import JointArrays, s_from_ns
from sava_ros.hardware.base import Fault, FaultCode, ValveBackend, state_from_sample
from sava_ros.models.layout import layout_for
from sava_ros.models.params import PlantParams
from sava_ros.realtime.stats import LatencyStats
from sava_ros.safety import CommandGuard

#: Faults after which the rig's state cannot be trusted until they clear (diagnostics level "error").
SEVERE_FAULTS = frozenset({FaultCode.IO, FaultCode.SILENCE, FaultCode.VERSION})


class DriverLoop:
    """Owns the safety layer and the bookkeeping between the topics and a (opened) backend.

    ``max_samples_per_poll`` bounds the work of one poll when a backlog built up (the rest waits for
    the next poll, or overruns in the backend's own bounded queue).
    """

    def __init__(
        self,
        params: PlantParams,
        backend: ValveBackend,
        *,
        command_timeout: float,
        failsafe_areas: Sequence[float] | None = None,
        max_samples_per_poll: int = 100,
    ) -> None:
        self.params = params
        self.backend = backend
        self.layout = layout_for(params.model)
        self.guard = CommandGuard(params, command_timeout=command_timeout, failsafe_areas=failsafe_areas)
        self.latency = LatencyStats()
        self.max_samples_per_poll = max_samples_per_poll
        self.samples = 0
        self.writes = 0
        self.fault_counts: Counter[str] = Counter()
        self._new_faults: list[Fault] = []  # since the last report

    def offer_command(self, msg: JointArrays, now_s: float) -> bool:
        """A /sava/valve_cmd arrived at ``now_s``; returns whether the guard accepted it."""
        accepted = self.guard.submit_command(msg, now_s)
        if not self.guard.from_the_future(s_from_ns(msg.stamp_ns), now_s):  # refused: its latency would be < 0
            self.latency.add(now_s - s_from_ns(msg.stamp_ns))
        return accepted

    def estop(self, active: bool) -> None:
        self.guard.estop(active)

    def write(self, now_s: float) -> np.ndarray:
        """Send the areas the guard allows now (the fail-safe opening after its watchdog); returns them."""
        areas = self.guard.output(now_s)
        self.backend.write_areas(areas, now_s)
        self.writes += 1
        return areas

    def poll(self, timeout: float = 0.0) -> list[JointArrays]:
        """The /sava/state arrays of the samples that arrived (waiting up to ``timeout`` for the first)."""
        out: list[JointArrays] = []
        sample = self.backend.read_sample(timeout)
        while sample is not None:
            out.append(state_from_sample(sample, self.layout))
            if len(out) >= self.max_samples_per_poll:
                break
            sample = self.backend.read_sample(0.0)
        self.samples += len(out)
        for fault in self.backend.faults():
            self.fault_counts[fault.code.value] += 1
            self._new_faults.append(fault)
        return out

    def discard_backlog(self) -> int:
        """Drop the samples queued before the loop starts, returning how many: a device samples from its
        session on, and what it sent while the node waited for its subscribers precedes the run (no valve
        write, no command), so it must not reach /sava/state as a burst of stale periods."""
        n = 0
        while self.backend.read_sample(0.0) is not None:
            n += 1
        return n

    def report(self, now_s: float) -> tuple[str, str, dict[str, object]]:
        """(level, message, values) for /diagnostics; the faults since the previous report set the level."""
        g = self.guard.status(now_s)
        values: dict[str, object] = {
            "samples": self.samples,
            "writes": self.writes,
            **g.diagnostics(),
            **self.latency.diagnostics_ms(),
            **{f"faults_{code}": n for code, n in sorted(self.fault_counts.items())},
            **{f"backend_{k}": v for k, v in self.backend.diagnostics().items()},
        }
        new, self._new_faults = self._new_faults, []
        severe = [f for f in new if f.code in SEVERE_FAULTS]
        if severe:
            return "error", f"{severe[-1].code.value}: {severe[-1].message}", values
        problem = g.problem()
        if problem is not None and problem[0] == "error":
            return (*problem, values)
        if new:
            return "warn", f"{new[-1].code.value}: {new[-1].message}", values
        if problem is not None:
            return (*problem, values)
        return "ok", "running", values
