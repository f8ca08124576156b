"""The sweep spec (``sava sweep SPEC.yaml``): a base run, the axes and the design, checked in full up front.

Axis names are the dotted parameter names the nodes declare (``sava_seat.A_vmax``, ``fluid.beta``, see
docs/node_parameters.md), found by walking the nested fields of :class:`PlantParams` as the node runtime
does, plus ``sava.X`` (the same field of both SAVAs) and the run axes ``model``, ``controller``, ``case``,
``road``, ``speed_kmh`` and ``seed``. Every point of the design is built (plant parameters, controller,
road) before anything runs, so a bad name, value or range is one :class:`StudyError`, not a failure an
hour into a cluster job. The format is documented in docs/studies.md.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from sava_ros.control.base import parse_case
from sava_ros.control.registry import CONTROLLERS, make_controller
from sava_ros.errors import ParameterError, SavaError, StudyError
from sava_ros.files import quote, read_yaml
from sava_ros.models.layout import ModelKind
from sava_ros.models.params import PlantParams, SavaParams, check_range, from_dict, to_dict
from sava_ros.paths import UnsafePathError, confined
from sava_ros.road import make_road
from sava_ros.runconfig import PlantRunConfig

#: Axes that choose the run rather than a plant parameter.
#: The field whose range a sweep's ``base.duration`` takes (the plant's run duration).
_DURATION = next(f for f in dataclasses.fields(PlantRunConfig) if f.name == "duration")

RUN_AXES: tuple[str, ...] = ("model", "controller", "case", "road", "speed_kmh", "seed")
#: Prefix of an axis that sets the same field of both SAVAs (``sava.A_vmin_ratio``).
BOTH_SAVAS = "sava."
DESIGNS: tuple[str, ...] = ("grid", "random", "lhs")
#: Metrics the report can rank by (columns of the results; see :mod:`sava_ros.studies.sweep`).
REPORT_METRICS: tuple[str, ...] = ("wk_rms", "seat_rms", "seat_peak", "vdv", "tyre_rms")
#: A design larger than this is almost certainly a typo (a grid of many fine axes).
MAX_POINTS = 1_000_000
TOP_KEYS = ("name", "base", "design", "samples", "seed", "axes", "batch", "report")
BASE_KEYS = ("model", "controller", "case", "road", "speed_kmh", "seed", "duration", "parameters")


def _leaves(obj: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(dotted name, default value) of every leaf field of a nested parameter dataclass."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from _leaves(value, f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", value


#: Dotted plant parameter name -> its default (gives the type); ``model`` is a run axis.
PARAMETERS: dict[str, Any] = {n: v for n, v in _leaves(PlantParams()) if n != "model"}
_SAVA_FIELDS = {f.name for f in dataclasses.fields(SavaParams)}


def expand(name: str) -> tuple[str, ...]:
    """The plant parameters an axis sets: ``sava.X`` sets X of both SAVAs."""
    if name.startswith(BOTH_SAVAS):
        field = name.removeprefix(BOTH_SAVAS)
        return (f"sava_seat.{field}", f"sava_suspension.{field}")
    return (name,)


def axis_names() -> list[str]:
    return [*RUN_AXES, *PARAMETERS, *(BOTH_SAVAS + f for f in sorted(_SAVA_FIELDS))]


def _check_name(name: Any, where: str) -> str:
    if not isinstance(name, str) or name not in axis_names():
        close = difflib.get_close_matches(str(name), axis_names(), n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise StudyError(
            f"{where}: unknown parameter {name!r}; {hint}use a dotted name of docs/node_parameters.md "
            f"(e.g. sava_seat.A_vmax, fluid.beta), sava.<field> for both SAVAs, or one of {', '.join(RUN_AXES)}"
        )
    return name


def _default(name: str) -> Any:
    """Default value of an axis (its type tells how to read values)."""
    base = Base()
    if name in RUN_AXES:
        return getattr(base, name)
    return PARAMETERS[expand(name)[0]]


def _value(name: str, value: Any, where: str) -> Any:
    """``value`` as the type of ``name``; YAML reads ``1e9`` as a string, so numeric strings are numbers."""
    default = _default(name)
    if isinstance(default, bool):
        raise StudyError(f"{where}: {name} is not a sweepable parameter")
    if isinstance(default, Enum | str):
        if not isinstance(value, str | int) or isinstance(value, bool):
            raise StudyError(f"{where}: {name} must be a name, got {quote(value)}")
        return str(value)
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise StudyError(f"{where}: {name} must be a number, got {quote(value)}") from None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise StudyError(f"{where}: {name} must be a finite number, got {quote(value)}")
    if isinstance(default, int):
        if value != int(value):
            raise StudyError(f"{where}: {name} must be an integer, got {quote(value)}")
        return int(value)
    return float(value)


@dataclass(frozen=True)
class Base:
    """The run every point starts from; an axis replaces one of these or one plant parameter."""

    model: str = ModelKind.LUMPED.value
    controller: str = "lyapunov"
    case: str = "both"
    road: str = "white-noise"
    speed_kmh: float = 50.0
    seed: int = 0
    """Seed of a random road: the same realisation at every point unless ``seed`` is an axis."""
    duration: float = 10.0
    """Simulated time of each run [s]; the metrics are taken over the whole run."""
    parameters: tuple[tuple[str, Any], ...] = ()
    """Fixed changes of the plant (dotted name, value), applied before the axes."""


@dataclass(frozen=True)
class Axis:
    """One axis: discrete ``values`` (grid levels or choices) or a range [low, high] for sampled designs."""

    name: str
    values: tuple[Any, ...] = ()
    low: float | None = None
    high: float | None = None
    log: bool = False

    def pick(self, u: float) -> Any:
        """The value at quantile ``u`` in [0, 1) (random and Latin hypercube designs)."""
        if self.values:
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        assert self.low is not None and self.high is not None
        if isinstance(_default(self.name), int):
            return min(int(self.low + u * (self.high - self.low + 1)), int(self.high))
        if self.log:
            return float(10 ** (math.log10(self.low) + u * (math.log10(self.high) - math.log10(self.low))))
        return float(self.low + u * (self.high - self.low))


@dataclass(frozen=True)
class RunPoint:
    """Everything a worker needs to run one point, as plain values (cheap to send to a cluster)."""

    index: int
    model: str
    controller: str
    case: str
    road: str
    speed_kmh: float
    seed: int
    duration: float
    parameters: tuple[tuple[str, Any], ...]
    """Plant changes, base then axes (``sava.X`` already expanded)."""
    inputs: tuple[tuple[str, Any], ...]
    """The axis values of this point, as the spec names them (the input columns of its row)."""

    def plant(self) -> PlantParams:
        data = to_dict(PlantParams.default(self.model))
        for name, value in self.parameters:
            *path, leaf = name.split(".")
            node = data
            for key in path:
                node = node[key]
            node[leaf] = value
        return from_dict(PlantParams, data)

    def passive(self) -> RunPoint:
        """The same plant, road and speed with both valves held passive (case 1): the reduction's baseline
        (without index and inputs, so that the points of a batch that share it share one run)."""
        return dataclasses.replace(self, index=-1, inputs=(), case="passive", controller="passive")


@dataclass(frozen=True)
class SweepSpec:
    base: Base
    axes: tuple[Axis, ...]
    design: str = "grid"
    samples: int = 0
    """Number of points of a random or lhs design."""
    seed: int = 0
    """Seed of the random and lhs designs (not of the road: that is ``base.seed`` or the ``seed`` axis)."""
    batch: int = 0
    """Points per task; 0 chooses from the number of points and workers."""
    name: str = ""
    metric: str = "wk_rms"
    """Comfort metric of the report's main effects, heat map and Pareto front."""

    def design_matrix(self) -> list[tuple[Any, ...]]:
        """Axis values of every point, in a fixed order (the point index is the row number)."""
        if self.design == "grid":
            return list(itertools.product(*(a.values for a in self.axes)))
        d = len(self.axes)
        if self.design == "random":
            u = np.random.default_rng(self.seed).random((self.samples, d))
        else:
            from scipy.stats import qmc

            u = qmc.LatinHypercube(d=d, seed=self.seed).random(self.samples)
        return [tuple(a.pick(float(ui)) for a, ui in zip(self.axes, row, strict=True)) for row in u]

    def points(self) -> list[RunPoint]:
        base = self.base
        out = []
        for index, values in enumerate(self.design_matrix()):
            run = {k: getattr(base, k) for k in RUN_AXES}
            params = list(base.parameters)
            for axis, value in zip(self.axes, values, strict=True):
                if axis.name in RUN_AXES:
                    run[axis.name] = value
                else:
                    params += [(n, value) for n in expand(axis.name)]
            inputs = tuple((a.name, v) for a, v in zip(self.axes, values, strict=True))
            out.append(RunPoint(index=index, duration=base.duration, parameters=tuple(params), inputs=inputs, **run))
        return out

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def digest(self) -> str:
        """Fingerprint of everything that decides the rows (``--resume`` refuses another spec's directory)."""
        text = json.dumps({**self.to_dict(), "batch": None}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _mapping(value: Any, where: str, keys: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise StudyError(f"{where}: expected a mapping, got {type(value).__name__}")
    unknown = [k for k in value if k not in keys]
    if unknown:
        raise StudyError(f"{where}: unknown key {unknown[0]!r}; valid keys: {', '.join(keys)}")
    return value


def _int(value: Any, where: str, *, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise StudyError(f"{where}: must be an integer >= {low}, got {quote(value)}")
    return value


def _parse_axis(name: Any, spec: Any, design: str) -> Axis:
    where = f"axes.{name}"
    name = _check_name(name, "axes")
    if isinstance(spec, list | tuple):
        if not spec:
            raise StudyError(f"{where}: the list of values is empty; give at least one value")
        values = tuple(_value(name, v, where) for v in spec)
        if len(set(values)) != len(values):
            raise StudyError(f"{where}: a value appears twice in {list(spec)}")
        return Axis(name, values=values)
    if not isinstance(spec, Mapping):
        raise StudyError(f"{where}: give a list of values or a range {{min: ..., max: ...}}, got {quote(spec)}")
    m = _mapping(spec, where, ("min", "max", "num", "log"))
    if "min" not in m or "max" not in m:
        raise StudyError(f"{where}: a range needs both min and max")
    if isinstance(_default(name), Enum | str):
        raise StudyError(f"{where}: {name} takes names, not a range; give a list of values")
    low, high = _value(name, m["min"], where), _value(name, m["max"], where)
    log = m.get("log", False)
    if not isinstance(log, bool):
        raise StudyError(f"{where}: log must be true or false, got {quote(log)}")
    if not low < high:
        raise StudyError(f"{where}: min must be < max, got min {low!r}, max {high!r}")
    if log and low <= 0:
        raise StudyError(f"{where}: a log range needs min > 0, got {quote(low)}")
    if design == "grid":
        if "num" not in m:
            raise StudyError(f"{where}: a grid axis needs a list of values or a range with num (levels)")
        num = _int(m["num"], f"{where}.num", low=2)
        if num > MAX_POINTS:
            raise StudyError(f"{where}.num: {num} levels is more than a sweep can run ({MAX_POINTS} points)")
        levels = np.geomspace(low, high, num) if log else np.linspace(low, high, num)
        values = tuple(dict.fromkeys(_value(name, float(v), where) for v in levels))
        return Axis(name, values=values)
    if "num" in m:
        raise StudyError(f"{where}: num applies to grid designs; a {design} design draws 'samples' points")
    return Axis(name, low=float(low), high=float(high), log=log)


def _parse_base(data: Any) -> Base:
    m = _mapping(data or {}, "base", BASE_KEYS)
    run = {k: _value(k, m[k], f"base.{k}") for k in RUN_AXES if k in m}
    duration = m.get("duration", Base.duration)
    if isinstance(duration, bool) or not isinstance(duration, int | float):
        raise StudyError(f"base.duration: must be a number of seconds, got {quote(duration)}")
    try:  # the range of a run's duration, as sava simulate and the plant take it
        check_range("base.duration", float(duration), _DURATION.metadata)
    except ParameterError as err:
        raise StudyError(str(err)) from err
    fixed = m.get("parameters") or {}
    if not isinstance(fixed, Mapping):
        raise StudyError("base.parameters: expected a mapping of dotted parameter names to values")
    params = []
    for name, value in fixed.items():
        if _check_name(name, "base.parameters") in RUN_AXES:
            raise StudyError(f"base.parameters: {name} is a run setting; set it in base.{name}")
        params += [(n, _value(name, value, f"base.parameters.{name}")) for n in expand(name)]
    return Base(**run, duration=float(duration), parameters=tuple(params))


def parse_spec(data: Any) -> SweepSpec:
    """A checked :class:`SweepSpec` from the YAML document ``data``; every point is built once to check it."""
    m = _mapping(data, "spec", TOP_KEYS)
    design = m.get("design", "grid")
    if design not in DESIGNS:
        raise StudyError(f"design: must be one of {', '.join(DESIGNS)}, got {quote(design)}")
    axes_data = m.get("axes")
    if not isinstance(axes_data, Mapping) or not axes_data:
        raise StudyError("axes: give at least one axis (a mapping of parameter name to values or range)")
    axes = tuple(_parse_axis(k, v, design) for k, v in axes_data.items())
    owner: dict[str, str] = {}
    for axis in axes:
        for target in expand(axis.name):
            if target in owner:
                raise StudyError(f"axes: {owner[target]} and {axis.name} both set {target}; keep one of them")
            owner[target] = axis.name
    if design == "grid":
        if "samples" in m:
            raise StudyError("samples: applies to random and lhs designs; a grid runs every combination")
        samples = 0
    else:
        samples = _int(m.get("samples"), "samples", low=1)
    report = _mapping(m.get("report") or {}, "report", ("metric",))
    metric = report.get("metric", "wk_rms")
    if metric not in REPORT_METRICS:
        raise StudyError(f"report.metric: must be one of {', '.join(REPORT_METRICS)}, got {quote(metric)}")
    spec = SweepSpec(
        base=_parse_base(m.get("base")),
        axes=axes,
        design=design,
        samples=samples,
        seed=_int(m.get("seed", 0), "seed", low=0),
        batch=_int(m.get("batch", 0), "batch", low=0),
        name=str(m.get("name", "")),
        metric=metric,
    )
    n = math.prod(len(a.values) for a in axes) if design == "grid" else samples
    if n > MAX_POINTS:
        raise StudyError(f"the design has {n} points (more than {MAX_POINTS}); use fewer levels or a sampled design")
    check_points(spec.points())
    return spec


def load_spec(path: str | Path) -> SweepSpec:
    p = Path(path)
    data = read_yaml(p, what="sweep spec", error=StudyError)
    try:
        return parse_spec(_confine_roads(data, p.parent))
    except (StudyError, UnsafePathError) as err:
        raise StudyError(f"{p}: {err}") from err


def _confine_roads(data: Any, spec_dir: Path) -> Any:
    """A ``csv:PATH`` road in a spec file names a file beside it: PATH is taken relative to the spec's
    directory and must stay inside it (a spec from elsewhere must not read, and quote, any file)."""
    if not isinstance(data, dict):
        return data

    def confine(road: Any) -> Any:
        if isinstance(road, str) and road.startswith("csv:"):
            return "csv:" + str(confined(spec_dir, road[4:], what="road csv:").resolve())
        return road

    out = dict(data)
    if isinstance(base := out.get("base"), dict) and "road" in base:
        out["base"] = {**base, "road": confine(base["road"])}
    if isinstance(axes := out.get("axes"), dict) and isinstance(axes.get("road"), list):
        out["axes"] = {**axes, "road": [confine(r) for r in axes["road"]]}
    return out


def check_points(points: Sequence[RunPoint]) -> None:
    """Build the plant, controller and road of every distinct point; the first failure is a StudyError."""
    roads: set[tuple[str, float, int, float]] = set()
    plants: dict[tuple[str, tuple[tuple[str, Any], ...]], PlantParams] = {}
    for pt in points:
        what = ", ".join(f"{k}={v}" for k, v in pt.inputs)
        if pt.seed < 0:
            raise StudyError(f"point {pt.index} ({what}): seed must be >= 0")
        try:
            if pt.model not in {m.value for m in ModelKind}:
                raise StudyError(f"model must be one of {', '.join(m.value for m in ModelKind)}, got {quote(pt.model)}")
            if pt.controller not in CONTROLLERS:
                raise StudyError(f"unknown controller {pt.controller!r}; choose one of {', '.join(CONTROLLERS)}")
            key = (pt.model, pt.parameters)
            if key not in plants:
                plants[key] = pt.plant()
            make_controller(pt.controller, plants[key], parse_case(pt.case))
            road = (pt.road, pt.speed_kmh, pt.seed, pt.duration)
            if road not in roads:
                make_road(pt.road, speed_kmh=pt.speed_kmh, duration=pt.duration, seed=pt.seed)
                roads.add(road)
        except SavaError as err:
            raise StudyError(f"point {pt.index} ({what}): {err}") from err
