"""``sava-estimator``: completes a rig's NaN-holed /sava/state into the full state on /sava/state_estimate.

Between ``sava-valve-driver`` and ``sava-controller`` (``state_topic:=/sava/state_estimate``). Each rig
sample wakes the node: its channels (:class:`~sava_ros.estimation.channels.ChannelReader`) and the valve
areas held over the period (the newest /sava/valve_cmd, a polled input) go through one
:class:`~sava_ros.estimation.kalman.KalmanEstimator` update, and the estimate leaves with the sample's stamp,
so the controller's state-age watchdog and the command's latency stamp work as with the plant. The filter's
own clock counts samples (``sample_clock``): the driver stamps a sample with its host time, which jitters
by up to a period on a loaded machine, and a late tick read as a two-period gap would put the prediction a
period ahead of the rig. While the
channels left cannot support the estimate (the filter's health rule) nothing is published: the
controller's state goes stale, it stops commanding, and the driver's watchdog sends the valves to the
fail-safe opening, the existing path. /diagnostics says why (``reason``), with the innovation statistics,
gated samples, missing channels and the estimate's standard deviation per state (``std_<state>``).
docs/estimation.md section 8.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from sava_ros.bag.cdr import JointStateCodec, decode_joint_state
from sava_ros.contract import (
    DIAGNOSTICS,
    STATE,
    STATE_ESTIMATE,
    VALVE_CMD,
    VALVE_ENTRIES,
    JointArrays,
    Mode,
    StateWriter,
    input_qos,
    s_from_ns,
    state_names,
    unpack_command,
)
from sava_ros.estimation.channels import ChannelReader, HeldAreas
from sava_ros.estimation.kalman import KalmanEstimator
from sava_ros.estimation.model import MEASURED
from sava_ros.models import sava as hyd
from sava_ros.models.layout import layout_for
from sava_ros.nodes.messages import diagnostics
from sava_ros.nodes.runtime import LoopNode, main_for
from sava_ros.runconfig import EstimatorRunConfig, node_parameter_classes

#: While waiting for the estimate's subscribers: how often to look again [s].
START_CHECK_S = 0.01


class EstimatorNode(LoopNode):
    #: The dataclasses its ROS parameters are generated from (``--help`` lists them).
    PARAMETERS = node_parameter_classes()["sava_estimator"]

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_estimator")
        params, self.cfg = self.configure(EstimatorRunConfig)
        channels = self.cfg.channels or MEASURED
        self.est = KalmanEstimator(params, self.cfg.estimator, channels=channels)
        self.est.warm_up()  # the Riccati solves of the expected channels now, not in the loop
        self.names = state_names(layout_for(params.model))
        n = len(self.names)
        self.in_codec = JointStateCodec(self.names, n, n, n)
        self.out_codec = JointStateCodec(self.names, n, n, n)
        c = self.out_codec
        self.writer = StateWriter(params, c.position, c.velocity, c.effort)
        self.writer.write(np.zeros(self.est.layout.size), 0.0)  # load its compiled kinematics now, not in the loop
        self.reader = ChannelReader(self.names, use=channels)
        self._readers: dict[tuple[str, ...], ChannelReader] = {self.reader.names: self.reader}
        self._use = channels
        self.cmd_codec = JointStateCodec(VALVE_ENTRIES, 2, 0, 0)
        self.held = HeldAreas(hyd.passive_areas(params), self.cfg.command_timeout)
        self.published = self.withheld = self.unreadable = 0
        # the estimate's standard deviations (the filter's steady-state covariance of the last sample's channel
        # pattern): /diagnostics std_<state>, as JointState has no field left for them
        self.std = np.full(self.est.layout.size, np.nan)
        self._std_keys = [(f"std_{name}", k) for k, name in enumerate(self.est.layout.names[: self.est.n])]
        self._was_healthy: bool | None = None
        rt = self.cfg.mode is Mode.REALTIME
        self.pub = self.add_publisher(STATE_ESTIMATE)
        self.diag_pub = self.add_publisher(DIAGNOSTICS)
        self.cmd_in = self.add_input(VALVE_CMD, qos=input_qos(VALVE_CMD, realtime=rt), wake=False)
        self._subscribed = False
        self.every(START_CHECK_S, self._try_subscribe, first_in_s=0.0)
        self._count_clock = self.cfg.sample_clock == "count"
        self._dt = params.integration.dt
        self.every(self.cfg.diagnostics_period, self._publish_diagnostics)
        self.get_logger().info(f"estimator on {', '.join(channels)}; {self.est.reason}")

    def _try_subscribe(self) -> None:
        """Subscribe the rig's state once the estimate has its ``min_subscribers`` (at once by default)."""
        if self._subscribed or self.pub.subscribers() < self.cfg.min_subscribers:
            return
        self._subscribed = True
        # every sample, in order, in both modes: a sample dropped for a newer one is a period predicted blind
        self.add_input(STATE, self._on_state)

    def _take_commands(self) -> None:
        for data, _info in self.cmd_in.take_all():
            stamp = self.cmd_codec.decode(data)
            if stamp is not None:
                self.held.offer(self.cmd_codec.position, s_from_ns(stamp))
                continue
            try:
                m = decode_joint_state(data)
            except ValueError:
                continue
            self.held.offer(
                unpack_command(JointArrays(m.names, m.position, m.velocity, m.effort, m.stamp_ns)),
                s_from_ns(m.stamp_ns),
            )

    def _channels(self, data: bytes) -> tuple[np.ndarray, int] | None:
        stamp = self.in_codec.decode(data)
        if stamp is not None:
            c = self.in_codec
            return self.reader.read(c.position, c.velocity, c.effort), stamp
        try:  # another entry order or set: by name
            m = decode_joint_state(data)
        except ValueError:
            return None
        reader = self._readers.get(m.names)
        if reader is None:
            reader = self._readers[m.names] = ChannelReader(m.names, use=self._use)
        return reader.read(m.position, m.velocity, m.effort), m.stamp_ns

    def _on_state(self, data: bytes, _info: dict[str, int]) -> None:
        self._take_commands()
        got = self._channels(data)
        if got is None:
            self.unreadable += 1
            self.get_logger().error("undecodable /sava/state ignored", throttle_duration_sec=1.0)
            return
        y, stamp = got
        t = s_from_ns(stamp)
        t_filter = self.est.counters.updates * self._dt if self._count_clock else t
        x, self.std = self.est.update(t_filter, y, self.held.at(t))
        healthy, reason = self.est.health()
        if healthy != self._was_healthy:
            # two call sites: rclpy refuses to change the severity of one call site between calls
            if healthy:
                self.get_logger().info(f"estimate healthy: {reason}")
            else:
                self.get_logger().error(f"estimate UNHEALTHY, not publishing: {reason}")
            self._was_healthy = healthy
        if not healthy:
            self.withheld += 1
            return
        self.writer.write(x, self.est.road_estimate)
        self.pub.publish_raw(self.out_codec.encode(stamp))
        self.published += 1

    def report(self) -> dict[str, Any]:
        c = self.est.counters
        healthy, reason = self.est.health()
        return {
            "updates": c.updates,
            "published": self.published,
            "withheld": self.withheld,
            "unreadable": self.unreadable,
            "healthy": healthy,
            "reason": reason,
            "missing_samples": c.missing_samples,
            "gated_samples": c.outliers,
            "missed_periods": c.missed_periods,
            "patterns_solved": c.patterns_solved,
            "stale_commands": self.held.stale,
            **{f"innovation_rms_{k}": v for k, v in c.normalised_innovation_rms().items()},
            **{key: float(self.std[k]) for key, k in self._std_keys},
        }

    def _publish_diagnostics(self) -> None:
        values = self.report()
        if self.est.counters.updates == 0:
            level, message = "warn", "no rig state received yet"
        elif values["healthy"]:
            level, message = "ok", str(values["reason"])
        else:
            level, message = "error", f"not publishing: {values['reason']}"
        self.diag_pub.publish(diagnostics(time.time_ns(), "sava/estimator", level, message, values))


main = main_for(EstimatorNode)

if __name__ == "__main__":
    main()
