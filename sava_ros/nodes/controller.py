"""``sava-controller``: takes /sava/state, runs the chosen controller, publishes /sava/valve_cmd.

``state_topic:=/sava/state_estimate`` takes the state from ``sava-estimator`` instead (on a rig, whose own
/sava/state lacks what no sensor measures).

Lockstep: one command per state message (one per control period of sim time), stamped with the state's
stamp. Realtime: by default each state is answered at once (the plant's tick sets the rate); with
``trigger:=timer`` a tick at the control rate commands from the newest state. A state older than
``max_state_age`` is not commanded on (it says so), and the plant's watchdog takes the valves to
fail-safe. The logic is :class:`sava_ros.sim.loops.ControllerLoop`; states arrive and commands leave as
serialized bytes (``JointStateCodec``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from sava_ros.bag.cdr import JointStateCodec, decode_joint_state
from sava_ros.contract import (
    DIAGNOSTICS,
    TOPICS_BY_NAME,
    VALVE_CMD,
    VALVE_ENTRIES,
    JointArrays,
    Mode,
    StateReader,
    input_qos,
    s_from_ns,
    unpack_state,
)
from sava_ros.control import make_controller
from sava_ros.control.lyapunov import LyapunovGains
from sava_ros.errors import ControlError
from sava_ros.models.layout import layout_for
from sava_ros.nodes.messages import diagnostics
from sava_ros.nodes.runtime import LoopNode, main_for
from sava_ros.plant.step import initial_state
from sava_ros.runconfig import ControllerRunConfig, node_parameter_classes
from sava_ros.sim.loops import ControllerLoop

#: While the first command waits for its subscribers: how often to look again [s].
MATCH_RETRY_S = 0.01


class ControllerNode(LoopNode):
    """The ``sava-controller`` node (see the module doc)."""

    #: The dataclasses its ROS parameters are generated from (``--help`` lists them).
    PARAMETERS = node_parameter_classes()["sava_controller"]

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_controller")
        params, self.cfg = self.configure(ControllerRunConfig)
        options = {}
        if self.cfg.gains_file:
            if self.cfg.controller != "lyapunov":
                raise ControlError("gains_file applies to the lyapunov controller only")
            options["gains"] = LyapunovGains.load(self.cfg.gains_file)
        controller = make_controller(self.cfg.controller, params, self.cfg.case, **options)
        controller.compute(0.0, initial_state(params))  # load the compiled law now, not on the first state
        controller.reset()
        self.layout = layout_for(params.model)
        self.loop = ControllerLoop(controller, self.layout, max_state_age=self.cfg.max_state_age)
        self.lockstep = self.cfg.mode is Mode.LOCKSTEP
        self.reader = StateReader(self.layout)
        n = len(self.reader.names)
        self.state_codec = JointStateCodec(self.reader.names, n, n, n)
        self.cmd_codec = JointStateCodec(VALVE_ENTRIES, 2, 0, 0)
        self._x = np.zeros(self.layout.size)
        self._pending: bytes | None = None
        self._matched = False  # the first command went out: no more waiting for subscribers
        self.pub = self.add_publisher(VALVE_CMD)
        self.diag_pub = self.add_publisher(DIAGNOSTICS)
        state_topic = TOPICS_BY_NAME[self.cfg.state_topic]  # checked by ControllerRunConfig: STATE_TOPICS
        self.add_input(state_topic, self._on_state, qos=input_qos(state_topic, realtime=not self.lockstep))
        self.on_state = self.lockstep or self.cfg.trigger == "state"
        if not self.on_state:
            self.start_tick(params.integration.control_rate_hz, self._on_tick)
        self.every(self.cfg.diagnostics_period, self._publish_diagnostics)
        self.every(MATCH_RETRY_S, self._flush)
        self.get_logger().info(
            f"{controller.name} controller, case {self.cfg.case}, {self.cfg.mode.value}, state from {state_topic.name}"
        )

    def _now_s(self) -> float:
        return s_from_ns(time.time_ns())

    def _on_state(self, data: bytes, _info: dict[str, int]) -> None:
        stamp = self.state_codec.decode(data)
        if stamp is not None:
            c = self.state_codec
            x = self.reader.read(c.position, c.velocity, c.effort, self._x)  # refilled in place: the newest
        else:  # another entry order, or extra entries: by name
            try:
                m = decode_joint_state(data)
                stamp = m.stamp_ns
                x = unpack_state(self.layout, JointArrays(m.names, m.position, m.velocity, m.effort, m.stamp_ns))
            except (ValueError, KeyError) as err:
                self.get_logger().error(
                    f"state message unreadable or lacking entry {err}: is the plant running "
                    f"the {self.layout.kind.value} model?",
                    throttle_duration_sec=1.0,
                )
                return
        self.loop.offer_state(x, stamp)
        if self.on_state:
            self._publish(s_from_ns(stamp) if self.lockstep else self._now_s())

    def _on_tick(self, _deadline_ns: int) -> None:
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
        self.cmd_codec.position[:] = areas
        self._pending = self.cmd_codec.encode(stamp)
        self._flush()

    def _flush(self) -> None:
        """Publish the pending command; the first one waits until the publisher has min_subscribers (the
        recorder matched too). Only the first: a subscriber that dies later must not stop control."""
        if self._pending is None:
            return
        if not self._matched and self.pub.subscribers() < self.cfg.min_subscribers:
            return  # MATCH_RETRY_S housekeeping tries again
        self._matched = True
        self.pub.publish_raw(self._pending)
        self._pending = None

    def _values(self) -> dict[str, Any]:
        return {
            "commands": self.loop.commands,
            "stale_skips": self.loop.stale_skips,
            "rejected_states": self.loop.rejected_states,
            "state_age_s": self.loop.state_age(self._now_s()),
        }

    def report(self) -> dict[str, Any]:
        return self._values()

    def _publish_diagnostics(self) -> None:
        values = self._values()
        stale = values["state_age_s"] > self.cfg.max_state_age and not self.lockstep
        self.diag_pub.publish(
            diagnostics(
                time.time_ns(),
                "sava/controller",
                "warn" if stale else "ok",
                "state stale: not commanding" if stale else "running",
                values,
            )
        )


main = main_for(ControllerNode)

if __name__ == "__main__":
    main()
