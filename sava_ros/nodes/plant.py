"""``sava-plant``: integrates TEST 1 or TEST 2 with the core's stepping function and publishes the state.

Lockstep: owns /clock; publishes the state of period k and steps when it holds the road sample and the
valve command stamped t_k (peers must be connected first). Realtime: steps on a wall-clock timer with the
latest command (zero-order hold) and road sample. Every command passes the safety layer. The logic is
:class:`sava_ros.sim.loops.PlantLoop`; this node only moves messages.
"""

from __future__ import annotations

import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from sava_ros.contract import DIAGNOSTICS, ESTOP, ROAD, STATE, VALVE_CMD, Mode, input_qos, s_from_ns, unpack_road
from sava_ros.errors import GraphError
from sava_ros.models.params import PlantParams
from sava_ros.nodes.messages import diagnostics, from_msg, to_msg
from sava_ros.nodes.runtime import (
    clock_msg,
    create_clock_publisher,
    declare_dataclass_parameters,
    qos_profile,
    read_dataclass_parameters,
)
from sava_ros.runconfig import PlantRunConfig
from sava_ros.sim.loops import PlantLoop

#: Lockstep: how long the plant waits for a period's road sample before it repeats the /clock tick.
CLOCK_RESEND_S = 0.1
#: At the end of a run, how long the plant waits for its subscribers to acknowledge every message.
ACK_TIMEOUT_S = 2.0


class PlantNode(Node):
    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_plant")
        declare_dataclass_parameters(self, PlantParams)
        declare_dataclass_parameters(self, PlantRunConfig)
        params: PlantParams = read_dataclass_parameters(self, PlantParams)
        self.cfg: PlantRunConfig = read_dataclass_parameters(self, PlantRunConfig)
        self.loop = PlantLoop(
            params,
            mode=self.cfg.mode,
            duration=self.cfg.duration,
            command_timeout=self.cfg.command_timeout,
            road_timeout=self.cfg.road_timeout,
        )
        self.lockstep = self.cfg.mode is Mode.LOCKSTEP
        self.state_pub = self.create_publisher(JointState, STATE.name, qos_profile(STATE.qos))
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.qos))
        self.clock_pub = create_clock_publisher(self) if self.lockstep else None
        rt = not self.lockstep
        self.create_subscription(JointState, ROAD.name, self._on_road, qos_profile(input_qos(ROAD, realtime=rt)))
        self.create_subscription(
            JointState, VALVE_CMD.name, self._on_command, qos_profile(input_qos(VALVE_CMD, realtime=rt))
        )
        self.create_subscription(Bool, ESTOP.name, self._on_estop, qos_profile(ESTOP.qos))
        self.create_timer(self.cfg.diagnostics_period, self._publish_diagnostics)
        self._created, self._started, self._finished, self._sent = time.monotonic(), None, None, 0.0
        self._state_due = False
        self._start_timer = self.create_timer(0.02, self._try_start)
        self.get_logger().info(
            f"{params.model.value} plant, {self.cfg.mode.value}, {self.loop.n_steps} steps; waiting for peers"
        )

    def _now_s(self) -> float:
        return self.loop.t if self.lockstep else s_from_ns(self.get_clock().now().nanoseconds)

    def _try_start(self) -> None:
        ready = (
            self.state_pub.get_subscription_count() >= max(1, self.cfg.min_state_subscribers)
            and self.count_publishers(VALVE_CMD.name) >= 1
            and self.count_publishers(ROAD.name) >= 1
            and (self.clock_pub is None or self.clock_pub.get_subscription_count() >= 1)
        )
        if not ready:
            if time.monotonic() - self._created > self.cfg.start_timeout:
                raise GraphError(
                    f"peers did not connect within start_timeout={self.cfg.start_timeout:g} s: the "
                    "plant needs the road and controller nodes and min_state_subscribers subscribers"
                )
            return
        self._start_timer.cancel()
        self._started = time.monotonic()
        self.get_logger().info("peers connected: running")
        if self.lockstep:
            self._publish_period()
            self.create_timer(CLOCK_RESEND_S, self._resend_clock)
        else:
            self._t0_ns = self.get_clock().now().nanoseconds
            self.create_timer(self.loop.params.integration.dt, self._on_tick)

    def _publish_period(self) -> None:
        self.clock_pub.publish(clock_msg(self.loop.t_ns))  # type: ignore[union-attr]
        self._state_due = True
        self._publish_state_when_road_is_in()

    def _resend_clock(self) -> None:
        """Waiting for the road sample of this period for a while: the road node may have matched /clock
        after the tick went out (another sim-time subscriber satisfied the start check), so tick again.
        The road node publishes only samples it has not sent yet, so a repeated tick is harmless."""
        if self._state_due and not self.loop.done:
            self.clock_pub.publish(clock_msg(self.loop.t_ns))  # type: ignore[union-attr]

    def _publish_state_when_road_is_in(self) -> None:
        if self._state_due and self.loop.has_road():
            self._state_due = False
            self._sent = time.perf_counter()
            self.state_pub.publish(to_msg(self.loop.state_message()))

    def _try_step(self) -> None:
        if self.lockstep and self.loop.ready():
            self.loop.step()
            self._finish() if self.loop.done else self._publish_period()

    def _on_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        self.loop.realtime_tick(s_from_ns(now_ns - self._t0_ns), s_from_ns(now_ns))
        self.state_pub.publish(to_msg(self.loop.state_message(now_ns)))
        if self.loop.done:
            self._finish()

    def _on_road(self, msg: JointState) -> None:
        arrays = from_msg(msg)
        try:
            self.loop.offer_road(arrays.stamp_ns, unpack_road(arrays), self._now_s())
        except ValueError:
            self.get_logger().warn("road message without a 'road' entry ignored", throttle_duration_sec=1.0)
        if self.lockstep:
            self._publish_state_when_road_is_in()
        self._try_step()

    def _on_command(self, msg: JointState) -> None:
        arrays = from_msg(msg)
        latency = time.perf_counter() - self._sent if self.lockstep else None
        if not self.loop.offer_command(arrays, self._now_s(), latency_s=latency):
            reason = self.loop.guard_status(self._now_s()).last_reason
            self.get_logger().warn(
                f"valve command not applied: {reason or 'stamped for another period'}", throttle_duration_sec=1.0
            )
        self._try_step()

    def _on_estop(self, msg: Bool) -> None:
        self.loop.guard.estop(msg.data)
        self.get_logger().warn(f"emergency stop {'ACTIVE: valves fail-safe' if msg.data else 'released'}")

    def report(self) -> tuple[str, str, dict[str, object]]:
        wall = ((self._finished or time.monotonic()) - self._started) if self._started else 0.0
        return self.loop.report(self._now_s(), wall, started=self._started is not None)

    def _publish_diagnostics(self) -> None:
        level, message, values = self.report()
        self.diag_pub.publish(diagnostics(self.get_clock().now().nanoseconds, "sava/plant", level, message, values))

    def _finish(self) -> None:
        self._finished = time.monotonic()
        self._publish_diagnostics()
        for pub in (self.state_pub, self.clock_pub, self.diag_pub):  # every subscriber has every message
            if pub is not None:
                pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        self.get_logger().info("summary " + json.dumps(self.report()[2], sort_keys=True))
        raise SystemExit(0)


def main(args: list[str] | None = None) -> None:
    from sava_ros.nodes.runtime import run_node

    sys.exit(run_node(PlantNode, args))


if __name__ == "__main__":
    main()
