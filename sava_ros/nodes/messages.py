"""Message conversions between the contract's pure arrays and ROS messages (the nodes' only glue)."""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState

from sava_ros.contract import JointArrays
from sava_ros.nodes.runtime import joint_arrays, joint_state, time_msg

LEVELS = {
    "ok": DiagnosticStatus.OK,
    "warn": DiagnosticStatus.WARN,
    "error": DiagnosticStatus.ERROR,
    "stale": DiagnosticStatus.STALE,
}


def to_msg(arrays: JointArrays) -> JointState:
    return joint_state(arrays.names, arrays.position, arrays.velocity, arrays.effort, arrays.stamp_ns)


def from_msg(msg: JointState) -> JointArrays:
    return JointArrays(*joint_arrays(msg))


def diagnostics(stamp_ns: int, name: str, level: str, message: str, values: Mapping[str, object]) -> DiagnosticArray:
    """One-status DiagnosticArray; values are formatted with str()."""
    status = DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id="sava_ros")
    status.values = [KeyValue(key=k, value=f"{v:.6g}" if isinstance(v, float) else str(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = time_msg(stamp_ns)
    arr.status = [status]
    return arr
