"""The registry of road profiles and the factory the CLI, the simulator and the road node use.

``ROADS`` maps a spec name to a constructor ``(*, speed [m/s], duration [s], seed, **overrides)``;
``make_road`` parses a spec string (``swell``, ``white-noise``, ``iso8608-A`` ... ``iso8608-H``,
``csv:PATH``) and forwards keyword overrides to the profile's dataclass fields.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

from sava_ros.errors import RoadError
from sava_ros.files import quote
from sava_ros.road.iso8608 import ISO8608_GD_N0

if TYPE_CHECKING:  # the profiles are imported when one is built: the names cost no numpy/scipy
    from sava_ros.road.base import RoadProfile

RoadConstructor = Callable[..., "RoadProfile"]

#: Speeds a road can be driven at [km/h]: a standing car has no road input, 300 km/h is beyond any test.
MAX_SPEED_KMH = 300.0


def _build(cls: type, fixed: dict[str, Any], overrides: dict[str, Any]) -> RoadProfile:
    """``cls(**fixed, **overrides)`` with an unknown override turned into one clear RoadError."""
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise RoadError(f"unknown option(s) {', '.join(unknown)} for {cls.__name__}; valid: {', '.join(sorted(names))}")
    profile: RoadProfile = cls(**{k: v for k, v in fixed.items() if k in names} | overrides)
    return profile


def _swell(*, speed: float, duration: float, seed: int, **overrides: Any) -> RoadProfile:
    # Closed form: duration and seed do not apply.
    from sava_ros.road.swell import RideSwell

    return _build(RideSwell, {"speed": speed}, overrides)


def _white_noise(*, speed: float, duration: float, seed: int, **overrides: Any) -> RoadProfile:
    # The level g_v is a time-domain PSD, so the speed does not enter (use iso8608-* for a speed-scaled road).
    from sava_ros.road.random_road import WhiteNoiseRoad

    return _build(WhiteNoiseRoad, {"duration": duration, "seed": seed}, overrides)


def _iso8608(*, road_class: str, speed: float, duration: float, seed: int, **overrides: Any) -> RoadProfile:
    from sava_ros.road.random_road import ISO8608Road

    fixed = {"road_class": road_class, "speed": speed, "duration": duration, "seed": seed}
    return _build(ISO8608Road, fixed, overrides)


def _csv(*, speed: float, duration: float, seed: int, **overrides: Any) -> RoadProfile:
    # The record's own length sets the duration; the road is flat after it.
    if "path" not in overrides:
        raise RoadError("a csv road needs a file: use the spec 'csv:PATH'")
    from sava_ros.road.measured import CsvRoad

    return _build(CsvRoad, {"speed": speed}, overrides)


ROADS: dict[str, RoadConstructor] = {
    "swell": _swell,
    "white-noise": _white_noise,
    **{f"iso8608-{c}": partial(_iso8608, road_class=c) for c in ISO8608_GD_N0},
    "csv": _csv,
}


def road_specs() -> list[str]:
    """Every valid spec, as a user types it."""
    return [name if name != "csv" else "csv:PATH" for name in ROADS]


def make_road(spec: str, *, speed_kmh: float = 50.0, duration: float, seed: int = 0, **overrides: Any) -> RoadProfile:
    """Build the road ``spec`` driven at ``speed_kmh`` [km/h] for ``duration`` [s] with ``seed``.

    ``overrides`` set dataclass fields of the profile (e.g. ``height=0.05`` for the swell). Raises
    :class:`RoadError` for an unknown spec, option or speed, :class:`ParameterError` for a bad value.
    """
    speed_ok = isinstance(speed_kmh, int | float) and math.isfinite(speed_kmh)
    if not (speed_ok and 0 < speed_kmh <= MAX_SPEED_KMH):
        raise RoadError(f"speed_kmh must be in (0, {MAX_SPEED_KMH:g}] km/h, got {quote(speed_kmh)}")
    if not (isinstance(duration, int | float) and math.isfinite(duration) and duration > 0):
        raise RoadError(f"duration must be a finite number of seconds > 0, got {quote(duration)}")
    name, sep, path = spec.partition(":")
    if sep:
        if name != "csv" or not path:
            raise RoadError(f"unknown road spec {spec!r}; valid: {', '.join(road_specs())}")
        overrides = {**overrides, "path": path}
    elif name not in ROADS or name == "csv":
        raise RoadError(f"unknown road spec {spec!r}; valid: {', '.join(road_specs())}")
    return ROADS[name](speed=speed_kmh / 3.6, duration=float(duration), seed=seed, **overrides)
