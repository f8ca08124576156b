"""``sava-road``: streams the road profile (x_d, x'_d) on /sava/road, one sample per control period.

Lockstep: the profile is known in advance, so the node streams up to LOOKAHEAD periods ahead of /clock,
each sample stamped with its period's time; the plant never waits for the road. Realtime: a wall-clock
timer at ``rate_hz`` publishes the sample of the elapsed time.
"""

from __future__ import annotations

import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from sava_ros.contract import CLOCK, ROAD, Mode, ns_from_s, pack_road, s_from_ns
from sava_ros.nodes.messages import to_msg
from sava_ros.nodes.runtime import declare_dataclass_parameters, qos_profile, read_dataclass_parameters, stamp_ns
from sava_ros.road import make_road
from sava_ros.runconfig import RoadRunConfig

#: Lockstep: periods published ahead of the clock (well inside the topic's queue depth).
LOOKAHEAD = 50


class RoadNode(Node):
    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_road")
        declare_dataclass_parameters(self, RoadRunConfig)
        self.cfg: RoadRunConfig = read_dataclass_parameters(self, RoadRunConfig)
        self.road = make_road(
            self.cfg.road, speed_kmh=self.cfg.speed_kmh, duration=self.cfg.duration, seed=self.cfg.seed
        )
        self.pub = self.create_publisher(JointState, ROAD.name, qos_profile(ROAD.qos))
        self._t0_ns: int | None = None
        self._next_k = self._k_now = 0  # lockstep: next period to publish, period of the last /clock
        self._retry: Timer | None = None
        self._matched = False
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        if self.cfg.mode is Mode.LOCKSTEP:
            self.create_subscription(ClockMsg, CLOCK.name, self._on_clock, qos_profile(CLOCK.qos))
        else:
            self.create_timer(1.0 / self.cfg.rate_hz, self._on_timer)
        self.get_logger().info(f"road {self.road.name} at {self.cfg.speed_kmh:g} km/h, {self.cfg.mode.value}")

    def _on_clock(self, msg: ClockMsg) -> None:
        self._k_now = round(stamp_ns(msg.clock) * 1e-9 * self.cfg.rate_hz)
        self._publish_ahead()

    def _publish_ahead(self) -> None:
        if not self._matched and self.pub.get_subscription_count() < self.cfg.min_subscribers:
            if self._retry is None:  # a subscriber (the recorder) is still being matched: try again shortly
                self._retry = self.create_timer(0.01, self._publish_ahead, clock=self._wall)
            return
        self._matched = True  # only the first burst waits: a subscriber that dies later must not stop the road
        if self._retry is not None:
            self.destroy_timer(self._retry)
            self._retry = None
        dt = 1.0 / self.cfg.rate_hz
        for k in range(max(self._next_k, self._k_now), self._k_now + LOOKAHEAD + 1):
            t = k * dt  # exactly the simulators' control instant
            self.pub.publish(to_msg(pack_road(self.road.sample(t), ns_from_s(t))))
        self._next_k = self._k_now + LOOKAHEAD + 1

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        self._t0_ns = now if self._t0_ns is None else self._t0_ns
        self.pub.publish(to_msg(pack_road(self.road.sample(s_from_ns(now - self._t0_ns)), now)))


def main(args: list[str] | None = None) -> None:
    from sava_ros.nodes.runtime import run_node

    sys.exit(run_node(RoadNode, args))


if __name__ == "__main__":
    main()
