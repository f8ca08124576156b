"""``sava-road``: streams the road profile (x_d, x'_d) on /sava/road, one sample per control period.

Lockstep: the profile is known in advance, so the node streams ``ROAD_LOOKAHEAD`` periods ahead of the
plant's /clock (published every ``CLOCK_EVERY`` periods), each sample stamped with its period's time; the
plant never waits for the road. Realtime: a tick at ``rate_hz`` on absolute deadlines publishes the sample
of the elapsed time, stamped with the system clock.
"""

from __future__ import annotations

import time
from typing import Any

from sava_ros.bag.cdr import JointStateCodec, decode_clock
from sava_ros.contract import CLOCK, ROAD, ROAD_ENTRY, ROAD_LOOKAHEAD, Mode, ns_from_s, s_from_ns
from sava_ros.nodes.runtime import LoopNode, main_for
from sava_ros.road import make_road
from sava_ros.runconfig import RoadRunConfig, node_parameter_classes

#: While the first samples wait for their subscribers (the recorder): how often to look again [s].
MATCH_RETRY_S = 0.01


class RoadNode(LoopNode):
    """The ``sava-road`` node (see the module doc)."""

    #: The dataclasses its ROS parameters are generated from (``--help`` lists them).
    PARAMETERS = node_parameter_classes()["sava_road"]

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_road")
        _, self.cfg = self.configure(RoadRunConfig, plant=False)
        self.road = make_road(
            self.cfg.road, speed_kmh=self.cfg.speed_kmh, duration=self.cfg.duration, seed=self.cfg.seed
        )
        self.codec = JointStateCodec((ROAD_ENTRY,), 1, 1, 0)
        self.pub = self.add_publisher(ROAD)
        self._t0_ns: int | None = None
        self._next_k = self._k_now = 0  # lockstep: next period to publish, period of the last /clock
        self._matched = False
        if self.cfg.mode is Mode.LOCKSTEP:
            self.add_input(CLOCK, self._on_clock)
            self.every(MATCH_RETRY_S, self._publish_ahead)
        else:
            self.every(MATCH_RETRY_S, self._start_when_matched, first_in_s=0.0)
        self.get_logger().info(f"road {self.road.name} at {self.cfg.speed_kmh:g} km/h, {self.cfg.mode.value}")

    def _subscribers_in(self) -> bool:
        """Only the first burst waits for min_subscribers (the recorder): one that dies later must not stop
        the road."""
        if not self._matched and self.pub.subscribers() >= self.cfg.min_subscribers:
            self._matched = True
        return self._matched

    def _publish(self, t: float, stamp_ns: int) -> None:
        self.codec.position[0], self.codec.velocity[0] = self.road.sample(t)
        self.pub.publish_raw(self.codec.encode(stamp_ns))

    # ------------------------------------------------------------------------------- lockstep

    def _on_clock(self, data: bytes, _info: dict[str, int]) -> None:
        self._k_now = round(s_from_ns(decode_clock(data)) * self.cfg.rate_hz)
        self._publish_ahead()

    def _publish_ahead(self) -> None:
        if not self._subscribers_in() or self._k_now + ROAD_LOOKAHEAD < self._next_k:
            return
        dt = 1.0 / self.cfg.rate_hz
        for k in range(max(self._next_k, self._k_now), self._k_now + ROAD_LOOKAHEAD + 1):
            t = k * dt  # exactly the simulators' control instant
            self._publish(t, ns_from_s(t))
        self._next_k = self._k_now + ROAD_LOOKAHEAD + 1

    # ------------------------------------------------------------------------------- realtime

    def _start_when_matched(self) -> None:
        if self._t0_ns is None and self._subscribers_in():
            self._t0_ns = time.time_ns()
            self.start_tick(self.cfg.rate_hz, self._on_tick)

    def _on_tick(self, _deadline_ns: int) -> None:
        now = time.time_ns()
        self._publish(s_from_ns(now - (self._t0_ns or now)), now)

    def report(self) -> dict[str, Any]:
        return {"published": self.pub.sent, "mode": self.cfg.mode.value}


main = main_for(RoadNode)

if __name__ == "__main__":
    main()
