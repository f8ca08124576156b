"""``sava-controller``: subscribes to /sava/state, runs the chosen controller, publishes /sava/valve_cmd.

Lockstep: one command per state message (one per control period of sim time), stamped with the
state's stamp. Realtime: by default each state is answered at once (the plant's fixed-rate timer sets
the rate); with ``trigger:=timer`` a wall-clock timer at the control rate commands from the newest state.
A state older than ``max_state_age`` is not commanded on (it says so), and the plant's watchdog takes the
valves to fail-safe. The logic is :class:`sava_ros.sim.loops.ControllerLoop`.
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.timer import Timer
from sensor_msgs.msg import JointState

from sava_ros.contract import DIAGNOSTICS, STATE, VALVE_CMD, Mode, input_qos, pack_command, s_from_ns, unpack_state
from sava_ros.control import make_controller
from sava_ros.control.lyapunov import LyapunovGains
from sava_ros.errors import ControlError
from sava_ros.models.layout import layout_for
from sava_ros.models.params import PlantParams
from sava_ros.nodes.messages import diagnostics, from_msg, to_msg
from sava_ros.nodes.runtime import declare_dataclass_parameters, qos_profile, read_dataclass_parameters
from sava_ros.runconfig import ControllerRunConfig
from sava_ros.sim.loops import ControllerLoop


class ControllerNode(Node):
    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_controller")
        declare_dataclass_parameters(self, PlantParams)
        declare_dataclass_parameters(self, ControllerRunConfig)
        params: PlantParams = read_dataclass_parameters(self, PlantParams)
        self.cfg: ControllerRunConfig = read_dataclass_parameters(self, ControllerRunConfig)
        options = {}
        if self.cfg.gains_file:
            if self.cfg.controller != "lyapunov":
                raise ControlError("gains_file applies to the lyapunov controller only")
            options["gains"] = LyapunovGains.load(self.cfg.gains_file)
        controller = make_controller(self.cfg.controller, params, self.cfg.case, **options)
        self.layout = layout_for(params.model)
        self.loop = ControllerLoop(controller, self.layout, max_state_age=self.cfg.max_state_age)
        self.lockstep = self.cfg.mode is Mode.LOCKSTEP
        self._pending: JointState | None = None
        self._retry: Timer | None = None
        self._matched = False  # the first command went out: no more waiting for subscribers
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.pub = self.create_publisher(JointState, VALVE_CMD.name, qos_profile(VALVE_CMD.qos))
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.qos))
        self.create_subscription(
            JointState, STATE.name, self._on_state, qos_profile(input_qos(STATE, realtime=not self.lockstep))
        )
        self.on_state = self.lockstep or self.cfg.trigger == "state"
        if not self.on_state:
            self.create_timer(params.integration.dt, self._on_timer)
        self.create_timer(self.cfg.diagnostics_period, self._publish_diagnostics)
        self.get_logger().info(f"{controller.name} controller, case {self.cfg.case}, {self.cfg.mode.value}")

    def _now_s(self) -> float:
        return s_from_ns(self.get_clock().now().nanoseconds)

    def _on_state(self, msg: JointState) -> None:
        arrays = from_msg(msg)
        try:
            x = unpack_state(self.layout, arrays)
        except KeyError as err:
            self.get_logger().error(
                f"state message lacks entry {err}: is the plant running the {self.layout.kind.value} model?",
                throttle_duration_sec=1.0,
            )
            return
        self.loop.offer_state(x, arrays.stamp_ns)
        if self.on_state:
            self._publish(s_from_ns(arrays.stamp_ns) if self.lockstep else self._now_s())

    def _on_timer(self) -> None:
        self._publish(self._now_s())

    def _publish(self, now: float) -> None:
        rejected = self.loop.rejected_states
        out = self.loop.command(now)
        if out is None:
            if self.loop.rejected_states > rejected:
                self.get_logger().error(
                    "state with non-finite entries refused: this controller needs the full "
                    "state (a rig needs an observer, see docs/hardware.md)",
                    throttle_duration_sec=1.0,
                )
            elif self.loop.stale_skips:
                self.get_logger().warn(
                    f"state is {1e3 * self.loop.state_age(now):.1f} ms old (max "
                    f"{1e3 * self.cfg.max_state_age:g} ms): not commanding",
                    throttle_duration_sec=1.0,
                )
            return
        areas, stamp = out
        self._pending = to_msg(pack_command(areas, stamp))
        self._flush()

    def _flush(self) -> None:
        """Publish the pending command; the first one waits until the publisher has min_subscribers (the
        recorder matched too). Only the first: a subscriber that dies later must not stop control."""
        if self._pending is None:
            return
        if not self._matched and self.pub.get_subscription_count() < self.cfg.min_subscribers:
            if self._retry is None:
                self._retry = self.create_timer(0.01, self._flush, clock=self._wall)
            return
        self._matched = True
        if self._retry is not None:
            self.destroy_timer(self._retry)
            self._retry = None
        self.pub.publish(self._pending)
        self._pending = None

    def _publish_diagnostics(self) -> None:
        now = self._now_s()
        age = self.loop.state_age(now)
        stale = age > self.cfg.max_state_age and not self.lockstep
        values = {
            "commands": self.loop.commands,
            "stale_skips": self.loop.stale_skips,
            "rejected_states": self.loop.rejected_states,
            "state_age_s": age,
        }
        self.diag_pub.publish(
            diagnostics(
                self.get_clock().now().nanoseconds,
                "sava/controller",
                "warn" if stale else "ok",
                "state stale: not commanding" if stale else "running",
                values,
            )
        )


def main(args: list[str] | None = None) -> None:
    from sava_ros.nodes.runtime import run_node

    sys.exit(run_node(ControllerNode, args))


if __name__ == "__main__":
    main()
