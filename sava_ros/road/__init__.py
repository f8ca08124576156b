"""Road profiles: the vertical input x_d(t), x'_d(t) under the tyre (pure numpy/scipy, no ROS).

Build one with :func:`make_road` (``swell``, ``white-noise``, ``iso8608-A`` ... ``iso8608-H``,
``csv:PATH``); every profile satisfies :class:`RoadProfile`. See ``docs/roads.md``.
"""

from sava_ros.road.base import PAPER_SPEED, GriddedRoad, RoadProfile
from sava_ros.road.measured import CsvRoad, read_profile_csv
from sava_ros.road.random_road import (
    DEFAULT_G_V,
    ISO8608_GD_N0,
    ISO8608_N0,
    ISO8608Road,
    WhiteNoiseRoad,
    iso8608_velocity_psd,
)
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
