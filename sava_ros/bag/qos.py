"""A QoS profile in the words rosbag2 uses for ``offered_qos_profiles`` (pure data, no rclpy).

The bag package takes topics, types and these profiles as data from its caller; the graph's own topic
table (``sava_ros.contract``) builds on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class QosSpec:
    """Reliability, durability, history and depth of one publisher or subscription."""

    reliability: Literal["reliable", "best_effort"] = "reliable"
    durability: Literal["volatile", "transient_local"] = "volatile"
    history: Literal["keep_last", "keep_all"] = "keep_last"
    depth: int = 10
