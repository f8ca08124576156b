"""``sava-valve-driver``: takes the plant's place on a real rig, speaking exactly the plant's contract.

Subscribes /sava/valve_cmd and /sava/estop, publishes /sava/state and /diagnostics, so the road,
controller and recorder do not change. Every command passes the shared safety layer; a backend chosen by
``backend:=sim|serial|package.module:Class`` writes the valves and reads the sensors (``sava_ros.hardware``,
``docs/hardware.md``). A hardware error does not crash the node: it reports ERROR, closes the backend
and tries to reopen it every ``reopen_period``; the device's own watchdog holds its fail-safe meanwhile.
The logic is :class:`sava_ros.hardware.driver.DriverLoop`.
"""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from sava_ros.contract import DIAGNOSTICS, ESTOP, STATE, VALVE_CMD, s_from_ns
from sava_ros.hardware.driver import DriverLoop
from sava_ros.hardware.errors import HardwareError
from sava_ros.hardware.options import SerialOptions, SimOptions
from sava_ros.hardware.registry import make_backend
from sava_ros.models.params import PlantParams
from sava_ros.nodes.messages import diagnostics, from_msg, to_msg
from sava_ros.nodes.runtime import declare_dataclass_parameters, qos_profile, read_dataclass_parameters
from sava_ros.runconfig import DriverRunConfig


class ValveDriverNode(Node):
    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_valve_driver")
        declare_dataclass_parameters(self, PlantParams)
        declare_dataclass_parameters(self, DriverRunConfig)
        params: PlantParams = read_dataclass_parameters(self, PlantParams)
        self.cfg: DriverRunConfig = read_dataclass_parameters(self, DriverRunConfig)
        if self.cfg.backend == "serial":
            declare_dataclass_parameters(self, SerialOptions, prefix="serial.")
            options = read_dataclass_parameters(self, SerialOptions, prefix="serial.").backend_options()
        elif self.cfg.backend == "sim":
            declare_dataclass_parameters(self, SimOptions, prefix="sim.")
            options = {"params": params, **read_dataclass_parameters(self, SimOptions, prefix="sim.").backend_options()}
        else:
            options = {}
        backend = make_backend(self.cfg.backend, **options)
        self.loop = DriverLoop(params, backend, command_timeout=self.cfg.command_timeout)
        self.state_pub = self.create_publisher(JointState, STATE.name, qos_profile(STATE.qos))
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.qos))
        self.create_subscription(JointState, VALVE_CMD.name, self._on_command, qos_profile(VALVE_CMD.qos))
        self.create_subscription(Bool, ESTOP.name, self._on_estop, qos_profile(ESTOP.qos))
        self.create_timer(1.0 / self.cfg.rate_hz, self._on_tick)
        self.create_timer(self.cfg.diagnostics_period, self._publish_diagnostics)
        self._error: str | None = None
        self._next_open = 0.0
        backend.open()  # a first failure is a start-up error: one clear line and exit code 2
        self.get_logger().info(f"valve driver on backend {self.cfg.backend!r} at {self.cfg.rate_hz:g} Hz")

    def _now_s(self) -> float:
        return s_from_ns(self.get_clock().now().nanoseconds)

    def _on_command(self, msg: JointState) -> None:
        if not self.loop.offer_command(from_msg(msg), self._now_s()):
            self.get_logger().warn(
                f"valve command rejected: {self.loop.guard.status(self._now_s()).last_reason}",
                throttle_duration_sec=1.0,
            )

    def _on_estop(self, msg: Bool) -> None:
        self.loop.estop(msg.data)
        self.get_logger().warn(f"emergency stop {'ACTIVE: valves fail-safe' if msg.data else 'released'}")

    def _on_tick(self) -> None:
        if self._error is not None and not self._reopen():
            return
        try:
            self.loop.write(self._now_s())
            for state in self.loop.poll(0.0):
                self.state_pub.publish(to_msg(state))
        except HardwareError as err:
            self._error = str(err)
            self.get_logger().error(f"hardware error: {err}; retrying every {self.cfg.reopen_period:g} s")
            self.loop.backend.close()
            self._next_open = time.monotonic() + self.cfg.reopen_period

    def _reopen(self) -> bool:
        if time.monotonic() < self._next_open:
            return False
        try:
            self.loop.backend.open()
        except HardwareError as err:
            self._error = str(err)
            self._next_open = time.monotonic() + self.cfg.reopen_period
            return False
        self.get_logger().info("backend reopened")
        self._error = None
        return True

    def _publish_diagnostics(self) -> None:
        level, message, values = self.loop.report(self._now_s())
        if self._error is not None:
            level, message = "error", f"hardware error, reopening: {self._error}"
        self.diag_pub.publish(
            diagnostics(self.get_clock().now().nanoseconds, "sava/valve_driver", level, message, values)
        )

    def release(self) -> None:
        """Close the backend (idempotent; ``Releasable``): before the ROS teardown and its deadline."""
        self.loop.backend.close()

    def destroy_node(self) -> None:
        self.release()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    from sava_ros.nodes.runtime import run_node

    sys.exit(run_node(ValveDriverNode, args))


if __name__ == "__main__":
    main()
