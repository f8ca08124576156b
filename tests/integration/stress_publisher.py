"""Publish N JointState messages on /stress as fast as possible once a subscriber is matched; print N.

Reliable, with a history as deep as the burst: the middleware keeps every sample until the recorder has
acknowledged it, so the publisher never blocks and a recorder that falls behind catches up from its queue.
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from sava_ros.nodes.messages import joint_state


def main() -> None:
    n = int(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("stress_publisher")
    qos = QoSProfile(depth=n, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, "/stress", qos)
    deadline = time.monotonic() + 60.0
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    msg = joint_state([f"j{k}" for k in range(7)], [0.0] * 7, [0.0] * 7, [0.0] * 7)
    t0 = time.perf_counter()
    retries = 0
    for k in range(n):
        msg.header.stamp.nanosec = k % 1_000_000_000
        msg.header.stamp.sec = k // 1_000_000_000
        while True:
            try:
                pub.publish(msg)
                break
            except RCLError:  # the reader's queue is full: FastDDS refused after blocking; try again
                retries += 1
                time.sleep(0.001)
    rate = n / (time.perf_counter() - t0)
    pub.wait_for_all_acked()
    print(f"sent {n} rate {rate:.0f} retries {retries}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
