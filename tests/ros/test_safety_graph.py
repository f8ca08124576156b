"""The safety layer under the real nodes in separate processes (realtime mode, private DDS domain):
killing the controller drives the valves to fail-safe within the watchdog timeout, restarting it resumes
control; NaN, inf, negative, oversized and wrong-length commands never reach the plant's valves."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from sava_ros.bag import open_bag
from sava_ros.contract import PLANT_STATUS, STATE, VALVE_CMD, pack_command
from sava_ros.graph.launcher import Launcher, NodeSpec, node_argv
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams

pytestmark = pytest.mark.ros

TIMEOUT_S = 0.02  # the plant's command_timeout in these tests
#: Fail-safe must follow the last command within the timeout plus scheduling slack of a loaded 2-core
#: machine (timer jitter, the plant's tick, the recorder's receive stamp).
FAILSAFE_SLACK_S = 0.15
KILL_LAG_S = 0.05  # how long a SIGKILLed process may still publish after kill() returns (scheduling)


def states(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    """(stamps [s], valve areas (N, 2)) of the recorded /sava/state."""
    b = open_bag(bag)
    t, a = [], []
    for m in b.messages(["/sava/state"]):
        d = b.decode(m)
        t.append(d.header.stamp.sec + 1e-9 * d.header.stamp.nanosec)
        a.append([d.position[d.name.index("valve_seat")], d.position[d.name.index("valve_suspension")]])
    order = np.argsort(t)
    return np.array(t)[order], np.array(a)[order]


def command_times(bag: Path) -> np.ndarray:
    b = open_bag(bag)
    return np.sort([m.publish_time_ns * 1e-9 for m in b.messages(["/sava/valve_cmd"])])  # send times


def plant_specs(bag: Path, duration: float, state_subscribers: int) -> list[NodeSpec]:
    """Recorder, road and plant; the plant starts once ``state_subscribers`` (recorder, controller) are in."""
    return [
        NodeSpec("recorder", node_argv("sava_ros.nodes.recorder", params={"path": str(bag)})),
        NodeSpec(
            "road",
            node_argv(
                "sava_ros.nodes.road",
                params={"mode": "realtime", "road": "white-noise", "duration": duration, "min_subscribers": 2},
            ),
        ),
        NodeSpec(
            "plant",
            node_argv(
                "sava_ros.nodes.plant",
                params={
                    "mode": "realtime",
                    "duration": duration,
                    "command_timeout": TIMEOUT_S,
                    "min_state_subscribers": state_subscribers,
                },
            ),
            finishes=True,
        ),
    ]


def controller_spec() -> NodeSpec:
    # holds its commands until the plant and the recorder are matched, so the bag has all of them
    return NodeSpec(
        "controller", node_argv("sava_ros.nodes.controller", params={"mode": "realtime", "min_subscribers": 2})
    )


def wait_for_states(context: object, n: int, timeout: float = 60.0) -> None:
    """Block until ``n`` /sava/state messages arrived here: the graph is running."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from sava_ros.nodes.messages import qos_profile

    node = rclpy.create_node("state_watch", context=context)
    got: list[int] = []
    node.create_subscription(JointState, STATE.name, lambda m: got.append(1), qos_profile(STATE.qos))
    exe = SingleThreadedExecutor(context=context)
    exe.add_node(node)
    deadline = time.monotonic() + timeout
    try:
        while len(got) < n and time.monotonic() < deadline:
            exe.spin_once(timeout_sec=0.1)
    finally:
        exe.shutdown()
        node.destroy_node()
    assert len(got) >= n, "the graph did not start"


def test_killed_controller_sends_the_valves_to_failsafe_and_a_new_one_resumes(
    tmp_path: Path, launch: Callable[..., Launcher], rclpy_context: object
) -> None:
    bag = tmp_path / "bag"
    graph = launch(plant_specs(bag, 14.0, 2))
    ctrl = launch([controller_spec()])
    wait_for_states(rclpy_context, 50)  # the graph runs
    time.sleep(1.5)  # under control for a while
    t_kill = time.time()
    os.killpg(ctrl.pids["controller"], signal.SIGKILL)
    # SIGKILL takes effect asynchronously: a command stamped in this window is the dead controller's last
    t_dead = time.time() + KILL_LAG_S
    time.sleep(0.2)
    assert ctrl.stop() == {"controller": -signal.SIGKILL}  # reaps it: it died of the SIGKILL
    time.sleep(1.5)
    launch([controller_spec()])
    graph.wait(timeout=120.0)
    graph.stop()
    t, areas = states(bag)
    cmd = command_times(bag)
    assert len(cmd) > 100, f"only {len(cmd)} commands recorded"
    gaps = np.diff(cmd)
    k = int(np.argmax(gaps))
    gap_at_kill = gaps[k] > 0.8 and cmd[k] < t_dead and t_kill < cmd[k + 1]
    assert gap_at_kill, "no gap in the commands where the controller was dead"
    t_last, t_back = cmd[k], cmd[k + 1]
    passive = np.array(hyd.passive_areas(PlantParams()))
    after = (t > t_last) & (t < t_back)
    at_failsafe = np.all(areas == passive, axis=1)
    first_failsafe = t[after & at_failsafe][0]
    time_to_failsafe = first_failsafe - t_last
    print(
        f"time to fail-safe after the last command was sent: {1e3 * time_to_failsafe:.1f} ms "
        f"(timeout {1e3 * TIMEOUT_S:g} ms)"
    )
    assert 0.0 < time_to_failsafe <= TIMEOUT_S + FAILSAFE_SLACK_S
    settled = after & (t > t_last + TIMEOUT_S + FAILSAFE_SLACK_S)
    assert np.all(at_failsafe[settled])  # stays fail-safe while no controller runs
    resumed = t > t_back + 0.2
    assert np.any(~at_failsafe[resumed]), "control did not resume with the new controller"


def test_bad_commands_never_reach_the_valves(
    tmp_path: Path, launch: Callable[..., Launcher], rclpy_context: object
) -> None:
    import rclpy
    from sensor_msgs.msg import JointState

    from sava_ros.nodes.messages import joint_state, qos_profile

    bag = tmp_path / "bag"
    node = rclpy.create_node("bad_commands", context=rclpy_context)
    pub = node.create_publisher(JointState, VALVE_CMD.name, qos_profile(VALVE_CMD.qos))
    # the plant starts once this node listens too, so it has discovered this node's publisher (under load a
    # 2 s run could end before it had)
    node.create_subscription(JointState, STATE.name, lambda _m: None, qos_profile(STATE.qos))
    graph = launch(plant_specs(bag, 2.0, 2))
    lim = hyd.area_limits(PlantParams())
    bad = [
        joint_state(("valve_seat", "valve_suspension"), [np.nan, 1e-6]),
        joint_state(("valve_seat", "valve_suspension"), [np.inf, 1e-6]),
        joint_state(("valve_seat",), [1e-6]),  # wrong length
        joint_state(("valve_seat", "valve_suspension", "valve_extra"), [1e-6, 1e-6, 1e-6]),
        joint_state(("other", "names"), [1e-6, 1e-6]),  # missing entries
    ]
    ragged = JointState(name=["valve_seat", "valve_suspension"], position=[1e-6])  # wrong length
    bad.append(ragged)
    clamped = [-1.0, 1.0]  # negative and oversized: clamped to [A_vmin, A_vmax]
    deadline = time.monotonic() + 60.0
    try:
        while graph.returncodes.get("plant") is None and time.monotonic() < deadline:
            for msg in bad:
                msg.header.stamp = node.get_clock().now().to_msg()
                pub.publish(msg)
            good = pack_command(np.array(clamped), node.get_clock().now().nanoseconds)
            pub.publish(joint_state(good.names, good.position, stamp_ns=good.stamp_ns))
            time.sleep(0.02)
    finally:
        node.destroy_node()
    graph.wait(timeout=60.0)
    graph.stop()
    _, areas = states(bag)
    assert len(areas) > 100
    assert np.all(np.isfinite(areas))
    assert np.all(areas >= lim[:, 0]) and np.all(areas <= lim[:, 1])
    assert np.any(np.all(areas == [lim[0, 0], lim[1, 1]], axis=1))  # the clamped command was applied
    b = open_bag(bag)
    diag = [b.decode(m) for m in b.messages(["/diagnostics"])]
    plant = [s for d in diag for s in d.status if s.name == PLANT_STATUS][-1]  # the plant's last status
    values = {kv.key: kv.value for kv in plant.values}
    assert int(values["rejected_non-finite"]) > 0 and int(values["rejected_wrong length"]) > 0
    assert int(values["rejected_missing entry"]) > 0
    assert int(values["commands_clamped"]) > 0
