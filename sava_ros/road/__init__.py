"""Road profiles: the vertical input x_d(t), x'_d(t) under the tyre (pure numpy/scipy, no ROS).

Build one with :func:`make_road` (``swell``, ``white-noise``, ``iso8608-A`` ... ``iso8608-H``,
``csv:PATH``); every profile satisfies :class:`RoadProfile`. See ``docs/roads.md``. The names below are
imported on first use (PEP 562), so the registry's spec names cost no numpy/scipy (``sava --help``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sava_ros.road.base import PAPER_SPEED, GriddedRoad, RoadProfile
    from sava_ros.road.iso8608 import ISO8608_GD_N0, ISO8608_N0
    from sava_ros.road.measured import CsvRoad, read_profile_csv
    from sava_ros.road.random_road import DEFAULT_G_V, ISO8608Road, WhiteNoiseRoad, iso8608_velocity_psd
    from sava_ros.road.registry import ROADS, make_road, road_specs
    from sava_ros.road.swell import RideSwell

__all__ = [
    "DEFAULT_G_V",
    "ISO8608_GD_N0",
    "ISO8608_N0",
    "PAPER_SPEED",
    "ROADS",
    "CsvRoad",
    "GriddedRoad",
    "ISO8608Road",
    "RideSwell",
    "RoadProfile",
    "WhiteNoiseRoad",
    "iso8608_velocity_psd",
    "make_road",
    "read_profile_csv",
    "road_specs",
]

_HOME = {
    "PAPER_SPEED": "base",
    "GriddedRoad": "base",
    "RoadProfile": "base",
    "ISO8608_GD_N0": "iso8608",
    "ISO8608_N0": "iso8608",
    "CsvRoad": "measured",
    "read_profile_csv": "measured",
    "DEFAULT_G_V": "random_road",
    "ISO8608Road": "random_road",
    "WhiteNoiseRoad": "random_road",
    "iso8608_velocity_psd": "random_road",
    "ROADS": "registry",
    "make_road": "registry",
    "road_specs": "registry",
    "RideSwell": "swell",
}


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
