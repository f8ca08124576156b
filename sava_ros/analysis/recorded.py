"""A recorded graph run (a bag) as a :class:`~sava_ros.sim.result.SimResult`, plus the run's timing.

The analysis modules work on SimResults, so a bag is turned into one and everything ``sava reproduce``
computes applies to recordings unchanged. Pure: the bag is read with :func:`sava_ros.bag.open_bag` and
decoded with the schemas stored in it (no rclpy).

How the SimResult is rebuilt (the contract's layouts, ``sava_ros/contract.py``):

* ``x[k]`` from the k-th ``/sava/state`` by stamp (``unpack_state``), ``t[k]`` its stamp [s];
* ``cmd[k]`` from the ``/sava/valve_cmd`` stamped like state k (the command answering it, held over
  [t_k, t_k+1)); a state nobody answered holds the previous command (the plant's zero-order hold), and
  before the first command the passive opening (the safety layer's fail-safe);
* ``road[k]`` from the ``/sava/road`` sample stamped t_k (lockstep streams it by period), else the newest
  sample stamped before t_k (realtime), else (0, 0) as the plant assumes.

Timing comes from the bag's two clocks: log time (the recorder's receive time) and publish time (the
sender's), both on the host's clock, and from the stamps (sim time in lockstep, the plant's wall clock in
realtime).

**A rig run** (the run description says ``rig``: ``sava graph --rig sim|serial``) has no plant: its
/sava/state is what the rig measured, NaN where a rig cannot measure, stamped with the host's receive time,
and the full state is the estimator's /sava/state_estimate (same stamp). Each source gives what it knows
(:data:`RIG_MEASURED`): ``x[k]`` is the estimate answering sample k with the measured dP in place of the
estimated, and the columns the rig measured (accelerations, strokes, stroke rates) replace the
model-derived ones (``SimResult.measured``); positions, velocities, the TEST 2 human model and the tyre
force come from the estimate. The road: the simulated rig's own (rebuilt from the run description: road,
speed, seed, duration) on ``--rig sim``, unknown (NaN: no tyre force) on a serial rig. One sample is one
control period (the driver publishes every sample it reads), so the analysis puts the samples on the
nominal period grid by their order; the host stamps jitter by up to several periods and say nothing
about missing periods: those are the samples the driver counted (its last /diagnostics) that the bag lacks.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sava_ros.bag import Bag, BagMessage, open_bag
from sava_ros.bag.cdr import JOINT_STATE, JointStateDecoder
from sava_ros.bag.reader import problems_error
from sava_ros.contract import (
    CLOCK,
    DIAGNOSTICS,
    ROAD,
    RUN_INFO_KEY,
    STATE,
    STATE_ESTIMATE,
    VALVE_CMD,
    JointArrays,
    Mode,
    RunInfo,
    ns_from_s,
    ns_from_stamp,
    s_from_ns,
    unpack_command,
    unpack_road,
    unpack_state,
)
from sava_ros.control.base import Case
from sava_ros.errors import BagError, SavaError
from sava_ros.files import one_line
from sava_ros.models import sava as hyd
from sava_ros.models.layout import ModelKind, layout_for
from sava_ros.models.params import PlantParams, from_dict
from sava_ros.road import make_road
from sava_ros.sim.loops import degraded_reason
from sava_ros.sim.result import SimResult

#: A log-time interval longer than this many median intervals counts as a gap.
GAP_FACTOR = 3.0
#: A state stamp step longer than this many nominal periods means periods are missing from the record.
MISSING_PERIOD_FACTOR = 1.5
#: Stamps within this of the log times are on the wall clock (realtime); sim-time stamps start near 0.
WALL_CLOCK_STAMP_S = 60.0
#: Entry names only the ISO (TEST 2) state carries.
ISO_BODIES = ("human_upper", "human_lower")
#: What a rig's /sava/state measures: SimResult column <- (entry, array) of the message. A column is taken
#: from the measurement when the rig measured it in every sample (else from the estimate).
RIG_MEASURED: dict[str, tuple[str, str]] = {
    "a_a": ("seat", "effort"),
    "a_s": ("sprung", "effort"),
    "a_u": ("unsprung", "effort"),
    "stroke1": ("sava_seat", "position"),
    "stroke2": ("sava_suspension", "position"),
    "vrel1": ("sava_seat", "velocity"),
    "vrel2": ("sava_suspension", "velocity"),
    "dP1": ("sava_seat", "effort"),
    "dP2": ("sava_suspension", "effort"),
}
#: Name of the valve driver's status on /diagnostics (its ``samples`` counts what it published).
DRIVER_STATUS = "sava/valve_driver"


class RecordedRunError(SavaError, ValueError):
    """A bag holds no usable graph run (no /sava/state, or states of another model than asked)."""


class RecordedRunWarning(UserWarning):
    """A bag was damaged or incomplete; the run was rebuilt from what could be read."""


@dataclass(frozen=True)
class Percentiles:
    """p50, p99, max and mean of a set of durations [ms], and how many there were."""

    count: int
    p50_ms: float
    p99_ms: float
    max_ms: float
    mean_ms: float

    @classmethod
    def of_ns(cls, values_ns: np.ndarray) -> Percentiles:
        v = np.asarray(values_ns, dtype=np.float64) * 1e-6
        if v.size == 0:
            nan = float("nan")
            return cls(0, nan, nan, nan, nan)
        p50, p99 = np.percentile(v, [50, 99])
        return cls(int(v.size), float(p50), float(p99), float(np.max(v)), float(np.mean(v)))


@dataclass(frozen=True)
class TopicTiming:
    """Achieved rate and gaps of one topic, by log time (the recorder's receive clock)."""

    topic: str
    count: int
    span_s: float
    rate_hz: float
    interval: Percentiles
    gaps: int
    """Intervals longer than GAP_FACTOR median intervals."""


@dataclass(frozen=True)
class NodeDiagnostics:
    """The last /diagnostics status a node (status name, e.g. ``sava/plant``) published."""

    name: str
    level: int
    message: str
    stamp_ns: int
    values: Mapping[str, str]


@dataclass(frozen=True)
class RunTiming:
    """How the recorded run behaved in time."""

    mode: Mode
    """lockstep when /clock was recorded (stamps are sim time), realtime otherwise."""
    counts: Mapping[str, int]
    """Messages per topic (every topic of the bag)."""
    topics: Mapping[str, TopicTiming]
    latency: Mapping[str, Percentiles]
    """State -> answering command: ``log`` (recorder receive times), ``publish`` (send times) and, when
    the stamps are on the wall clock, ``stamp`` (command receipt minus the state's stamp)."""
    period_s: float
    """Nominal control period: the median step of the state stamps [s]."""
    missing_periods: int
    """Control periods absent from the state stamps (steps longer than MISSING_PERIOD_FACTOR periods); on a
    rig, the samples the driver's last /diagnostics counted that the bag lacks (host stamps jitter)."""
    unanswered_states: int
    """States with no command stamped like them."""
    repeated_answers: int
    """Commands answering a state that had already been answered."""
    orphan_commands: int
    """Commands whose stamp matches no recorded state."""
    road_fallbacks: int
    """States without a road sample of the same stamp (an earlier sample or (0, 0) was used)."""
    sim_span_s: float
    """Last minus first state stamp [s]."""
    wall_span_s: float
    """Last minus first state log time [s]."""

    @property
    def realtime_factor(self) -> float:
        """Sim seconds per wall second of the state stream (1 in realtime; lockstep runs faster)."""
        return self.sim_span_s / self.wall_span_s if self.wall_span_s > 0 else float("nan")


@dataclass(frozen=True)
class RecordedRun:
    """One bag of the graph: its SimResult, timing, last diagnostics and what was wrong with the bag."""

    path: Path
    result: SimResult
    timing: RunTiming
    diagnostics: Mapping[str, NodeDiagnostics]
    stamps_ns: np.ndarray
    """(N,) int64 stamps of the states, exact (``result.t`` is them in float seconds)."""
    answered: np.ndarray
    """(N,) bool: a recorded command answers state k (else ``result.cmd[k]`` is held, not recorded)."""
    warnings: tuple[str, ...] = field(default=())
    rig: str = ""
    """The rig's backend (``sim``, ``serial``) of a rig run; "" for a run of the plant node."""
    unestimated: int = 0
    """Rig samples without an estimate (their ``result.x`` rows are NaN)."""
    stretch: tuple[int, int] | None = None
    """States [start, stop) of the longest stretch without a missing period, when periods are missing
    (a damaged chunk, a late realtime tick): the metrics use it (they need uniform sampling)."""
    degraded: str = ""
    """Why this run's control did not happen (:func:`~sava_ros.sim.loops.degraded_reason`), else empty."""

    @property
    def case(self) -> Case:
        """The case of the run, read from the commands (see :func:`infer_case`)."""
        return infer_case(self.result)


def infer_model(names: Iterable[str]) -> ModelKind:
    """The model of a /sava/state by its entry names: the ISO human's bodies mean TEST 2."""
    present = set(names)
    return ModelKind.ISO if all(b in present for b in ISO_BODIES) else ModelKind.LUMPED


def infer_case(result: SimResult) -> Case:
    """Which valves the controller moved: a valve whose every command is the passive opening exactly (as a
    case that holds it passive commands) is not controlled."""
    passive = hyd.passive_areas(result.params)
    seat, suspension = (bool(np.any(result.cmd[:, i] != passive[i])) for i in range(2))
    return {
        (False, False): Case.PASSIVE,
        (True, False): Case.SEAT,
        (False, True): Case.SUSPENSION,
        (True, True): Case.BOTH,
    }[(seat, suspension)]


def joint_arrays_of(msg: Any) -> JointArrays:
    """Contract arrays of a decoded ``sensor_msgs/JointState`` (mcap_ros2 dynamic message)."""
    stamp = msg.header.stamp
    return JointArrays(
        tuple(msg.name),
        np.asarray(msg.position, dtype=np.float64),
        np.asarray(msg.velocity, dtype=np.float64),
        np.asarray(msg.effort, dtype=np.float64),
        ns_from_stamp(stamp.sec, stamp.nanosec),
    )


@dataclass
class _Stream:
    """What one pass over the bag collects."""

    states: list[tuple[JointArrays, int, int]] = field(default_factory=list)  # arrays, log, publish
    estimates: dict[int, JointArrays] = field(default_factory=dict)  # by stamp, the first of each
    commands: list[tuple[int, np.ndarray, int, int]] = field(default_factory=list)  # stamp, areas, log, pub
    road: dict[int, tuple[float, float]] = field(default_factory=dict)
    log_times: dict[str, list[int]] = field(default_factory=dict)
    diagnostics: dict[str, NodeDiagnostics] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def _collect(path: Path) -> _Stream:
    bag = open_bag(path)
    out = _Stream()
    decoded = {STATE.name, STATE_ESTIMATE.name, VALVE_CMD.name, ROAD.name, DIAGNOSTICS.name}
    decoders: dict[str, JointStateDecoder] = {}
    undecodable = 0
    for message in bag.messages(strict=False):
        out.log_times.setdefault(message.topic, []).append(message.log_time_ns)
        if message.topic not in decoded:
            continue
        try:
            if message.topic == DIAGNOSTICS.name:
                _take_diagnostics(out, bag.decode(message))
            else:
                _take_joint_state(out, message, _joint_arrays(bag, message, decoders))
        except BagError as err:
            undecodable += 1
            if undecodable == 1:
                out.warnings.append(f"skipped an undecodable message: {err}")
        except (KeyError, ValueError, IndexError) as err:
            out.warnings.append(
                f"skipped a {message.topic} message at log time {message.log_time_ns} that does "
                f"not follow the contract: {err!r}"
            )
    if undecodable > 1:
        out.warnings.append(f"{undecodable} messages in all did not decode")
    if bag.problems:
        n = sum(len(v) for v in out.log_times.values())
        listed = int(bag.metadata["message_count"]) if bag.metadata is not None else 0
        lost = f"; {listed - n} of the {listed} messages metadata.yaml lists were lost" if listed > n else ""
        out.warnings.insert(0, str(problems_error(bag.path, bag.problems, messages_read=n)) + lost)
    return out


def _joint_arrays(bag: Bag, message: BagMessage, decoders: dict[str, JointStateDecoder]) -> JointArrays:
    """The contract arrays of a recorded JointState: the direct CDR decoder (one per topic: it reuses the
    topic's names), or the bag's generic decoder for a buffer it does not read (its error names the message)."""
    if message.type == JOINT_STATE:
        decoder = decoders.get(message.topic)
        if decoder is None:
            decoder = decoders[message.topic] = JointStateDecoder()
        try:
            return JointArrays(*decoder(message.data))
        except ValueError:
            pass
    return joint_arrays_of(bag.decode(message))


def _take_joint_state(out: _Stream, message: BagMessage, arrays: JointArrays) -> None:
    if message.topic == STATE.name:
        out.states.append((arrays, message.log_time_ns, message.publish_time_ns))
    elif message.topic == VALVE_CMD.name:
        out.commands.append((arrays.stamp_ns, unpack_command(arrays), message.log_time_ns, message.publish_time_ns))
    elif message.topic == ROAD.name:
        out.road.setdefault(arrays.stamp_ns, unpack_road(arrays))
    elif message.topic == STATE_ESTIMATE.name:
        out.estimates.setdefault(arrays.stamp_ns, arrays)


def _take_diagnostics(out: _Stream, msg: Any) -> None:
    for status in msg.status:
        level = status.level
        out.diagnostics[status.name] = NodeDiagnostics(
            status.name,
            int.from_bytes(level, "little") if isinstance(level, bytes) else int(level),
            status.message,
            ns_from_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec),
            {kv.key: kv.value for kv in status.values},
        )


def _topic_timing(topic: str, log_ns: list[int]) -> TopicTiming:
    times = np.sort(np.asarray(log_ns, dtype=np.int64))
    intervals = np.diff(times)
    span = s_from_ns(int(times[-1] - times[0])) if times.size else 0.0
    median = float(np.median(intervals)) if intervals.size else 0.0
    gaps = int(np.count_nonzero(intervals > GAP_FACTOR * median)) if median > 0 else 0
    return TopicTiming(
        topic,
        int(times.size),
        span,
        (times.size - 1) / span if span > 0 else float("nan"),
        Percentiles.of_ns(intervals),
        gaps,
    )


def _run_description(path: Path) -> str | None:
    try:
        meta = open_bag(path).metadata or {}
        return (meta.get("custom_data") or {}).get(RUN_INFO_KEY)
    except (SavaError, ValueError, KeyError, TypeError):
        return None


def recorded_params(path: Path) -> PlantParams | None:
    """The plant parameters ``sava graph`` stored in the bag's metadata (custom_data), if any."""
    try:
        text = _run_description(path)
        return from_dict(PlantParams, json.loads(text)["params"]) if text else None
    except (SavaError, ValueError, KeyError, TypeError):
        return None  # no usable description: fall back to the model the entries show


def recorded_run_info(path: Path) -> RunInfo | None:
    """The whole run description ``sava graph`` stored with the bag, if the bag has a complete one."""
    try:
        text = _run_description(path)
        return RunInfo.from_json(text) if text else None
    except (SavaError, ValueError, KeyError, TypeError):
        return None


def _ordered_states(stream: _Stream) -> list[tuple[JointArrays, int, int]]:
    """The states by stamp, the first of each stamp kept (a second one is named in the stream's warnings)."""
    order = sorted(range(len(stream.states)), key=lambda i: stream.states[i][0].stamp_ns)
    states: list[tuple[JointArrays, int, int]] = []
    for i in order:
        if states and stream.states[i][0].stamp_ns == states[-1][0].stamp_ns:
            stream.warnings.append(f"a second {STATE.name} stamped {states[-1][0].stamp_ns} ns was ignored")
            continue
        states.append(stream.states[i])
    return states


def _state_matrix(
    path: Path, params: PlantParams, states: list[tuple[JointArrays, int, int]], names: tuple[str, ...]
) -> np.ndarray:
    """(N, n) states of the plant's layout; an entry the layout needs and the messages lack (``names``: the
    first recorded state's) is an error."""
    layout = layout_for(params.model)
    try:
        return np.array([unpack_state(layout, arrays) for arrays, _, _ in states])
    except KeyError as err:
        raise RecordedRunError(
            f"the {STATE.name} of bag {path} has no entry {err} of the {params.model.value} "
            f"model (entries: {', '.join(names)}); pass the parameters of the recorded plant"
        ) from None


@dataclass
class _Answers:
    """The commands matched to the states they answer (by stamp), and what did not match."""

    cmd: np.ndarray
    """(N, 2) valve areas held over each state's period [m^2]."""
    answered: np.ndarray
    """(N,) bool: a recorded command answers state k."""
    lat_log: list[int]
    lat_pub: list[int]
    lat_stamp: list[int]
    repeated: int
    orphans: int


def _match_commands(
    commands: list[tuple[int, np.ndarray, int, int]],
    stamps: np.ndarray,
    state_log: np.ndarray,
    state_pub: np.ndarray,
    passive: tuple[float, float],
) -> _Answers:
    """The first command stamped like state k answers it; a state nobody answered holds the previous command
    (the plant's zero-order hold), and before the first command the passive opening."""
    index = {int(s): k for k, s in enumerate(stamps)}
    cmd = np.full((len(stamps), 2), np.nan)
    answered = np.zeros(len(stamps), dtype=bool)
    lat_log, lat_pub, lat_stamp = [], [], []
    repeated = orphans = 0
    for stamp, areas, log, pub in commands:
        k = index.get(stamp)
        if k is None:
            orphans += 1
            continue
        if answered[k]:
            repeated += 1
            continue
        answered[k] = True
        cmd[k] = areas
        lat_log.append(log - state_log[k])
        lat_pub.append(pub - state_pub[k])
        lat_stamp.append(log - stamp)
    held = passive
    for k in range(len(stamps)):
        if answered[k]:
            held = cmd[k]
        else:
            cmd[k] = held
    return _Answers(cmd, answered, lat_log, lat_pub, lat_stamp, repeated, orphans)


def _road_at(samples: Mapping[int, tuple[float, float]], stamps: np.ndarray) -> tuple[np.ndarray, int]:
    """(N, 2) road input at each state stamp: the sample of that stamp, else the newest before it, else
    (0, 0); and how many states fell back."""
    road = np.zeros((len(stamps), 2))
    road_stamps = np.array(sorted(samples), dtype=np.int64)
    fallbacks = 0
    for k, s in enumerate(stamps):
        sample = samples.get(int(s))
        if sample is None:
            fallbacks += 1
            j = int(np.searchsorted(road_stamps, s, side="right")) - 1
            sample = samples[int(road_stamps[j])] if j >= 0 else (0.0, 0.0)
        road[k] = sample
    return road, fallbacks


def _run_timing(
    log_times: Mapping[str, list[int]], stamps: np.ndarray, state_log: np.ndarray, answers: _Answers, fallbacks: int
) -> RunTiming:
    steps = np.diff(stamps)
    period = float(np.median(steps)) if steps.size else float("nan")
    missing = int(np.sum(np.round(steps[steps > MISSING_PERIOD_FACTOR * period] / period) - 1)) if steps.size else 0
    lockstep = len(log_times.get(CLOCK.name, ())) > 0
    wall_stamps = abs(float(np.median(state_log - stamps))) < ns_from_s(WALL_CLOCK_STAMP_S)
    latency = {
        "log": Percentiles.of_ns(np.array(answers.lat_log)),
        "publish": Percentiles.of_ns(np.array(answers.lat_pub)),
    }
    if wall_stamps:
        latency["stamp"] = Percentiles.of_ns(np.array(answers.lat_stamp))
    return RunTiming(
        mode=Mode.LOCKSTEP if lockstep else Mode.REALTIME,
        counts={t: len(v) for t, v in log_times.items()},
        topics={t: _topic_timing(t, v) for t, v in log_times.items()},
        latency=latency,
        period_s=s_from_ns(period),
        missing_periods=missing,
        unanswered_states=int(np.count_nonzero(~answers.answered)),
        repeated_answers=answers.repeated,
        orphan_commands=answers.orphans,
        road_fallbacks=fallbacks,
        sim_span_s=s_from_ns(int(stamps[-1] - stamps[0])),
        wall_span_s=s_from_ns(int(state_log.max() - state_log.min())),
    )


def longest_stretch(stamps: np.ndarray, period_ns: float) -> tuple[int, int]:
    """States [start, stop) of the longest run of consecutive periods (no step longer than
    MISSING_PERIOD_FACTOR periods); the first of equally long ones."""
    breaks = np.flatnonzero(np.diff(stamps) > MISSING_PERIOD_FACTOR * period_ns) + 1
    edges = np.concatenate(([0], breaks, [len(stamps)]))
    longest = int(np.argmax(np.diff(edges)))
    return int(edges[longest]), int(edges[longest + 1])


def _gap_warning(stamps: np.ndarray, timing: RunTiming, stretch: tuple[int, int]) -> str:
    """What was lost (periods, spans) and which part of the run the metrics use."""
    period_ns = ns_from_s(timing.period_s)
    steps = np.diff(stamps)
    at = np.flatnonzero(steps > MISSING_PERIOD_FACTOR * period_ns)
    first = int(stamps[0])
    spans = [f"{s_from_ns(int(stamps[k]) - first):.3f}-{s_from_ns(int(stamps[k + 1]) - first):.3f} s" for k in at]
    shown = ", ".join(spans[:5]) + (f" and {len(spans) - 5} more" if len(spans) > 5 else "")
    a, b = stretch
    return (
        f"{timing.missing_periods} control periods ({timing.missing_periods * timing.period_s:.3g} s) are missing "
        f"from the record, in {len(spans)} span(s) after the first state: {shown}; the metrics use the longest "
        f"uninterrupted stretch, {s_from_ns(int(stamps[a]) - first):.3f}-{s_from_ns(int(stamps[b - 1]) - first):.3f} s "
        f"({b - a} of {len(stamps)} states)"
    )


def _degraded(diagnostics: Mapping[str, NodeDiagnostics], answered: np.ndarray) -> str:
    """Did control happen, judged from the bag: the plant's last diagnostics (accepted commands and steps,
    road-stale periods) when it recorded them, else the share of states a recorded command answers."""
    plant = diagnostics.get("sava/plant")
    values = plant.values if plant is not None else {}

    def number(key: str) -> int | None:
        try:
            return int(values[key])
        except (KeyError, ValueError):
            return None

    steps, accepted = number("steps"), number("commands_accepted")
    stale = number("road_stale_steps") or 0
    if steps is not None and accepted is not None:
        return degraded_reason(steps, accepted, stale, why_unaccepted=" (the plant's diagnostics)")
    return degraded_reason(
        len(answered), int(np.count_nonzero(answered)), stale, why_unaccepted=" (states answered in the bag)"
    )


def _stale_road_warning(diagnostics: Mapping[str, NodeDiagnostics]) -> str | None:
    """The warning for a run the plant stepped on a stale road (its last diagnostics count the periods)."""
    plant = diagnostics.get("sava/plant")
    stale = int(plant.values.get("road_stale_steps", "0")) if plant is not None else 0
    if not stale:
        return None
    return (
        f"the plant stepped {stale} periods on a stale road sample (no {ROAD.name} within "
        "its road_timeout: the road node fell behind or died); those periods did not see "
        "the road profile"
    )


def _rig_measured(states: list[tuple[JointArrays, int, int]]) -> dict[str, np.ndarray]:
    """The :data:`RIG_MEASURED` columns the rig measured in every sample (by entry name)."""
    out: dict[str, np.ndarray] = {}
    for column, (entry, array) in RIG_MEASURED.items():
        values = np.full(len(states), np.nan)
        for k, (arrays, _, _) in enumerate(states):
            if entry in arrays.names:
                values[k] = getattr(arrays, array)[arrays.names.index(entry)]
        if np.all(np.isfinite(values)):
            out[column] = values
    return out


def _rig_state(
    params: PlantParams, states: list[tuple[JointArrays, int, int]], estimates: Mapping[int, JointArrays]
) -> tuple[np.ndarray, dict[str, np.ndarray], list[str], int]:
    """(x, measured columns, every column taken from the measurement, samples without an estimate) of a rig
    run: ``x[k]`` the estimate stamped like sample k (NaN without one) with the measured dP; the other
    measured columns go to ``SimResult.measured``."""
    layout = layout_for(params.model)
    x = np.full((len(states), layout.size), np.nan)
    unestimated = 0
    for k, (arrays, _, _) in enumerate(states):
        estimate = estimates.get(arrays.stamp_ns)
        if estimate is None:
            unestimated += 1
            continue
        x[k] = unpack_state(layout, estimate)
    measured = _rig_measured(states)
    sources = list(measured)
    for name in ("dP1", "dP2"):  # states of X: the measurement replaces the estimate in x itself
        if name in measured:
            x[:, layout.index(name)] = measured.pop(name)
    return x, measured, sources, unestimated


def _rig_road(info: RunInfo, n: int) -> np.ndarray:
    """(n, 2) road of a rig run on the period grid: the simulated rig's own road (the driver's sim backend
    builds it from the same description), NaN for any other rig (nobody measures the road)."""
    if info.rig != "sim":
        return np.full((n, 2), np.nan)
    road = make_road(info.road, speed_kmh=info.speed_kmh, duration=info.duration, seed=info.seed)
    dt = info.params.integration.dt
    return np.array([road.sample(k * dt) for k in range(n)]).reshape(n, 2)


def _rig_missing(diagnostics: Mapping[str, NodeDiagnostics], recorded: int) -> int:
    """Samples the valve driver published (its last /diagnostics ``samples``) that the bag lacks."""
    driver = diagnostics.get(DRIVER_STATUS)
    try:
        published = int(driver.values.get("samples", "0")) if driver is not None else 0
    except ValueError:
        return 0
    return max(0, published - recorded)


def load_recorded_run(path: str | Path, params: PlantParams | None = None) -> RecordedRun:
    """Rebuild the SimResult and timing of the graph run recorded in the bag at ``path``.

    ``params``: the plant's parameters (default: :class:`PlantParams` of the model the state's entry names
    show). A damaged bag gives a :class:`RecordedRunWarning` and the run of what could be read; a path that
    is not a bag raises the bag package's BagError, a bag without states a :class:`RecordedRunError`.
    """
    path = Path(path)
    stream = _collect(path)
    if not stream.states:
        detail = f" ({stream.warnings[0]})" if stream.warnings else ""
        raise RecordedRunError(
            f"bag {path} holds no readable {STATE.name} messages{detail}; record the graph "
            "with the recorder node (sava-recorder) to analyse it"
        )
    names = stream.states[0][0].names
    if params is None:
        params = recorded_params(path) or PlantParams.default(infer_model(names))
    info = recorded_run_info(path)
    rig = info.rig if info is not None else ""
    states = _ordered_states(stream)
    measured: dict[str, np.ndarray] = {}
    sources: list[str] = []
    unestimated = 0
    if info is not None and rig:
        info = dataclasses.replace(info, params=params)
        x, measured, sources, unestimated = _rig_state(params, states, stream.estimates)
    else:
        x = _state_matrix(path, params, states, names)
    stamps = np.array([a.stamp_ns for a, _, _ in states], dtype=np.int64)
    state_log = np.array([lg for _, lg, _ in states], dtype=np.int64)
    state_pub = np.array([p for _, _, p in states], dtype=np.int64)
    answers = _match_commands(stream.commands, stamps, state_log, state_pub, hyd.passive_areas(params))
    if info is not None and rig:
        road, fallbacks = _rig_road(info, len(states)), 0
    else:
        road, fallbacks = _road_at(stream.road, stamps)
    timing = _run_timing(stream.log_times, stamps, state_log, answers, fallbacks)
    meta: dict[str, Any] = {"source": "bag", "bag": str(path), "mode": timing.mode}
    if rig:
        timing = dataclasses.replace(timing, missing_periods=_rig_missing(stream.diagnostics, len(states)))
        meta.update(rig=rig, measured=sources)
    t = np.array([s_from_ns(int(s)) for s in stamps])  # int / int: exact rounding even for epoch stamps
    result = SimResult(params=params, t=t, x=x, cmd=answers.cmd, road=road, meta=meta, measured=measured)
    result = dataclasses.replace(result, meta={**result.meta, "case": infer_case(result).value})
    stale = _stale_road_warning(stream.diagnostics)
    if stale is not None:
        stream.warnings.append(stale)
    stretch = None
    # a rig's host stamps jitter by several periods and its missing samples are counted, not located: no
    # stretch can be cut from them (analysis_view refuses such a rig run)
    if timing.missing_periods and len(stamps) > 1 and not rig:
        stretch = longest_stretch(stamps, ns_from_s(timing.period_s))
        stream.warnings.append(_gap_warning(stamps, timing, stretch))
    stream.warnings = [one_line(text) for text in stream.warnings]  # they may quote the file's names
    for text in stream.warnings:
        warnings.warn(f"bag {path}: {text}", RecordedRunWarning, stacklevel=2)
    return RecordedRun(
        path=path,
        result=result,
        timing=timing,
        diagnostics=dict(stream.diagnostics),
        stamps_ns=stamps,
        answered=answers.answered,
        warnings=tuple(stream.warnings),
        rig=rig,
        unestimated=unestimated,
        stretch=stretch,
        degraded=_degraded(stream.diagnostics, answers.answered),
    )
