"""``sava-valve-driver``: takes the plant's place on a real rig, speaking exactly the plant's contract.

Subscribes /sava/valve_cmd and /sava/estop, publishes /sava/state and /diagnostics, so the road,
controller and recorder do not change. Every command passes the shared safety layer; a backend chosen by
``backend:=sim|serial|package.module:Class`` writes the valves and reads the sensors (``sava_ros.hardware``,
``docs/hardware.md``). A hardware error does not crash the node: it reports ERROR, closes the backend
and tries to reopen it every ``reopen_period``; the device's own watchdog holds its fail-safe meanwhile.
The logic is :class:`sava_ros.hardware.driver.DriverLoop`. With the sim backend and ``duration`` > 0 the node
finishes when the simulated rig has run that long (the end of a ``sava graph --rig sim`` run); with another
backend after ``duration * rate_hz`` valve writes (``sava graph --rig serial`` on a bench device).
"""

from __future__ import annotations

import time
from typing import Any

from sava_ros.bag.cdr import JointStateCodec, decode_bool, decode_joint_state
from sava_ros.contract import DIAGNOSTICS, ESTOP, STATE, VALVE_CMD, JointArrays, s_from_ns, state_names
from sava_ros.hardware.driver import DriverLoop
from sava_ros.hardware.errors import HardwareError
from sava_ros.hardware.options import SerialOptions, SimOptions
from sava_ros.hardware.registry import make_backend
from sava_ros.hardware.sim_backend import SimBackend
from sava_ros.nodes.messages import diagnostics
from sava_ros.nodes.params import declare_dataclass_parameters, read_dataclass_parameters
from sava_ros.nodes.runtime import LoopNode, main_for
from sava_ros.runconfig import DriverRunConfig, node_parameter_classes

#: While waiting for the /sava/state subscribers: how often to look again [s].
START_CHECK_S = 0.01


class ValveDriverNode(LoopNode):
    """The ``sava-valve-driver`` node (see the module doc)."""

    #: The dataclasses its ROS parameters are generated from (``--help`` lists them).
    PARAMETERS = node_parameter_classes()["sava_valve_driver"]

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_valve_driver")
        params, self.cfg = self.configure(DriverRunConfig)
        if self.cfg.backend == "serial":
            declare_dataclass_parameters(self, SerialOptions, prefix="serial.")
            options = read_dataclass_parameters(self, SerialOptions, prefix="serial.").backend_options()
        elif self.cfg.backend == "sim":
            declare_dataclass_parameters(self, SimOptions, prefix="sim.")
            options = {"params": params, **read_dataclass_parameters(self, SimOptions, prefix="sim.").backend_options()}
        else:
            options = {}
        backend = make_backend(self.cfg.backend, **options)
        # a simulated rig has an end, as the plant has (``sava graph --rig sim`` waits for it); a real one not
        self._sim = backend if isinstance(backend, SimBackend) and self.cfg.duration > 0 else None
        # any other backend with a duration (a bench run against a device): that many periods of the tick
        timed = self.cfg.duration > 0 and self._sim is None
        self._end_writes = round(self.cfg.duration * self.cfg.rate_hz) if timed else 0
        self.loop = DriverLoop(params, backend, command_timeout=self.cfg.command_timeout)
        names = state_names(self.loop.layout)
        self.state_codec = JointStateCodec(names, len(names), len(names), len(names))
        self.state_pub = self.add_publisher(STATE)
        self.diag_pub = self.add_publisher(DIAGNOSTICS)
        # polled by the tick: the driver wakes once per period, takes what came, writes the valves
        self.cmd_in = self.add_input(VALVE_CMD, wake=False)
        self.estop_in = self.add_input(ESTOP, wake=False)
        self.every(START_CHECK_S, self._try_start, first_in_s=0.0)
        self.every(self.cfg.diagnostics_period, self._publish_diagnostics)
        self._started = False
        self._error: str | None = None
        self._next_open = 0.0
        backend.open()  # a first failure is a start-up error: one clear line and exit code 2
        hello = getattr(backend, "device", None)  # a serial device's HELLO says its sample rate
        rate = getattr(hello, "sample_rate_hz", None)
        if rate is not None and rate != round(self.cfg.rate_hz):
            self.get_logger().warn(
                f"the device samples at {rate} Hz, the driver ticks at {self.cfg.rate_hz:g} Hz: sava-estimator "
                "counts one control period per sample (sample_clock count); set the device to the control rate"
            )
        self.get_logger().info(f"valve driver on backend {self.cfg.backend!r} at {self.cfg.rate_hz:g} Hz")

    def _try_start(self) -> None:
        """Start the tick once /sava/state has its min_state_subscribers (at once by default)."""
        if self._started or self.state_pub.subscribers() < self.cfg.min_state_subscribers:
            return
        self._started = True
        if self.cfg.min_state_subscribers and isinstance(self.loop.backend, SimBackend):
            # restart the simulated rig now: its t = 0 sample was stamped at open(), before the wait
            self.loop.backend.open()
        elif self.cfg.min_state_subscribers:  # a device sampled all along: the run starts with the tick
            dropped = self.loop.discard_backlog()
            self.get_logger().info(f"dropped {dropped} samples the device sent before the run started")
        self.start_tick(self.cfg.rate_hz, self._on_tick)

    def _now_s(self) -> float:
        return s_from_ns(time.time_ns())

    def _on_command(self, data: bytes) -> None:
        try:
            m = decode_joint_state(data)
        except ValueError:
            self.get_logger().warn("undecodable valve command ignored", throttle_duration_sec=1.0)
            return
        arrays = JointArrays(m.names, m.position, m.velocity, m.effort, m.stamp_ns)
        if not self.loop.offer_command(arrays, self._now_s()):
            self.get_logger().warn(
                f"valve command rejected: {self.loop.guard.status(self._now_s()).last_reason}",
                throttle_duration_sec=1.0,
            )

    def _on_estop(self, data: bytes) -> None:
        active = decode_bool(data)
        self.loop.estop(active)
        self.get_logger().warn(f"emergency stop {'ACTIVE: valves fail-safe' if active else 'released'}")

    def _on_tick(self, _deadline_ns: int) -> None:
        for data, _info in self.estop_in.take_all():
            self._on_estop(data)
        for data, _info in self.cmd_in.take_all():
            self._on_command(data)
        if self._error is not None and not self._reopen():
            return
        try:
            self.loop.write(self._now_s())
            for state in self.loop.poll(0.0):
                c = self.state_codec
                c.position[:], c.velocity[:], c.effort[:] = state.position, state.velocity, state.effort
                self.state_pub.publish_raw(c.encode(state.stamp_ns))
            if self._run_is_over():
                self.finish()
        except HardwareError as err:
            self._error = str(err)
            self.get_logger().error(f"hardware error: {err}; retrying every {self.cfg.reopen_period:g} s")
            self.loop.backend.close()
            self._next_open = time.monotonic() + self.cfg.reopen_period

    def _run_is_over(self) -> bool:
        if self._sim is not None:
            return self._sim.plant.t >= self.cfg.duration - 0.5 * self._sim.params.integration.dt
        return bool(self._end_writes) and self.loop.writes >= self._end_writes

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

    def report(self) -> dict[str, Any]:
        return dict(self.loop.report(self._now_s())[2])

    def _publish_diagnostics(self) -> None:
        level, message, values = self.loop.report(self._now_s())
        if self.schedule is not None:
            values.update(self.schedule.diagnostics())
        if self._error is not None:
            level, message = "error", f"hardware error, reopening: {self._error}"
        self.diag_pub.publish(diagnostics(time.time_ns(), "sava/valve_driver", level, message, values))

    def release(self) -> None:
        """Close the backend (idempotent; ``Releasable``): before the ROS teardown and its deadline."""
        self.loop.backend.close()

    def destroy_node(self) -> None:
        self.release()
        super().destroy_node()


main = main_for(ValveDriverNode)

if __name__ == "__main__":
    main()
