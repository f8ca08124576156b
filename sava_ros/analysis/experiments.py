"""The paper's experiment grid (§5) and the controller comparison, run offline into SimResults.

The grid is models {lumped (TEST 1), iso (TEST 2)} x roads {ride swell at 50 km/h, white-noise velocity}
x cases 1-4 x controllers. Case 1 (both valves held at the passive opening) is the same run whatever the
controller, so it is simulated once per model and road and shared (:data:`BASELINE`). The paper's
controller is the Lyapunov bistate law; the other registered controllers are compared on cases 2-4.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from sava_ros.analysis.metrics import MetricSettings
from sava_ros.analysis.paper import Road
from sava_ros.control.base import Case
from sava_ros.control.registry import CONTROLLERS, make_controller
from sava_ros.errors import ParameterError
from sava_ros.files import quote
from sava_ros.models.layout import ModelKind
from sava_ros.models.params import PlantParams
from sava_ros.road import make_road
from sava_ros.road.base import RoadProfile
from sava_ros.sim.result import SimResult
from sava_ros.sim.simulate import simulate

MODELS: tuple[ModelKind, ...] = (ModelKind.LUMPED, ModelKind.ISO)
ROADS: tuple[Road, ...] = (Road.SWELL, Road.WHITE_NOISE)
#: The paper's controller (§4): its runs make Tables 2-9.
PAPER_CONTROLLER = "lyapunov"
#: Controller name under which the shared case-1 run is stored.
BASELINE = "baseline"
CONTROLLED_CASES: tuple[Case, ...] = (Case.SEAT, Case.SUSPENSION, Case.BOTH)


@dataclass(frozen=True)
class ExperimentConfig:
    """Roads, durations and the metric settings of one reproduction (docs/experiments.md)."""

    seed: int = 0
    """Seed of the white-noise road."""
    speed_kmh: float = 50.0
    """Vehicle speed [km/h] (§5.1: 50 km/h)."""
    swell_duration: float = 4.0
    """Simulated time of a swell run [s]: bump at 0.2-0.56 s, the slowest mode (~1.3 Hz, 22 % damped)
    has decayed below 1 % by 4 s."""
    noise_duration: float = 120.0
    """Simulated time of a white-noise run [s]: ~29 Welch averages of 0.125 Hz bins, so |H| is smooth."""
    controllers: tuple[str, ...] = field(default_factory=lambda: tuple(CONTROLLERS))
    """Controllers of the comparison (the paper's one is always run)."""
    swell_options: tuple[tuple[str, float], ...] = ()
    """Overrides of the swell's dataclass fields, e.g. (("height", 0.08),)."""
    metrics: MetricSettings = field(default_factory=MetricSettings)

    def __post_init__(self) -> None:
        for name in ("swell_duration", "noise_duration"):
            if not getattr(self, name) > 0:
                raise ParameterError(name, f"must be > 0 s, got {quote(getattr(self, name))}")
        if self.swell_duration < self.metrics.window[1]:
            raise ParameterError("swell_duration", f"must cover the swell window {self.metrics.window} s")
        unknown = [c for c in self.controllers if c not in CONTROLLERS]
        if unknown:
            raise ParameterError("controllers", f"unknown {unknown}; choose from {', '.join(CONTROLLERS)}")

    @classmethod
    def quick(cls, **changes: Any) -> ExperimentConfig:
        """Shortened white-noise runs (20 s): the same grid in a few seconds, noisier |H|."""
        return cls(**{"noise_duration": 20.0, **changes})

    def duration(self, road: Road) -> float:
        return self.swell_duration if road is Road.SWELL else self.noise_duration

    def road(self, road: Road) -> RoadProfile:
        options = dict(self.swell_options) if road is Road.SWELL else {}
        return make_road(road.value, speed_kmh=self.speed_kmh, duration=self.duration(road), seed=self.seed, **options)


class RunKey(NamedTuple):
    model: ModelKind
    road: Road
    controller: str
    case: Case


def run_key(model: ModelKind, road: Road, controller: str, case: Case) -> RunKey:
    """The key a run is stored under: every controller's case 1 is the shared baseline run."""
    return RunKey(model, road, BASELINE if case is Case.PASSIVE else controller, case)


def plan(
    controllers: Sequence[str], *, models: Iterable[ModelKind] = MODELS, roads: Iterable[Road] = ROADS
) -> list[RunKey]:
    """Every run of the grid, without duplicates: one baseline per model and road, then cases 2-4."""
    names = list(dict.fromkeys([PAPER_CONTROLLER, *controllers]))
    keys: list[RunKey] = []
    for model in models:
        for road in roads:
            keys.append(run_key(model, road, PAPER_CONTROLLER, Case.PASSIVE))
            keys.extend(RunKey(model, road, c, case) for c in names for case in CONTROLLED_CASES)
    return keys


def default_params(model: ModelKind) -> PlantParams:
    return PlantParams.default(model)


@dataclass(frozen=True)
class ExperimentResults:
    """The SimResults of a grid, by :class:`RunKey`, with the configuration that made them."""

    config: ExperimentConfig
    runs: Mapping[RunKey, SimResult]

    def get(self, model: ModelKind, road: Road, controller: str, case: Case) -> SimResult:
        key = run_key(model, road, controller, case)
        try:
            return self.runs[key]
        except KeyError:
            raise ParameterError("run", f"no run {tuple(str(k) for k in key)} in these results") from None

    def cases(self, model: ModelKind, road: Road, controller: str = PAPER_CONTROLLER) -> dict[Case, SimResult]:
        """The four cases of one model, road and controller (case 1 = the shared baseline)."""
        return {c: self.get(model, road, controller, c) for c in Case}

    @property
    def models(self) -> tuple[ModelKind, ...]:
        return tuple(dict.fromkeys(k.model for k in self.runs))

    @property
    def roads(self) -> tuple[Road, ...]:
        return tuple(dict.fromkeys(k.road for k in self.runs))

    @property
    def controllers(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(k.controller for k in self.runs if k.controller != BASELINE))


def run_experiments(
    config: ExperimentConfig,
    keys: Sequence[RunKey] | None = None,
    *,
    params: Callable[[ModelKind], PlantParams] = default_params,
    on_run: Callable[[RunKey], None] | None = None,
) -> ExperimentResults:
    """Simulate ``keys`` (default: the whole grid of ``config``); ``on_run`` is called after each run.

    Each road is built once (the white-noise record is the same for every case, as in the paper, so the
    cases differ only by the controller). Raises the core's SavaError when a run cannot be built.
    """
    keys = plan(config.controllers) if keys is None else keys
    roads = {r: config.road(r) for r in dict.fromkeys(k.road for k in keys)}
    plant = {m: params(m) for m in dict.fromkeys(k.model for k in keys)}
    runs: dict[RunKey, SimResult] = {}
    for key in keys:
        p = plant[key.model]
        controller = make_controller(PAPER_CONTROLLER if key.controller == BASELINE else key.controller, p, key.case)
        runs[key] = simulate(
            p,
            roads[key.road],
            controller,
            duration=config.duration(key.road),
            meta={"seed": config.seed, "speed_kmh": config.speed_kmh, "experiment_controller": key.controller},
        )
        if on_run is not None:
            on_run(key)
    return ExperimentResults(config=config, runs=runs)
