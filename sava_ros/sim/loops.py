"""The plant and controller node logic without ROS: what each waits for, when it steps, what it reports.

The nodes only move messages between these objects and the topics, so the lockstep sequencing, the
watchdog and the latency bookkeeping are plain Python that tests drive directly.

Lockstep (sim time): the plant publishes the state of period k (time t_k) and steps only when it holds
the road sample and the valve command stamped t_k; the result equals the offline ``simulate`` exactly.
Realtime (wall clock): the plant steps on its own timer with the latest command (zero-order hold) and the
latest road sample; the command passes through the safety layer, whose watchdog sends the valves to the
fail-safe opening when commands stop. A road node cannot be made safe that way: when no road sample
arrived for ``road_timeout`` the plant keeps the last one (zero-order hold), counts every such period in
``road_stale_steps`` and says so in its diagnostics, so a run with a dead road is never taken for a
good one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sava_ros.contract import JointArrays, Mode, StateWriter, ns_from_s, pack_state, s_from_ns
from sava_ros.control.base import Controller
from sava_ros.errors import ControlError, ParameterError
from sava_ros.files import quote
from sava_ros.models.layout import StateLayout, layout_for
from sava_ros.models.params import PlantParams
from sava_ros.plant.step import Plant
from sava_ros.realtime.stats import LatencyStats
from sava_ros.safety import CommandGuard, GuardStatus

#: Realtime: most missed periods integrated in one tick before the plant stops catching up.
MAX_CATCH_UP = 50
#: Lockstep: most road samples held ahead of the current period (bounded memory).
ROAD_AHEAD_LIMIT = 10_000


@dataclass
class PlantCounters:
    steps: int = 0
    deadline_misses: int = 0
    stale_commands: int = 0  # lockstep: commands stamped for another period, ignored
    road_stale_steps: int = 0  # realtime: periods stepped on a road sample older than road_timeout (or none)
    periods_with_command: int = 0  # realtime: the previous state's command was in by the next tick
    periods_without_command: int = 0  # realtime: ... it was not (the valves held the older command)


class PlantLoop:
    """Owns the plant, its safety layer and the period bookkeeping of the plant node."""

    def __init__(
        self,
        params: PlantParams,
        *,
        mode: Mode | str,
        duration: float,
        command_timeout: float,
        road_timeout: float = 0.1,
        x0: np.ndarray | None = None,
    ) -> None:
        if not road_timeout > 0:
            raise ParameterError("road_timeout", f"must be > 0 s, got {quote(road_timeout)}")
        self.road_timeout = road_timeout
        self.mode = Mode(mode)
        self.params = params
        self.plant = Plant(params, x0)
        self.guard = CommandGuard(params, command_timeout=command_timeout)
        self.n_steps = params.integration.periods(duration)
        self.latency = LatencyStats()
        self.counters = PlantCounters()
        self._road: tuple[float, float] | None = None  # the sample the current period uses
        self._road_at: float | None = None  # realtime: when (guard clock) the newest sample arrived
        self._first_step_at: float | None = None  # realtime: the first sample gets road_timeout from here
        self._road_ahead: dict[int, tuple[float, float]] = {}  # lockstep: samples by stamp, read ahead
        self._cmd_stamp_ns: int | None = None
        self._state_stamp_ns: int | None = None  # realtime: stamp of the last state published
        self._last_due = 0  # realtime: periods due at the previous tick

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
        if self.mode is Mode.LOCKSTEP:
            return self._road_ahead.get(self.t_ns, (0.0, 0.0))
        return self._road if self._road is not None else (0.0, 0.0)

    def state_message(self, stamp_ns: int | None = None) -> JointArrays:
        """/sava/state of the current period, stamped t_k (lockstep) or ``stamp_ns`` (realtime: wall time)."""
        return pack_state(self.params, self.plant.x, self.road_sample(), self.t_ns if stamp_ns is None else stamp_ns)

    def write_state(self, writer: StateWriter) -> None:
        """The current period's /sava/state arrays into ``writer``'s preallocated arrays (no allocation)."""
        writer.write(self.plant.x, self.road_sample()[0])

    def offer_road(self, stamp_ns: int, sample: tuple[float, float], now_s: float | None = None) -> None:
        """Realtime: the newest sample is used; ``now_s`` (the guard's clock) is when it arrived, for the road
        watchdog. Lockstep: samples for this and later periods are kept (the road node streams ahead of the
        clock, so the road is off the critical path)."""
        if self.mode is Mode.REALTIME:
            self._road = sample
            self._road_at = now_s
        elif stamp_ns >= self.t_ns and len(self._road_ahead) < ROAD_AHEAD_LIMIT:
            self._road_ahead[stamp_ns] = sample

    def offer_command(self, msg: JointArrays, now_s: float, *, latency_s: float | None = None) -> bool:
        """A /sava/valve_cmd answering the state stamped ``msg.stamp_ns`` arrived at ``now_s`` (the guard's
        clock). The latency is ``now_s - stamp`` unless given (lockstep measures it on the wall clock).
        Entries are matched by name (a message lacking a valve is rejected by the guard)."""
        return self._offer(msg.stamp_ns, now_s, latency_s, lambda: self.guard.submit_command(msg, now_s))

    def offer_areas(self, areas: np.ndarray, stamp_ns: int, now_s: float, *, latency_s: float | None = None) -> bool:
        """:meth:`offer_command` for a command already in the contract's entry order (the node's fast path)."""
        return self._offer(
            stamp_ns, now_s, latency_s, lambda: self.guard.submit(areas, now_s, stamp_s=s_from_ns(stamp_ns))
        )

    def _offer(self, stamp_ns: int, now_s: float, latency_s: float | None, submit: Callable[[], bool]) -> bool:
        if self.mode is Mode.LOCKSTEP and stamp_ns != self.t_ns:
            self.counters.stale_commands += 1
            return False
        accepted = submit()
        if not self.guard.from_the_future(s_from_ns(stamp_ns), now_s):  # refused, and no latency: it is < 0
            self.latency.add(now_s - s_from_ns(stamp_ns) if latency_s is None else latency_s)
        if accepted:
            self._cmd_stamp_ns = stamp_ns
        return accepted

    def state_published(self, stamp_ns: int) -> None:
        """Realtime: the state stamped ``stamp_ns`` went out; the next tick checks that its command came back."""
        self._state_stamp_ns = stamp_ns

    def check_answered(self) -> bool:
        """Realtime, at a tick: did a command answering the previous state arrive within its period? Counts
        ``periods_without_command`` when not (from the first state on)."""
        if self._state_stamp_ns is None:
            return True
        answered = self._cmd_stamp_ns == self._state_stamp_ns
        self.counters.periods_with_command += answered
        self.counters.periods_without_command += not answered
        return answered

    def has_road(self) -> bool:
        """Lockstep: the road sample of the current period is in (the state message needs it: the tyre
        force and so the unsprung acceleration depend on x_d(t_k))."""
        return self.mode is Mode.REALTIME or self.t_ns in self._road_ahead

    def ready(self) -> bool:
        """Lockstep: the road sample and an accepted command for the current period are in."""
        return not self.done and self.t_ns in self._road_ahead and self._cmd_stamp_ns == self.t_ns

    def step(self, now_s: float | None = None) -> np.ndarray:
        """Advance one period with the valves the safety layer allows now; returns the areas applied."""
        clock = self.t if now_s is None else now_s
        areas = self.guard.output(clock)
        if self._first_step_at is None:
            self._first_step_at = clock
        if self.road_age(clock) > self.road_timeout:
            self.counters.road_stale_steps += 1
        sample = self.road_sample()
        self._road_ahead.pop(self.t_ns, None)
        self.plant.advance(areas, sample)
        self.counters.steps += 1
        return areas

    def road_age(self, now_s: float) -> float:
        """Realtime: seconds since the newest road sample arrived (before the first: since the first step,
        so a road that starts with the run is not stale). Lockstep: 0, the plant never steps without the
        road sample of the period."""
        if self.mode is Mode.LOCKSTEP:
            return 0.0
        since = self._road_at if self._road_at is not None else self._first_step_at
        return 0.0 if since is None else now_s - since

    def guard_status(self, now_s: float | None = None) -> GuardStatus:
        return self.guard.status(self.t if now_s is None else now_s)

    def realtime_tick(self, elapsed_s: float, now_s: float) -> int:
        """Realtime: integrate the periods due after ``elapsed_s`` of wall time (at least one, at most
        MAX_CATCH_UP); a tick that finds more than one period due counts the extra ones as deadline
        misses. Returns the number of steps taken."""
        due = min(int(elapsed_s / self.params.integration.dt) + 1, self.n_steps)
        if due - self._last_due > 1:  # periods that fell due between two ticks: their tick was missed
            self.counters.deadline_misses += due - self._last_due - 1
        self._last_due = max(self._last_due, due)
        behind = due - self.counters.steps
        n = 0
        for _ in range(max(1, min(behind, MAX_CATCH_UP))):
            if self.done:
                break
            self.step(now_s=now_s)
            n += 1
        return n

    def summary(self, now_s: float, wall_s: float) -> PlantSummary:
        """The plant's figures of the run so far (its /diagnostics values and, at the end, the run summary)."""
        c = self.counters
        g = self.guard_status(now_s)
        lat = self.latency.percentiles()
        answered = c.periods_with_command + c.periods_without_command
        return PlantSummary(
            mode=self.mode,
            steps=c.steps,
            sim_time_s=round(self.t, 9),
            wall_s=round(wall_s, 4),
            steps_per_s=round(c.steps / wall_s, 1) if wall_s > 0 else 0.0,
            deadline_misses=c.deadline_misses,
            deadline_miss_rate=round(c.deadline_misses / max(1, c.steps), 6),
            stale_commands=c.stale_commands,
            road_stale_steps=c.road_stale_steps,
            periods_with_command=c.periods_with_command,
            periods_without_command=c.periods_without_command,
            period_without_command_rate=round(c.periods_without_command / max(1, answered), 6),
            latency_p50_ms=round(1e3 * lat["p50"], 4),
            latency_p99_ms=round(1e3 * lat["p99"], 4),
            latency_max_ms=round(1e3 * lat["max"], 4),
            commands_accepted=g.accepted,
            commands_clamped=g.clamped,
            watchdog_timeouts=g.timeouts,
            guard_state=g.state.value,
            rejected=dict(sorted(g.rejected.items())),
        )

    def report(self, now_s: float, wall_s: float, *, started: bool) -> tuple[str, str, dict[str, object]]:
        """(level, message, values) of the plant's diagnostics."""
        g = self.guard_status(now_s)
        values = self.summary(now_s, wall_s).diagnostics()
        if not started:
            return "warn", "waiting for peers", values
        if (problem := g.problem()) is not None:
            return (*problem, values)
        age = self.road_age(now_s)
        if age > self.road_timeout and not self.done:
            since = "no road sample yet" if self._road_at is None else f"no /sava/road for {age:.3g} s"
            return "warn", f"road stale ({since}): stepping on the last road sample", values
        return "ok", "running", values


#: A run in which fewer than this share of the steps had an accepted command did not test the controller.
CONTROLLED_FRACTION = 0.9


def degraded_reason(steps: int, accepted: int, road_stale_steps: int, *, why_unaccepted: str = "") -> str:
    """Why a run's control did not happen (empty when it did): ``sava graph`` judges its run summary and
    ``sava analyze`` a bag with this one rule, so the two never disagree about the same run."""
    if steps and accepted < CONTROLLED_FRACTION * steps:
        return f"only {accepted} of {steps} steps had an accepted valve command{why_unaccepted}"
    if road_stale_steps:
        return f"{road_stale_steps} steps ran on a stale road sample"
    return ""


@dataclass(frozen=True)
class PlantSummary:
    """What the plant did in a run: its /diagnostics values and the graph's run summary (typed).

    Latencies are state-to-command [ms]: the wall-clock round trip in lockstep; the command's receive time
    minus the answered state's stamp in realtime. ``periods_without_command``: realtime periods whose
    state's command had not arrived by the next tick (the valves kept the older command)."""

    mode: Mode
    steps: int
    sim_time_s: float
    wall_s: float
    steps_per_s: float
    deadline_misses: int
    deadline_miss_rate: float
    stale_commands: int
    road_stale_steps: int
    periods_with_command: int
    periods_without_command: int
    period_without_command_rate: float
    latency_p50_ms: float
    latency_p99_ms: float
    latency_max_ms: float
    commands_accepted: int
    commands_clamped: int
    watchdog_timeouts: int
    guard_state: str
    rejected: dict[str, int] = field(default_factory=dict)

    def diagnostics(self) -> dict[str, object]:
        """Flat values for /diagnostics (``rejected_<reason>`` per rejection reason)."""
        out: dict[str, object] = {k: v for k, v in dataclasses.asdict(self).items() if k != "rejected"}
        out["mode"] = self.mode.value
        out.update({f"rejected_{reason}": n for reason, n in self.rejected.items()})
        return out

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> PlantSummary:
        """From :meth:`diagnostics`-style values (a node's JSON summary)."""
        names = {f.name for f in dataclasses.fields(cls)} - {"rejected"}
        kwargs = {k: doc[k] for k in names}
        kwargs["mode"] = Mode(kwargs["mode"])
        rejected = {k.removeprefix("rejected_"): int(v) for k, v in doc.items() if k.startswith("rejected_")}
        return cls(**kwargs, rejected=rejected)


class ControllerLoop:
    """The controller node's logic: the latest state, its age check, the command to publish."""

    def __init__(self, controller: Controller, layout: StateLayout, *, max_state_age: float) -> None:
        if not max_state_age > 0:
            raise ParameterError("max_state_age", f"must be > 0 s, got {quote(max_state_age)}")
        self.controller = controller
        self.layout = layout
        self.max_state_age = max_state_age
        self._x: np.ndarray | None = None
        self._stamp_ns = 0
        self.commands = 0
        self.stale_skips = 0
        self.rejected_states = 0

    def offer_state(self, x: np.ndarray, stamp_ns: int) -> None:
        self._x = x
        self._stamp_ns = stamp_ns

    def state_age(self, now_s: float) -> float:
        """Age of the newest state by its stamp [s]: the plant (or driver) stamps with the host clock the
        controller reads, so a state that waited in a queue counts as old, not just a silent plant."""
        return float("inf") if self._x is None else now_s - s_from_ns(self._stamp_ns)

    def command(self, now_s: float) -> tuple[np.ndarray, int] | None:
        """(areas, stamp of the answered state), or None when there is no state or it is stale."""
        if self._x is None:
            return None
        if self.state_age(now_s) > self.max_state_age:
            self.stale_skips += 1
            return None
        try:
            areas = self.controller.compute(s_from_ns(self._stamp_ns), self._x)
        except ControlError:  # e.g. a state with NaN entries for a full-state law: never guess
            self.rejected_states += 1
            return None
        self.commands += 1
        return areas, self._stamp_ns
