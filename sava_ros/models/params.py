"""Physical and numerical parameters: frozen dataclasses in SI units, defaults defined only here.

Every field carries its unit, its source (paper table or 'assumed' with the reason, see
``docs/model.md``) and its admissible range in ``metadata``; ``__post_init__`` validates the ranges and
raises :class:`~sava_ros.errors.ParameterError` naming the field. The ROS nodes generate their parameters
from these fields, so the defaults, units and ranges are never declared a second time.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from pathlib import Path
from typing import Any, TypeVar

import yaml

from sava_ros.errors import ConfigFileError, ParameterError
from sava_ros.files import quote, read_yaml
from sava_ros.models.layout import ModelKind
from sava_ros.timebase import MAX_RATE_HZ, MAX_TIME_S, MIN_TIME_S


def param_field(
    default: Any,
    unit: str,
    doc: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    source: str = "paper",
) -> Any:
    """A dataclass field with its unit, doc, source and range in ``metadata``.

    A time span (unit ``s``) or rate (``Hz``) gets the project's time bounds (``sava_ros.timebase``) where
    the field sets none: a positive span is at least ``MIN_TIME_S``, every span at most ``MAX_TIME_S``,
    every rate at most ``MAX_RATE_HZ``."""
    if unit == "s":
        if gt == 0:
            gt, ge = None, MIN_TIME_S
        if le is None and lt is None:
            le = MAX_TIME_S
    elif unit == "Hz" and le is None and lt is None:
        le = MAX_RATE_HZ
    meta = {
        "unit": unit,
        "doc": doc,
        "source": source,
        "gt": gt,
        "ge": ge,
        "le": le,
        "lt": lt,
        # inclusive bounds for a ROS parameter range (the strict checks stay in __post_init__)
        "min": ge if ge is not None else gt,
        "max": le if le is not None else lt,
    }
    return field(default=default, metadata=meta)


_RANGE_CHECKS = (
    ("gt", lambda v, b: v > b, ">"),
    ("ge", lambda v, b: v >= b, ">="),
    ("le", lambda v, b: v <= b, "<="),
    ("lt", lambda v, b: v < b, "<"),
)


def range_text(meta: Any) -> str:
    """The admissible range of a field as a user reads it: ``> 0, <= 300`` (empty when unbounded)."""
    return ", ".join(f"{word} {meta[key]:g}" for key, _, word in _RANGE_CHECKS if meta.get(key) is not None)


def check_range(name: str, value: float, meta: Any) -> None:
    """A ``ParameterError`` naming ``name`` unless ``value`` is finite and inside the range in ``meta``."""
    unit = "" if meta.get("unit", "-") == "-" else f" {meta['unit']}"
    if not math.isfinite(value):
        raise ParameterError(name, f"must be a finite number{unit and f' [{unit[1:]}]'}, got {quote(value)}")
    for key, ok, word in _RANGE_CHECKS:
        bound = meta.get(key)
        if bound is not None and not ok(value, bound):
            raise ParameterError(name, f"must be {word} {bound:g}{unit}, got {quote(value)}")


class Validated:
    """Range checks from field metadata; subclasses add cross-field checks in ``_check``."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if isinstance(f.default, Enum) and not isinstance(value, type(f.default)):
                enum_type = type(f.default)
                try:
                    value = enum_type(value)
                except ValueError as err:
                    choices = ", ".join(str(e.value) for e in enum_type)
                    raise ParameterError(
                        f"{type(self).__name__}.{f.name}", f"must be one of {choices}, got {quote(value)}"
                    ) from err
                object.__setattr__(self, f.name, value)
            if dataclasses.is_dataclass(value) or isinstance(value, Enum | str | bool):
                continue
            m = f.metadata
            if not m:
                continue
            if isinstance(value, int | float):
                check_range(f"{type(self).__name__}.{f.name}", float(value), m)
        self._check()

    def _check(self) -> None:
        pass


@dataclass(frozen=True)
class VehicleParams(Validated):
    """Quarter car (paper §3, Eqs. 2-3). The chassis has no damper other than its SAVA."""

    m_s: float = param_field(270.0, "kg", "sprung mass", gt=0)
    m_u: float = param_field(60.0, "kg", "unsprung mass", gt=0)
    k_s: float = param_field(25_000.0, "N/m", "suspension spring stiffness", gt=0)
    k_u: float = param_field(300_000.0, "N/m", "tyre stiffness", gt=0)


@dataclass(frozen=True)
class SeatParams(Validated):
    """Seat cushion (locally linear, paper §3) and the lumped occupant of TEST 1 (Eq. 1)."""

    k_a: float = param_field(23_424.8, "N/m", "seat cushion stiffness", gt=0)
    c_a: float = param_field(350.0, "N s/m", "seat cushion damping", ge=0)
    m_a: float = param_field(54.5, "kg", "occupant/seat mass on the cushion (70 % of the rider), TEST 1", gt=0)


@dataclass(frozen=True)
class HumanParams(Validated):
    """ISO 5982 two-mass seated human of TEST 2 (Eqs. 13-14), values as printed in §5.2."""

    m_h: float = param_field(7.0, "kg", "upper body mass", gt=0)
    k_h: float = param_field(24_000.0, "N/m", "upper body stiffness", gt=0)
    c_h: float = param_field(190.0, "N s/m", "upper body damping", ge=0)
    m_b: float = param_field(47.0, "kg", "lower body mass", gt=0)
    k_b: float = param_field(68_000.0, "N/m", "lower body stiffness", gt=0)
    c_b: float = param_field(1_540.0, "N s/m", "lower body damping", ge=0)

    def _check(self) -> None:
        if self.c_h + self.c_b <= 0:
            raise ParameterError("HumanParams.c_h", "c_h + c_b must be > 0 (the seat node is massless, Eq. 15)")


@dataclass(frozen=True)
class FluidParams(Validated):
    """Hydraulic fluid: the paper omits both values (see docs/model.md for the reasons)."""

    beta: float = param_field(
        1.0e9, "Pa", "effective bulk modulus of the oil with entrained air", gt=0, source="assumed"
    )
    rho: float = param_field(870.0, "kg/m^3", "oil density (ISO VG 32 mineral oil at 40 C)", gt=0, source="assumed")


@dataclass(frozen=True)
class SavaParams(Validated):
    """One hydraulic SAVA (Table 1 and Eq. 4). The subscripts 1/2 of the paper are seat/suspension."""

    A_p: float = param_field(6.95e-4, "m^2", "effective piston area", gt=0)
    stroke: float = param_field(0.0381, "m", "total stroke (rattle space), centred on the static position", gt=0)
    C_d: float = param_field(0.842, "-", "orifice discharge coefficient", gt=0, le=1.0)
    A_vmax: float = param_field(0.9048e-5, "m^2", "maximum valve opening", gt=0)
    A_vmin_ratio: float = param_field(
        1.0 / 3.0,
        "-",
        "minimum valve opening as a fraction of A_vmax: 1/3 gives "
        "the hard/soft force ratio of 9 of commercial semi-active dampers",
        gt=0,
        lt=1.0,
        source="assumed",
    )
    V1: float = param_field(2.0e-5, "m^3", "chamber 1 volume at mid stroke incl. dead volume", gt=0, source="assumed")
    V2: float = param_field(2.0e-5, "m^3", "chamber 2 volume at mid stroke incl. dead volume", gt=0, source="assumed")
    target_damping_ratio: float = param_field(
        0.22, "-", "damping ratio the valve held at its passive opening gives (paper §5.1)", gt=0, lt=2.0
    )
    end_stop_stiffness: float = param_field(
        0.0,
        "N/m",
        "stiffness of the end stops beyond +-stroke/2 (0 = no end stops, as in the paper; violations are reported)",
        ge=0,
        source="assumed",
    )

    @property
    def A_vmin(self) -> float:
        """Minimum valve opening [m^2] (the paper omits it)."""
        return self.A_vmin_ratio * self.A_vmax


SEAT_SAVA = SavaParams()
SUSPENSION_SAVA = SavaParams(A_p=1.2e-3, stroke=0.0762, C_d=0.842, A_vmax=1.8096e-5, V1=7.0e-5, V2=7.0e-5)


class OrificeLaw(StrEnum):
    """Flow law of the valve. ``turbulent`` is Eq. (4); ``laminar`` (flow proportional to dP) turns the
    SAVA into a linear Maxwell element and exists for oracle tests against the linear model."""

    TURBULENT = "turbulent"
    LAMINAR = "laminar"


@dataclass(frozen=True)
class IntegrationParams(Validated):
    """How the plant is stepped: valve areas are held over each control period (zero-order hold)."""

    control_rate_hz: float = param_field(1000.0, "Hz", "control (valve update) rate", gt=0, le=100_000.0)
    substeps: int = param_field(10, "-", "integration steps per control period", ge=1, le=10_000)
    valve_lag_s: float = param_field(
        0.0, "s", "first-order valve time constant (0 = ideal valve, as in the paper)", ge=0, source="assumed"
    )
    linearisation_velocity: float = param_field(
        0.1,
        "m/s",
        "relative velocity amplitude of the equivalent linearisation that sets the passive opening",
        gt=0,
        source="assumed",
    )
    orifice_law: OrificeLaw = field(
        default=OrificeLaw.TURBULENT,
        metadata={
            "unit": "-",
            "doc": "turbulent (Eq. 4) or laminar (linear oracle)",
            "source": "paper",
            "choices": [e.value for e in OrificeLaw],
        },
    )

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz

    @property
    def h(self) -> float:
        """Internal step [s]."""
        return self.dt / self.substeps

    def periods(self, duration: float, *, name: str = "duration") -> int:
        """Control periods in ``duration`` seconds: the one check that a run is at least one period long
        (a shorter one has nothing to step: a graph waited for a first state that never came) and no
        longer than ``MAX_TIME_S``; a ``ParameterError`` naming ``name`` otherwise."""
        if not (isinstance(duration, int | float) and math.isfinite(duration) and 0 < duration <= MAX_TIME_S):
            raise ParameterError(name, f"must be > 0 s and <= {MAX_TIME_S:g} s, got {quote(duration)}")
        n = round(duration * self.control_rate_hz)
        if n < 1:
            raise ParameterError(
                name,
                f"{duration:g} s is shorter than one control period ({self.dt:g} s at {self.control_rate_hz:g} Hz); "
                f"give at least {self.dt:g} s",
            )
        return n


@dataclass(frozen=True)
class PlantParams(Validated):
    """Everything the plant needs: which model, the bodies, the two SAVAs, the fluid, the stepping."""

    model: ModelKind = field(
        default=ModelKind.LUMPED,
        metadata={
            "unit": "-",
            "doc": "lumped (TEST 1) or iso (TEST 2)",
            "source": "paper",
            "choices": [e.value for e in ModelKind],
        },
    )
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    seat: SeatParams = field(default_factory=SeatParams)
    human: HumanParams = field(default_factory=HumanParams)
    sava_seat: SavaParams = field(default_factory=lambda: SEAT_SAVA)
    sava_suspension: SavaParams = field(default_factory=lambda: SUSPENSION_SAVA)
    fluid: FluidParams = field(default_factory=FluidParams)
    integration: IntegrationParams = field(default_factory=IntegrationParams)

    @classmethod
    def default(cls, model: ModelKind | str = ModelKind.LUMPED) -> PlantParams:
        """The defaults of one model (TEST 1 ``lumped`` or TEST 2 ``iso``)."""
        return cls(model=ModelKind(model))

    @classmethod
    def defaults_for(cls, data: dict[str, Any]) -> PlantParams:
        """What a partial parameter dict merges onto: the defaults of the model it names (TEST 1 when it
        names none, or names an unknown one: then :func:`from_dict` reports the bad ``model``)."""
        try:
            return cls.default(data.get("model", ModelKind.LUMPED))
        except (ValueError, TypeError):
            return cls()

    def replace(self, **changes: Any) -> PlantParams:
        """A copy with top-level fields replaced (nested: pass a new sub-dataclass)."""
        return dataclasses.replace(self, **changes)

    @property
    def savas(self) -> tuple[SavaParams, SavaParams]:
        return (self.sava_seat, self.sava_suspension)


T = TypeVar("T")


def to_dict(obj: Any) -> dict[str, Any]:
    """Nested plain dict (enums as their values), the YAML form of a parameter dataclass."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = to_dict(value)
        elif isinstance(value, Enum):
            out[f.name] = value.value
        else:
            out[f.name] = value
    return out


def _finite(value: int | float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond the float range (YAML reads 1000...0 as a Python int)
        return False


def from_dict(cls: type[T], data: dict[str, Any], *, path: str = "", base: T | None = None) -> T:
    """``base`` with the keys of the nested dict ``data`` replaced; unknown keys and wrong types are errors
    naming the key.

    A partial section merges onto the defaults of *that* section (``sava_suspension`` onto the suspension
    SAVA, not onto a bare ``SavaParams()``, which is the seat's): each nested dict merges onto the value the
    base holds there. Without ``base``, the defaults come from ``cls.defaults_for(data)`` when the class has
    it (:meth:`PlantParams.defaults_for`: the defaults of the model the data names), else ``cls()``."""
    if not isinstance(data, dict):
        raise ConfigFileError(f"{path or cls.__name__}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    not_names = [k for k in data if not isinstance(k, str)]
    if not_names:
        raise ConfigFileError(
            f"{path or cls.__name__}: key {quote(not_names[0])} is not a parameter name; "
            f"valid keys here: {', '.join(sorted(fields))}"
        )
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigFileError(
            f"unknown parameter {quote('.'.join(filter(None, [path, unknown[0]])))}; "
            f"valid keys here: {', '.join(sorted(fields))}"
        )
    if base is None:
        hook = getattr(cls, "defaults_for", None)
        base = hook(data) if hook is not None else cls()  # type: ignore[call-arg]
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        key = ".".join(filter(None, [path, name]))
        current = getattr(base, name)
        if dataclasses.is_dataclass(current):
            kwargs[name] = from_dict(type(current), value, path=key, base=current)
        elif isinstance(current, Enum):
            try:
                kwargs[name] = type(current)(value)
            except (ValueError, TypeError) as err:
                choices = ", ".join(e.value for e in type(current))
                raise ParameterError(key, f"must be one of {choices}, got {quote(value)}") from err
        elif isinstance(current, bool) or not isinstance(value, int | float) or isinstance(value, bool):
            raise ParameterError(key, f"must be a number, got {quote(value)}")
        elif not _finite(value):  # NaN, inf, or an integer too large for a float
            raise ParameterError(key, f"must be a finite number, got {quote(value)}")
        elif isinstance(current, int) and not isinstance(current, bool):
            if float(value) != int(value):
                raise ParameterError(key, f"must be an integer, got {quote(value)}")
            kwargs[name] = int(value)
        else:
            kwargs[name] = float(value)
    return dataclasses.replace(base, **kwargs)  # type: ignore[type-var]


def load_params(path: str | Path, *, base: PlantParams | None = None) -> PlantParams:
    """Read a YAML parameter file (any subset of the fields of :class:`PlantParams`), merged onto ``base``
    (default: the defaults of the model the file names, else of TEST 1), section by section."""
    data = read_yaml(path, what="parameter file", error=ConfigFileError, empty={})
    return from_dict(PlantParams, data, base=base)


def save_params(params: PlantParams, path: str | Path) -> None:
    Path(path).write_text(yaml.safe_dump(to_dict(params), sort_keys=False))
