"""``sava-plant``: integrates TEST 1 or TEST 2 with the core's stepping function and publishes the state.

Lockstep: publishes the state of period k (stamp t_k) once it holds the road sample of t_k, and steps
when the valve command stamped t_k arrives (every waking input: road, command, e-stop); /clock every
``CLOCK_EVERY`` periods paces the road node. Realtime: a tick on absolute deadlines at the control rate
takes the newest road sample and command (polled inputs), steps, publishes the state stamped with the
system clock. Every command passes the safety layer. The logic is :class:`sava_ros.sim.loops.PlantLoop`;
this node moves bytes between it and the topics (``JointStateCodec``, no message objects per step).
"""

from __future__ import annotations

import time
from typing import Any

from sava_ros.bag.cdr import JointStateCodec, decode_bool, decode_joint_state, encode_clock
from sava_ros.contract import (
    CLOCK,
    CLOCK_EVERY,
    DIAGNOSTICS,
    ESTOP,
    PLANT_STATUS,
    ROAD,
    ROAD_ENTRY,
    STATE,
    VALVE_CMD,
    VALVE_ENTRIES,
    JointArrays,
    Mode,
    StateWriter,
    input_qos,
    s_from_ns,
    state_names,
)
from sava_ros.errors import GraphError
from sava_ros.models.layout import layout_for
from sava_ros.nodes.messages import diagnostics
from sava_ros.nodes.runtime import LoopNode, main_for
from sava_ros.plant.step import Plant
from sava_ros.runconfig import PlantRunConfig, node_parameter_classes
from sava_ros.sim.loops import PlantLoop

#: Lockstep: how long the plant waits for a period's road sample before it repeats the /clock tick.
CLOCK_RESEND_S = 0.1
#: Realtime: commands kept between two ticks (a controller answers once per period; a burst of foreign ones
#: is still counted instead of overwritten).
RT_COMMAND_DEPTH = 16
#: How often the plant looks whether its peers are connected before the run starts [s].
START_CHECK_S = 0.02


class PlantNode(LoopNode):
    """The ``sava-plant`` node (see the module doc)."""

    #: The dataclasses its ROS parameters are generated from (``--help`` lists them).
    PARAMETERS = node_parameter_classes()["sava_plant"]

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_plant")
        params, self.cfg = self.configure(PlantRunConfig)
        self.loop = PlantLoop(
            params,
            mode=self.cfg.mode,
            duration=self.cfg.duration,
            command_timeout=self.cfg.command_timeout,
            road_timeout=self.cfg.road_timeout,
        )
        self.lockstep = self.cfg.mode is Mode.LOCKSTEP
        names = state_names(layout_for(params.model))
        self.state_codec = JointStateCodec(names, len(names), len(names), len(names))
        self.writer = StateWriter(params, self.state_codec.position, self.state_codec.velocity, self.state_codec.effort)
        self.cmd_codec = JointStateCodec(VALVE_ENTRIES, 2, 0, 0)
        self.loop.write_state(self.writer)  # load the compiled kernels now, not in the first period
        warm = Plant(params)
        warm.advance(self.loop.guard.failsafe, (0.0, 0.0))
        self.road_codec = JointStateCodec((ROAD_ENTRY,), 1, 1, 0)
        self.state_pub = self.add_publisher(STATE)
        self.diag_pub = self.add_publisher(DIAGNOSTICS)
        self.clock_pub = self.add_publisher(CLOCK) if self.lockstep else None
        rt = not self.lockstep
        wake = self.lockstep  # realtime: the tick reads the newest of each, it does not wake per message
        self.road_in = self.add_input(
            ROAD, self._on_road if wake else None, qos=input_qos(ROAD, realtime=rt), wake=wake
        )
        # realtime: every command that came in during the period is taken at the tick (each one counted by
        # the guard, the newest valid one applied), so the queue holds a few periods, not only the newest
        cmd_qos = input_qos(VALVE_CMD, realtime=rt, keep=RT_COMMAND_DEPTH)
        self.cmd_in = self.add_input(VALVE_CMD, self._on_command if wake else None, qos=cmd_qos, wake=wake)
        self.estop_in = self.add_input(ESTOP, self._on_estop if wake else None, wake=wake)
        self.every(self.cfg.diagnostics_period, self._publish_diagnostics)
        self._created, self._started, self._finished = time.monotonic(), None, None
        self._state_due = False
        self._sent = 0.0
        self._waiting_road_since = 0.0
        self._t0_ns = 0
        self.every(START_CHECK_S, self._try_start, first_in_s=0.0)
        self.get_logger().info(
            f"{params.model.value} plant, {self.cfg.mode.value}, {self.loop.n_steps} steps; waiting for peers"
        )

    # ---------------------------------------------------------------------------------- start

    def _try_start(self) -> None:
        if self._started is not None:
            return
        ready = (
            self.state_pub.subscribers() >= max(1, self.cfg.min_state_subscribers)
            and self.count_publishers(VALVE_CMD.name) >= 1
            and self.count_publishers(ROAD.name) >= 1
            and (self.clock_pub is None or self.clock_pub.subscribers() >= 1)
        )
        if not ready:
            if time.monotonic() - self._created > self.cfg.start_timeout:
                raise GraphError(
                    f"peers did not connect within start_timeout={self.cfg.start_timeout:g} s: the "
                    "plant needs the road and controller nodes and min_state_subscribers subscribers"
                )
            return
        self._started = time.monotonic()
        self.get_logger().info("peers connected: running")
        if self.lockstep:
            self._publish_period()
            self.every(CLOCK_RESEND_S, self._resend_clock)
        else:
            self._t0_ns = time.time_ns()
            self.start_tick(self.loop.params.integration.control_rate_hz, self._on_tick)

    # ------------------------------------------------------------------------------- lockstep

    def _publish_period(self) -> None:
        if self.loop.counters.steps % CLOCK_EVERY == 0:
            self.clock_pub.publish_raw(encode_clock(self.loop.t_ns))  # type: ignore[union-attr]
        self._state_due = True
        self._waiting_road_since = time.monotonic()
        self._publish_state_when_road_is_in()

    def _resend_clock(self) -> None:
        """Waiting for the road sample of this period for a while: the road node may have matched /clock
        after the tick went out, so tick again (it publishes only samples it has not sent yet)."""
        if self._state_due and not self.loop.done and time.monotonic() - self._waiting_road_since > CLOCK_RESEND_S:
            self.clock_pub.publish_raw(encode_clock(self.loop.t_ns))  # type: ignore[union-attr]

    def _publish_state_when_road_is_in(self) -> None:
        if self._state_due and self.loop.has_road():
            self._state_due = False
            self.loop.write_state(self.writer)
            self._sent = time.perf_counter()
            self.state_pub.publish_raw(self.state_codec.encode(self.loop.t_ns))

    def _try_step(self) -> None:
        if self.loop.ready():
            self.loop.step()
            if self.loop.done:
                self._end()
            else:
                self._publish_period()

    def _on_road(self, data: bytes, _info: dict[str, int]) -> None:
        self._offer_road(data)
        self._publish_state_when_road_is_in()
        self._try_step()

    def _on_command(self, data: bytes, _info: dict[str, int]) -> None:
        self._offer_command(data, self.loop.t, latency_s=time.perf_counter() - self._sent)
        self._try_step()

    def _on_estop(self, data: bytes, _info: dict[str, int]) -> None:
        active = decode_bool(data)
        self.loop.guard.estop(active)
        self.get_logger().warn(f"emergency stop {'ACTIVE: valves fail-safe' if active else 'released'}")

    # ------------------------------------------------------------------------------- realtime

    def _on_tick(self, _deadline_ns: int) -> None:
        now_ns = time.time_ns()  # the ROS system clock: stamps, the guard's clock and the peers' clocks agree
        now_s = s_from_ns(now_ns)
        if (road := self.road_in.latest()) is not None:
            self._offer_road(road[0], now_s)
        for data, _info in self.estop_in.take_all():
            self._on_estop(data, _info)
        for data, info in self.cmd_in.take_all():
            received = info.get("received_timestamp", 0)
            self._offer_command(data, now_s, received_ns=received or None)
        self.loop.check_answered()
        self.loop.realtime_tick(s_from_ns(now_ns - self._t0_ns), now_s)
        self.loop.write_state(self.writer)
        self.state_pub.publish_raw(self.state_codec.encode(now_ns))
        self.loop.state_published(now_ns)
        if self.loop.done:
            self._end()

    # ------------------------------------------------------------------------------- messages

    def _offer_road(self, data: bytes, now_s: float | None = None) -> None:
        stamp = self.road_codec.decode(data)
        if stamp is not None:
            self.loop.offer_road(stamp, (float(self.road_codec.position[0]), float(self.road_codec.velocity[0])), now_s)
            return
        try:
            m = decode_joint_state(data)
            k = m.names.index(ROAD_ENTRY)
            self.loop.offer_road(m.stamp_ns, (float(m.position[k]), float(m.velocity[k])), now_s)
        except (ValueError, IndexError):
            self.get_logger().warn(
                "road message without a 'road' position and velocity ignored", throttle_duration_sec=1.0
            )

    def _offer_command(
        self, data: bytes, now_s: float, *, latency_s: float | None = None, received_ns: int | None = None
    ) -> None:
        stamp = self.cmd_codec.decode(data)
        if stamp is not None:
            if received_ns is not None:
                latency_s = s_from_ns(received_ns - stamp)
            ok = self.loop.offer_areas(self.cmd_codec.position.copy(), stamp, now_s, latency_s=latency_s)
        else:  # another layout (entries in another order, extra entries): matched by name, or rejected
            try:
                m = decode_joint_state(data)
            except ValueError:
                self.get_logger().warn("undecodable valve command ignored", throttle_duration_sec=1.0)
                return
            if received_ns is not None:
                latency_s = s_from_ns(received_ns - m.stamp_ns)
            arrays = JointArrays(m.names, m.position, m.velocity, m.effort, m.stamp_ns)
            ok = self.loop.offer_command(arrays, now_s, latency_s=latency_s)
        if not ok:
            reason = self.loop.guard_status(now_s).last_reason
            self.get_logger().warn(
                f"valve command not applied: {reason or 'stamped for another period'}", throttle_duration_sec=1.0
            )

    # ----------------------------------------------------------------------------- reporting

    def _now_s(self) -> float:
        return self.loop.t if self.lockstep else s_from_ns(time.time_ns())

    def _report(self) -> tuple[str, str, dict[str, object]]:
        wall = ((self._finished or time.monotonic()) - self._started) if self._started else 0.0
        level, message, values = self.loop.report(self._now_s(), wall, started=self._started is not None)
        if self.schedule is not None:
            values.update(self.schedule.diagnostics())
        return level, message, values

    def report(self) -> dict[str, Any]:
        return dict(self._report()[2])

    def _publish_diagnostics(self) -> None:
        level, message, values = self._report()
        self.diag_pub.publish(diagnostics(time.time_ns(), PLANT_STATUS, level, message, values))

    def _end(self) -> None:
        self._finished = time.monotonic()
        self._publish_diagnostics()
        self.finish()


main = main_for(PlantNode)

if __name__ == "__main__":
    main()
