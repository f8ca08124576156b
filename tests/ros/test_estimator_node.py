"""``sava-estimator`` as a real process: it completes a simulated rig's NaN-holed /sava/state into a full
state whose velocities match the simulated plant's truth, and with a channel set that cannot support an
estimate it publishes none, so the controller stops commanding and the driver holds the fail-safe."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest

from sava_ros.contract import DIAGNOSTICS, STATE, STATE_ESTIMATE, JointArrays, pack_state, state_names
from sava_ros.estimation.channels import ChannelReader
from sava_ros.estimation.kalman import KalmanEstimator
from sava_ros.estimation.model import MEASURED
from sava_ros.graph.launcher import Launcher, NodeSpec, node_argv
from sava_ros.hardware.base import state_from_sample
from sava_ros.hardware.sim_backend import SimBackend
from sava_ros.models import sava as hyd
from sava_ros.models.layout import LUMPED
from sava_ros.models.params import PlantParams

pytestmark = pytest.mark.ros

#: Samples sent (2 s at 1 kHz); velocities are compared over the second half, after the filter's start-up.
N_SAMPLES = 2000
#: Velocity error RMS over the velocity's own RMS: the offline filter gives 2-6 % (docs/estimation.md
#: section 6); 20 % leaves room for a short record on a different road, yet fails an open-loop guess (~100 %).
VELOCITY_ERROR_RATIO = 0.2
#: Samples with only the strokes (an unsupported channel set: no estimate), then as many with every channel.
DROPPED = 200
#: How long the node gets to answer a chunk of samples (2-core machine under load).
CHUNK_TIMEOUT_S = 20.0


def _wait(exe: object, predicate: Callable[[], bool], timeout: float) -> bool:
    end = time.monotonic() + timeout
    while not predicate() and time.monotonic() < end:
        exe.spin_once(timeout_sec=0.01)  # type: ignore[attr-defined]
    return predicate()


def _values(status: object) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}  # type: ignore[attr-defined]


def test_estimator_completes_a_rig_state(launch: Callable[..., Launcher], rclpy_context: object) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from sava_ros.nodes.messages import joint_state, qos_profile

    launch(
        [
            NodeSpec(
                "estimator",
                node_argv("sava_ros.nodes.estimator", params={"mode": "lockstep", "diagnostics_period": 0.2}),
            )
        ]
    )
    params = PlantParams()
    rig = SimBackend(params, road="white-noise", duration=3.0, sensor_model="rig")
    node = rclpy.create_node("estimator_test", context=rclpy_context)
    got: dict[int, np.ndarray] = {}
    diags: list = []
    # the same filter as the node's, fed what the node reads: its std is the one the node must publish
    mirror = KalmanEstimator(params)
    reader = ChannelReader(state_names(LUMPED), use=MEASURED)
    std = np.zeros(0)

    def feed(msg: JointArrays) -> None:
        nonlocal std
        y = reader.read(msg.position, msg.velocity, msg.effort)
        _x, std = mirror.update(mirror.counters.updates * params.integration.dt, y, passive)

    def on_estimate(m: JointState) -> None:
        assert np.all(np.isfinite(m.position)) and np.all(np.isfinite(m.velocity))
        got[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = np.array(m.velocity)

    node.create_subscription(JointState, STATE_ESTIMATE.name, on_estimate, qos_profile(STATE_ESTIMATE.qos))
    node.create_subscription(
        DiagnosticArray,
        DIAGNOSTICS.name,
        lambda m: diags.extend(s for s in m.status if s.name == "sava/estimator"),
        qos_profile(DIAGNOSTICS.qos),
    )
    pub = node.create_publisher(JointState, STATE.name, qos_profile(STATE.qos))
    exe = SingleThreadedExecutor(context=rclpy_context)
    exe.add_node(node)
    truth: dict[int, np.ndarray] = {}
    passive = np.array(hyd.passive_areas(params))
    try:
        assert _wait(exe, lambda: pub.get_subscription_count() >= 1, 60.0), "the estimator never subscribed"
        assert _wait(exe, lambda: node.count_publishers(STATE_ESTIMATE.name) >= 1, 30.0)
        rig.open()
        for k in range(N_SAMPLES):
            sample = rig.read_sample(0.0)
            assert sample is not None
            # stamps = sim time, one dt apart: the filter's sample count and the stamps agree
            msg = state_from_sample(sample, LUMPED, stamp_ns=sample.t_device_ns)
            truth[msg.stamp_ns] = pack_state(params, rig.plant.x, rig.road.sample(rig.plant.t), 0).velocity
            feed(msg)
            pub.publish(joint_state(msg.names, msg.position, msg.velocity, msg.effort, stamp_ns=msg.stamp_ns))
            rig.write_areas(passive, 0.0)  # no /sava/valve_cmd: the estimator holds the fail-safe opening
            if k % 200 == 199:  # stay well inside the topic's depth of 1000
                assert _wait(exe, lambda k=k: len(got) >= k + 1 - 50, CHUNK_TIMEOUT_S), f"{len(got)} of {k + 1}"
        # the first estimate can go out before the estimator's publisher has matched this subscription (its
        # match is not visible from here; volatile QoS): one of them may be missing, never more
        assert _wait(exe, lambda: len(got) >= N_SAMPLES - 1, CHUNK_TIMEOUT_S), f"{len(got)} estimates of {N_SAMPLES}"
        # the rig loses everything but its strokes for DROPPED samples, then gets them back
        phases: dict[str, list[int]] = {"strokes only": [], "recovered": []}
        for phase in phases:
            for _ in range(DROPPED):
                sample = rig.read_sample(0.0)
                assert sample is not None
                msg = state_from_sample(sample, LUMPED, stamp_ns=sample.t_device_ns)
                if phase == "strokes only":
                    msg.velocity[:], msg.effort[:] = np.nan, np.nan
                phases[phase].append(msg.stamp_ns)
                feed(msg)
                pub.publish(joint_state(msg.names, msg.position, msg.velocity, msg.effort, stamp_ns=msg.stamp_ns))
                rig.write_areas(passive, 0.0)
        last = phases["recovered"][-1]
        assert _wait(exe, lambda: last in got, CHUNK_TIMEOUT_S), "no estimate after the channels came back"
        total = str(N_SAMPLES + 2 * DROPPED)
        done = lambda: any(_values(d).get("updates") == total for d in diags)  # noqa: E731
        assert _wait(exe, done, CHUNK_TIMEOUT_S), "no /diagnostics after the last sample"
    finally:
        rig.close()
        exe.shutdown()
        node.destroy_node()
    # the published standard deviations are the filter's (sqrt of the diagonal of its steady-state covariance
    # for the channels of the last sample), per state of the paper's X
    final = next(_values(d) for d in diags if _values(d).get("updates") == total)
    names_x = LUMPED.names[: LUMPED.n_paper]
    published = np.array([float(final[f"std_{n}"]) for n in names_x])
    np.testing.assert_allclose(published, std[: LUMPED.n_paper], rtol=1e-5)
    assert np.all(published > 0) and published[names_x.index("dP1")] < 1e6
    withheld = sum(s in got for s in phases["strokes only"])
    assert withheld == 0, f"{withheld} estimates published from the strokes alone (unhealthy)"
    assert sum(s in got for s in phases["recovered"]) >= DROPPED - 5  # healthy again at once: gains are cached
    names = state_names(LUMPED)
    bodies = [names.index(b) for b in ("seat", "sprung", "unsprung")]
    stamps = [s for s in sorted(truth)[N_SAMPLES // 2 :] if s in got]
    est = np.array([got[s][bodies] for s in stamps])
    ref = np.array([truth[s][bodies] for s in stamps])
    ratio = np.sqrt(np.mean((est - ref) ** 2, axis=0)) / np.sqrt(np.mean(ref**2, axis=0))
    print(f"velocity error RMS / RMS (seat, sprung, unsprung): {np.round(ratio, 3)}")
    assert np.all(ratio < VELOCITY_ERROR_RATIO), f"velocity error RMS / RMS per body: {ratio}"


def test_unsupported_channels_publish_nothing_and_the_valves_go_failsafe(
    launch: Callable[..., Launcher], rclpy_context: object
) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from sava_ros.nodes.messages import qos_profile

    rt = {"mode": "realtime"}
    launch(
        [
            NodeSpec(
                "driver",
                node_argv(
                    "sava_ros.nodes.valve_driver",
                    params={"backend": "sim", "sim.sensor_model": "rig", "sim.road": "white-noise", "rate_hz": 500.0},
                ),
            ),
            NodeSpec(
                "estimator",
                node_argv(
                    "sava_ros.nodes.estimator",
                    params={**rt, "channels": ["stroke_seat", "stroke_suspension"], "diagnostics_period": 0.2},
                ),
            ),
            NodeSpec(
                "controller",
                node_argv(
                    "sava_ros.nodes.controller",
                    params={**rt, "state_topic": STATE_ESTIMATE.name, "min_subscribers": 0},
                ),
            ),
        ]
    )
    node = rclpy.create_node("estimator_failsafe_test", context=rclpy_context)
    areas: list[list[float]] = []
    estimates: list[object] = []
    diags: list = []

    def on_state(m: JointState) -> None:
        areas.append([m.position[m.name.index("valve_seat")], m.position[m.name.index("valve_suspension")]])

    node.create_subscription(JointState, STATE.name, on_state, qos_profile(STATE.qos))
    node.create_subscription(JointState, STATE_ESTIMATE.name, estimates.append, qos_profile(STATE_ESTIMATE.qos))
    node.create_subscription(
        DiagnosticArray,
        DIAGNOSTICS.name,
        lambda m: diags.extend(s for s in m.status if s.name == "sava/estimator"),
        qos_profile(DIAGNOSTICS.qos),
    )
    exe = SingleThreadedExecutor(context=rclpy_context)
    exe.add_node(node)
    try:
        said = lambda: any(d.message.startswith("not publishing") for d in diags)  # noqa: E731
        assert _wait(exe, said, 60.0), f"the estimator never reported unhealthy: {[d.message for d in diags[-3:]]}"
        n0 = len(areas)
        _wait(exe, lambda: len(areas) >= n0 + 500, 10.0)  # a second of the driver after the verdict
    finally:
        exe.shutdown()
        node.destroy_node()
    assert not estimates, f"{len(estimates)} estimates published while unhealthy"
    passive = np.array(hyd.passive_areas(PlantParams()))
    late = np.array(areas[n0:])
    assert len(late) >= 100 and np.allclose(late, passive, rtol=1e-3), "the valves left the fail-safe opening"
