"""Run options of each node, as frozen dataclasses (pure): the nodes generate their ROS parameters from
these fields, and the graph runner writes a ``--params-file`` from the same fields, so every option, its
default, unit and range is defined once, here (the physical parameters are in ``models/params.py``).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import Enum

from sava_ros.contract import ALL_TOPICS, CHANNELS, STATE, STATE_ESTIMATE, TOPICS_BY_NAME, Mode
from sava_ros.errors import ParameterError
from sava_ros.estimation.kalman import EstimatorParams
from sava_ros.files import quote
from sava_ros.models.params import Validated, check_range, param_field, range_text
from sava_ros.timebase import MAX_CLOCK_HZ, MAX_PLAYBACK_RATE

#: The contract topics with the full-state layout a controller can take its state from.
STATE_TOPICS: tuple[str, ...] = (STATE.name, STATE_ESTIMATE.name)

_MODE_META = {
    "unit": "-",
    "doc": "lockstep (sim time, deterministic) or realtime (wall clock, for HIL)",
    "source": "-",
    "choices": [m.value for m in Mode],
}


@dataclass(frozen=True)
class RealtimeOptions(Validated):
    """Real-time hygiene of a node process (``sava_ros.realtime.hygiene``), each step off by default: what
    the system refuses is reported in one line and the node runs without it."""

    cpus: tuple[int, ...] = field(
        default=(),
        metadata={"unit": "-", "doc": "CPU affinity of the node process, e.g. [1] (empty: any CPU)", "source": "-"},
    )
    priority: int = param_field(
        0,
        "-",
        "SCHED_FIFO priority of the node process (loop and DDS threads), 1-99 (0: normal scheduling)",
        ge=0,
        le=99,
        source="-",
    )
    lock_memory: bool = field(
        default=False,
        metadata={"unit": "-", "doc": "mlockall before the loop starts: no page faults inside a period", "source": "-"},
    )
    freeze_gc: bool = field(
        default=False,
        metadata={
            "unit": "-",
            "doc": "freeze the garbage collector after start-up; collect only between periods",
            "source": "-",
        },
    )

    def _check(self) -> None:
        if any(c < 0 for c in self.cpus):
            raise ParameterError("rt.cpus", f"CPU numbers are >= 0, got {list(self.cpus)}")

    cpu_dma_latency_us: int = param_field(
        -1,
        "us",
        "hold /dev/cpu_dma_latency at this wake-up latency while the node runs (0: CPUs never idle deeper "
        "than polling; -1: leave the system's setting); for a dedicated bench machine",
        ge=-1,
        source="-",
    )

    def options(self) -> dict[str, object]:
        """The keyword arguments of ``apply_hygiene`` (empty when every step is off)."""
        on = self.cpus or self.priority or self.lock_memory or self.freeze_gc or self.cpu_dma_latency_us >= 0
        if not on:
            return {}
        return {
            "cpus": self.cpus,
            "priority": self.priority,
            "lock_memory": self.lock_memory,
            "freeze_gc": self.freeze_gc,
            "cpu_dma_latency_us": self.cpu_dma_latency_us,
        }


@dataclass(frozen=True)
class NodeRunConfig(Validated):
    """What every sava node takes: where its run summary goes, its real-time hygiene, its diagnostics rate."""

    summary_path: str = field(
        default="",
        metadata={
            "unit": "-",
            "doc": "write the node's run summary (JSON) here when it ends (empty: none); the graph runner reads it",
            "source": "-",
        },
    )
    rt: RealtimeOptions = field(default_factory=RealtimeOptions)
    diagnostics_period: float = param_field(1.0, "s", "period of /diagnostics", gt=0.0, source="-")


@dataclass(frozen=True)
class PlantRunConfig(NodeRunConfig):
    mode: Mode = field(default=Mode.LOCKSTEP, metadata=_MODE_META)
    duration: float = param_field(5.0, "s", "simulated time; the plant stops after it", gt=0.0, source="-")
    command_timeout: float = param_field(
        0.005,
        "s",
        "watchdog: no valid command for this long sends the valves to the fail-safe (passive) opening",
        gt=0.0,
        source="-",
    )
    road_timeout: float = param_field(
        0.1,
        "s",
        "realtime: a road sample older than this makes the plant report "
        "'road stale' and count road_stale_steps (it keeps stepping on the last sample)",
        gt=0.0,
        source="-",
    )
    min_state_subscribers: int = param_field(
        1,
        "-",
        "lockstep: wait for this many /sava/state subscribers before the first step (controller, recorder)",
        ge=0,
        source="-",
    )
    start_timeout: float = param_field(
        30.0, "s", "give up when the peers have not connected after this long", gt=0.0, source="-"
    )


@dataclass(frozen=True)
class ControllerRunConfig(NodeRunConfig):
    mode: Mode = field(default=Mode.LOCKSTEP, metadata=_MODE_META)
    controller: str = field(
        default="lyapunov",
        metadata={"unit": "-", "doc": "lyapunov, passive, skyhook, groundhook, skyhook-continuous", "source": "-"},
    )
    case: str = field(
        default="both",
        metadata={"unit": "-", "doc": "which SAVA is controlled: passive, seat, suspension, both", "source": "-"},
    )
    gains_file: str = field(
        default="",
        metadata={"unit": "-", "doc": "Lyapunov gains YAML (empty: the packaged tuned gains)", "source": "-"},
    )
    max_state_age: float = param_field(
        0.005, "s", "realtime: stop commanding when the newest state is older than this", gt=0.0, source="-"
    )
    trigger: str = field(
        default="state",
        metadata={
            "unit": "-",
            "doc": "realtime: 'state' answers each state at once (lowest latency; the plant's timer sets "
            "the rate), 'timer' commands from the newest state on a fixed-rate wall-clock timer",
            "source": "-",
        },
    )
    min_subscribers: int = param_field(
        1,
        "-",
        "hold the first command until /sava/valve_cmd has this many "
        "subscribers (plant, recorder), so a recording misses nothing",
        ge=0,
        source="-",
    )
    state_topic: str = field(
        default=STATE.name,
        metadata={
            "unit": "-",
            "doc": "the contract topic the state comes from: /sava/state (plant, full state) or "
            "/sava/state_estimate (sava-estimator on a rig)",
            "source": "-",
            "choices": list(STATE_TOPICS),
        },
    )

    def _check(self) -> None:
        if self.trigger not in ("state", "timer"):
            raise ParameterError("trigger", f"must be 'state' or 'timer', got {quote(self.trigger)}")
        if self.state_topic not in STATE_TOPICS:
            raise ParameterError(
                "state_topic", f"must be one of {', '.join(STATE_TOPICS)}, got {quote(self.state_topic)}"
            )


@dataclass(frozen=True)
class RoadRunConfig(NodeRunConfig):
    mode: Mode = field(default=Mode.LOCKSTEP, metadata=_MODE_META)
    road: str = field(
        default="swell", metadata={"unit": "-", "doc": "swell, white-noise, iso8608-A..H or csv:PATH", "source": "-"}
    )
    speed_kmh: float = param_field(50.0, "km/h", "vehicle speed", gt=0.0, le=300.0, source="-")
    duration: float = param_field(5.0, "s", "length of random records", gt=0.0, source="-")
    seed: int = param_field(0, "-", "seed of random roads", ge=0, source="-")
    rate_hz: float = param_field(1000.0, "Hz", "publishing rate: the control rate", gt=0.0, source="-")
    min_subscribers: int = param_field(
        1,
        "-",
        "hold the first sample until /sava/road has this many subscribers "
        "(plant, recorder), so a recording misses nothing",
        ge=0,
        source="-",
    )

    def _check(self) -> None:
        if not self.road:
            raise ParameterError("road", "must name a road profile")


@dataclass(frozen=True)
class RecorderRunConfig(NodeRunConfig):
    path: str = field(
        default="",
        metadata={"unit": "-", "doc": "bag directory to create (must not exist, or be empty)", "source": "-"},
    )
    topics: tuple[str, ...] = field(
        default=(),
        metadata={
            "unit": "-",
            "doc": "topics to record (empty: every topic of the contract and every discovered topic of a known type)",
            "source": "-",
        },
    )
    regex: str = field(
        default="",
        metadata={"unit": "-", "doc": "also record discovered topics matching this regular expression", "source": "-"},
    )
    exclude: str = field(
        default="", metadata={"unit": "-", "doc": "never record topics matching this regular expression", "source": "-"}
    )
    compression: str = field(
        default="zstd", metadata={"unit": "-", "doc": "chunk compression: zstd, lz4 or none", "source": "-"}
    )
    split_size_mb: float = param_field(0.0, "MiB", "start a new file past this size (0: never)", ge=0.0, source="-")
    split_duration_s: float = param_field(
        0.0, "s", "start a new file past this duration (0: never)", ge=0.0, source="-"
    )
    discovery_period: float = param_field(1.0, "s", "how often new topics are looked for", gt=0.0, source="-")
    run_info: str = field(
        default="",
        metadata={
            "unit": "-",
            "doc": "JSON description of the run (plant parameters, controller, case, road), stored in "
            "metadata.yaml custom_data 'sava_run' so that analysis needs no guessing",
            "source": "-",
        },
    )

    def _check(self) -> None:
        if not self.path:
            raise ParameterError("path", "the recorder needs a bag directory: -p path:=bags/NAME")
        if self.compression not in ("zstd", "lz4", "none"):
            raise ParameterError("compression", f"must be zstd, lz4 or none, got {quote(self.compression)}")
        for name in ("regex", "exclude"):
            try:
                re.compile(getattr(self, name))
            except re.error as err:
                raise ParameterError(name, f"is not a valid regular expression: {err}") from err


@dataclass(frozen=True)
class DriverRunConfig(NodeRunConfig):
    backend: str = field(
        default="sim",
        metadata={
            "unit": "-",
            "doc": "sim (rig simulator), serial (docs/hardware.md) or package.module:Class",
            "source": "-",
        },
    )
    rate_hz: float = param_field(1000.0, "Hz", "valve write / sample publish rate", gt=0.0, le=20_000.0, source="-")
    command_timeout: float = param_field(
        0.005,
        "s",
        "watchdog: no valid command for this long sends the valves to the fail-safe (passive) opening",
        gt=0.0,
        source="-",
    )
    reopen_period: float = param_field(
        1.0, "s", "after a hardware error, try to reopen the backend this often", gt=0.0, source="-"
    )
    min_state_subscribers: int = param_field(
        0,
        "-",
        "wait for this many /sava/state subscribers (estimator, recorder) before the first valve write, so "
        "a recording misses nothing (0: start at once, as on a rig that must not wait)",
        ge=0,
        source="-",
    )
    duration: float = param_field(
        0.0,
        "s",
        "end the run (the node finishes, as the plant does) when the simulated rig has run this long "
        "(sim backend) or after duration * rate_hz valve writes (other backends: a bench run against a "
        "device); 0: run until stopped, as a real rig does",
        ge=0.0,
        source="-",
    )


@dataclass(frozen=True)
class EstimatorRunConfig(NodeRunConfig):
    """``sava-estimator``: which channels the rig has, how commands are held, and the filter's tuning."""

    mode: Mode = field(default=Mode.LOCKSTEP, metadata=_MODE_META)
    channels: tuple[str, ...] = field(
        default=(),
        metadata={
            "unit": "-",
            "doc": "the channels the rig has (empty: every measured channel); the others are ignored "
            "even when present, and a NaN on one of these counts as missing. Valid: "
            + ", ".join(c for c in CHANNELS if not c.startswith("area_")),
            "source": "-",
        },
    )
    command_timeout: float = param_field(
        0.005,
        "s",
        "a valve command older than this (sample stamp - command stamp) no longer holds: the filter "
        "propagates with the fail-safe opening, as the driver's watchdog does (set it as the driver's)",
        gt=0.0,
        source="-",
    )
    sample_clock: str = field(
        default="count",
        metadata={
            "unit": "-",
            "doc": "the filter's time: 'count' (every /sava/state is the next control period, as "
            "sava-valve-driver publishes one per sample; host receive stamps jitter by a period) or "
            "'stamp' (the message stamps are sample times: a gap of n periods is predicted through)",
            "source": "-",
            "choices": ["count", "stamp"],
        },
    )
    min_subscribers: int = param_field(
        0,
        "-",
        "subscribe /sava/state only once /sava/state_estimate has this many subscribers (controller, "
        "recorder): a driver that waits for its state subscribers then waits for the whole chain, so a "
        "recording misses no estimate (0: at once)",
        ge=0,
        source="-",
    )
    estimator: EstimatorParams = field(default_factory=EstimatorParams)

    def _check(self) -> None:
        if self.sample_clock not in ("count", "stamp"):
            raise ParameterError("sample_clock", f"must be 'count' or 'stamp', got {quote(self.sample_clock)}")
        unknown = [c for c in self.channels if c not in CHANNELS or c.startswith("area_")]
        if unknown:
            measured = [c for c in CHANNELS if not c.startswith("area_")]
            raise ParameterError("channels", f"unknown channel {unknown[0]!r}; valid: {', '.join(measured)}")


@dataclass(frozen=True)
class FoxgloveRunConfig(NodeRunConfig):
    """``sava-foxglove``: where its Foxglove WebSocket server listens and what it serves (docs/observability.md)."""

    host: str = field(
        default="127.0.0.1",
        metadata={
            "unit": "-",
            "doc": "address the Foxglove WebSocket server binds to (0.0.0.0: every interface; the server has no "
            "authentication, so only on a trusted network)",
            "source": "-",
        },
    )
    port: int = param_field(
        8765, "-", "TCP port of the server (0: any free port, logged at start)", ge=0, le=65535, source="-"
    )
    topics: tuple[str, ...] = field(
        default=(),
        metadata={
            "unit": "-",
            "doc": "contract topics to serve (empty: every topic of the contract: "
            + ", ".join(t.name for t in ALL_TOPICS)
            + ")",
            "source": "-",
        },
    )
    backlog: int = param_field(
        1024,
        "-",
        "messages queued per client (the SDK's message_backlog_size): a client that reads slower loses the "
        "oldest queued messages, and one whose control queue fills is disconnected; the graph never waits",
        ge=1,
        source="-",
    )

    def _check(self) -> None:
        if not self.host:
            raise ParameterError("host", "must name an address to bind to, e.g. 127.0.0.1")
        unknown = [t for t in self.topics if t not in TOPICS_BY_NAME]
        if unknown:
            raise ParameterError(
                "topics", f"{unknown[0]!r} is not a topic of the contract; valid: {', '.join(TOPICS_BY_NAME)}"
            )

    @property
    def served_topics(self) -> tuple[str, ...]:
        """The topics served: ``topics``, or every topic of the contract."""
        return self.topics or tuple(t.name for t in ALL_TOPICS)

    def url(self, port: int | None = None) -> str:
        """The ``ws://`` address a Foxglove client opens (``port``: the one bound, when ``port`` was 0)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port if port is None else port}"


@dataclass(frozen=True)
class PlayOptions:
    """What ``sava bag play`` takes (rosbag2's names where it has them); the ranges are the project's time
    bounds (``sava_ros.timebase``), checked here and by the CLI's options before anything starts."""

    rate: float = param_field(1.0, "-", "playback speed factor", gt=0.0, le=MAX_PLAYBACK_RATE, source="-")
    """Playback speed factor; ``math.inf`` (internal callers only) plays as fast as the ``before_publish``
    hook allows."""
    loop: bool = False
    topics: tuple[str, ...] = ()
    """Only these topics (empty: all)."""
    start_offset: float = param_field(0.0, "s", "skip this much log time from the bag's start", ge=0.0, source="-")
    clock_hz: float = param_field(
        0.0, "Hz", "publish /clock from bag time at this wall rate (0: no /clock)", ge=0.0, le=MAX_CLOCK_HZ, source="-"
    )
    wait_for_subscribers: int = param_field(
        0, "-", "before playing, wait until every publisher has this many subscribers", ge=0, source="-"
    )
    wait_timeout: float = param_field(10.0, "s", "give up waiting for subscribers after this long", gt=0.0, source="-")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.metadata and not (f.name == "rate" and value == math.inf):
                check_range(f.name, float(value), f.metadata)


@dataclass(frozen=True)
class ParameterRow:
    """One ROS parameter as the docs and ``--help`` show it."""

    name: str
    default: object
    unit: str
    range: str
    doc: str


def parameter_rows(cls: type, prefix: str = "", defaults: object = None) -> list[ParameterRow]:
    """Every (nested, dotted) parameter a node declares from the dataclass ``cls``, with its default: the
    value ``defaults`` (an instance of ``cls``) holds, else the field's default. A nested section shows the
    values of the instance its parent holds (``sava_suspension`` the suspension SAVA's, not a bare
    ``SavaParams()``), as the nodes declare them."""
    out: list[ParameterRow] = []
    for f in dataclasses.fields(cls):
        if defaults is not None:
            value = getattr(defaults, f.name)
        elif f.default is not dataclasses.MISSING:
            value = f.default
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
        else:
            value = None
        if dataclasses.is_dataclass(value):
            out += parameter_rows(type(value), f"{prefix}{f.name}.", value)
            continue
        m = f.metadata
        shown = value.value if isinstance(value, Enum) else value
        out.append(
            ParameterRow(f"{prefix}{f.name}", shown, str(m.get("unit", "")), range_text(m), str(m.get("doc", "")))
        )
    return out


def node_parameter_classes() -> dict[str, tuple[tuple[type, str], ...]]:
    """Per node name, the dataclasses (and name prefix) its ROS parameters are generated from."""
    from sava_ros.hardware.options import SerialOptions, SimOptions
    from sava_ros.models.params import PlantParams

    return {
        "sava_plant": ((PlantRunConfig, ""), (PlantParams, "")),
        "sava_controller": ((ControllerRunConfig, ""), (PlantParams, "")),
        "sava_road": ((RoadRunConfig, ""),),
        "sava_recorder": ((RecorderRunConfig, ""),),
        "sava_estimator": ((EstimatorRunConfig, ""), (PlantParams, "")),
        "sava_foxglove": ((FoxgloveRunConfig, ""),),
        "sava_valve_driver": (
            (DriverRunConfig, ""),
            (SerialOptions, "serial."),
            (SimOptions, "sim."),
            (PlantParams, ""),
        ),
    }


#: Parameters rclpy itself declares on every node.
ROS_OWN_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})


def known_parameter_names() -> frozenset[str]:
    """Every parameter name some sava node declares: a params file's ``/**`` section is shared by all nodes,
    so a name is a typo only when no node knows it."""
    return ROS_OWN_PARAMETERS | {
        r.name
        for parts in node_parameter_classes().values()
        for cls, prefix in parts
        for r in parameter_rows(cls, prefix)
    }


def unknown_parameter(names: Iterable[str], *, declared: Iterable[str] = ()) -> ParameterError | None:
    """A ParameterError for the first name that neither this node (``declared``) nor any sava node
    declares, naming the nearest valid one."""
    known = known_parameter_names() | set(declared)
    for name in sorted(names):
        if name not in known:
            close = difflib.get_close_matches(name, sorted(known), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else "; docs/node_parameters.md lists them all"
            return ParameterError(name, f"is not a parameter of any sava node{hint}")
    return None
