"""``sava-valve-driver`` as a real process: the plant's contract over the sim backend and over the serial
backend talking to the fake device on a pseudo-terminal; the watchdog takes the valves to fail-safe."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np
import pytest

from sava_ros.contract import DIAGNOSTICS, STATE, VALVE_CMD, pack_command
from sava_ros.graph.launcher import Launcher, NodeSpec, node_argv
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams

pytestmark = pytest.mark.ros

TIMEOUT_S = 0.05  # the driver's command_timeout here


def drive(context: object, *, command: np.ndarray, seconds: float, then_silent: float) -> tuple[list, list]:
    """Publish ``command`` at 200 Hz for ``seconds``, then nothing for ``then_silent``; collect
    (receive time, valve areas) of /sava/state and the /diagnostics statuses meanwhile."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from sava_ros.nodes.messages import joint_state, qos_profile

    node = rclpy.create_node("driver_test", context=context)
    states: list[tuple[float, list[float]]] = []
    diags: list = []

    def on_state(m: JointState) -> None:  # by the driver's stamp (host time), not by when we got to it
        stamp = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
        states.append((stamp, [m.position[m.name.index("valve_seat")], m.position[m.name.index("valve_suspension")]]))

    node.create_subscription(JointState, STATE.name, on_state, qos_profile(STATE.qos))
    node.create_subscription(
        DiagnosticArray, DIAGNOSTICS.name, lambda m: diags.append(m.status[0]), qos_profile(DIAGNOSTICS.qos)
    )
    pub = node.create_publisher(JointState, VALVE_CMD.name, qos_profile(VALVE_CMD.qos))
    exe = SingleThreadedExecutor(context=context)
    exe.add_node(node)
    try:
        deadline = time.monotonic() + 60.0
        while not states and time.monotonic() < deadline:  # the driver is up
            exe.spin_once(timeout_sec=0.05)
        assert states, "the driver published no state"
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            c = pack_command(command, node.get_clock().now().nanoseconds)
            pub.publish(joint_state(c.names, c.position, stamp_ns=c.stamp_ns))
            exe.spin_once(timeout_sec=0.005)
        silent_from = time.monotonic()
        last_sent = node.get_clock().now().nanoseconds * 1e-9  # host time of the last command
        while time.monotonic() < silent_from + then_silent:
            exe.spin_once(timeout_sec=0.01)
    finally:
        exe.shutdown()
        node.destroy_node()
    return [(t - last_sent, a) for t, a in states], diags


def check_failsafe(states: list, command: np.ndarray) -> None:
    passive = np.array(hyd.passive_areas(PlantParams()))
    before = [a for t, a in states if -0.5 < t < 0.0]
    late = [a for t, a in states if t > TIMEOUT_S + 0.3]
    assert before and np.allclose(before[-1], command, rtol=1e-6), "the commanded areas never reached the valves"
    assert late and np.allclose(late, passive, rtol=1e-6), "the valves did not go to the fail-safe opening"


def test_driver_with_the_sim_backend(launch: Callable[..., Launcher], rclpy_context: object) -> None:
    launch(
        [
            NodeSpec(
                "driver",
                node_argv(
                    "sava_ros.nodes.valve_driver",
                    params={"backend": "sim", "rate_hz": 500.0, "command_timeout": TIMEOUT_S},
                ),
            )
        ]
    )
    lim = hyd.area_limits(PlantParams())
    cmd = lim[:, 1]
    states, diags = drive(rclpy_context, command=cmd, seconds=1.5, then_silent=1.5)
    check_failsafe(states, cmd)
    assert any(d.message.startswith("timeout") for d in diags)  # the watchdog said so


def test_driver_with_the_serial_backend_and_the_fake_device(
    launch: Callable[..., Launcher], rclpy_context: object
) -> None:
    device = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sava_ros.hardware.fake_device",
            "--pty",
            "--rate",
            "200",
            "--command-timeout-ms",
            "200",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert device.stdout is not None
        port = device.stdout.readline().strip()
        assert port.startswith("/dev/")
        launch(
            [
                NodeSpec(
                    "driver",
                    node_argv(
                        "sava_ros.nodes.valve_driver",
                        params={
                            "backend": "serial",
                            "serial.port": port,
                            "rate_hz": 200.0,
                            "command_timeout": TIMEOUT_S,
                        },
                    ),
                )
            ]
        )
        lim = hyd.area_limits(PlantParams())
        cmd = np.array([lim[0, 0], lim[1, 1]])
        states, diags = drive(rclpy_context, command=cmd, seconds=1.5, then_silent=1.5)
        check_failsafe(states, cmd)
        keys = {kv.key for d in diags for kv in d.values}
        assert any(k.startswith("backend_") for k in keys) and "samples" in keys  # the serial link reports
    finally:
        device.terminate()
        device.wait(timeout=10)
