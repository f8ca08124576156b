"""Conversions between ROS messages and the core's pure data: QoS, stamps, JointState, diagnostics.

The control loop's hot path does not build message objects: it publishes and takes serialized CDR
(``sava_ros.bag.cdr.JointStateCodec``). These helpers serve everything off that path (diagnostics, tests,
tools) and state what the wire format means.
"""

from __future__ import annotations

import array
from collections.abc import Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from sava_ros.contract import NS_PER_S, JointArrays, QosSpec

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}


def qos_profile(spec: QosSpec) -> QoSProfile:
    """The rclpy profile of a contract :class:`QosSpec` (the contract stays pure data)."""
    return QoSProfile(
        reliability=_RELIABILITY[spec.reliability],
        durability=_DURABILITY[spec.durability],
        history=_HISTORY[spec.history],
        depth=spec.depth,
    )


def time_msg(stamp_ns: int) -> TimeMsg:
    """``builtin_interfaces/Time`` of integer nanoseconds (exact; no float on the way)."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return TimeMsg(sec=sec, nanosec=nanosec)


def stamp_ns(stamp: TimeMsg) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def _doubles(values: Sequence[float] | np.ndarray) -> array.array[float]:
    # array('d') is the type rclpy stores and the only one it accepts without a per-element check.
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def joint_state(
    names: Sequence[str],
    position: Sequence[float] | np.ndarray,
    velocity: Sequence[float] | np.ndarray = (),
    effort: Sequence[float] | np.ndarray = (),
    stamp_ns: int = 0,
) -> JointState:
    """A ``sensor_msgs/JointState``; each array is empty or as long as ``names`` (a ValueError otherwise)."""
    msg = JointState()
    msg.header.stamp = time_msg(stamp_ns)
    msg.name = list(names)
    n = len(msg.name)
    for field, values in (("position", position), ("velocity", velocity), ("effort", effort)):
        arr = _doubles(values)
        if len(arr) not in (0, n):
            raise ValueError(f"JointState {field} has {len(arr)} values for {n} names")
        setattr(msg, field, arr)
    return msg


def joint_arrays(msg: JointState) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray, int]:
    """``(names, position, velocity, effort, stamp_ns)`` of a JointState; arrays are float64 copies."""
    return (
        tuple(msg.name),
        np.array(msg.position, dtype=np.float64),
        np.array(msg.velocity, dtype=np.float64),
        np.array(msg.effort, dtype=np.float64),
        stamp_ns(msg.header.stamp),
    )


def clock_msg(t_ns: int) -> Clock:
    return Clock(clock=time_msg(t_ns))


def to_msg(arrays: JointArrays) -> JointState:
    return joint_state(arrays.names, arrays.position, arrays.velocity, arrays.effort, arrays.stamp_ns)


def from_msg(msg: JointState) -> JointArrays:
    return JointArrays(*joint_arrays(msg))


LEVELS = {
    "ok": DiagnosticStatus.OK,
    "warn": DiagnosticStatus.WARN,
    "error": DiagnosticStatus.ERROR,
    "stale": DiagnosticStatus.STALE,
}

#: Longest value a /diagnostics entry carries: a value comes from the loop (or from a peer's message, e.g. a
#: rejected command's reason), and a diagnostics array must stay small whatever arrives.
MAX_VALUE_CHARS = 200


def _text(value: object) -> str:
    text = f"{value:.6g}" if isinstance(value, float) else str(value)
    return text if len(text) <= MAX_VALUE_CHARS else text[: MAX_VALUE_CHARS - 3] + "..."


def diagnostics(stamp_ns: int, name: str, level: str, message: str, values: Mapping[str, object]) -> DiagnosticArray:
    """One-status DiagnosticArray; values are formatted with str() (floats to 6 digits), bounded in length."""
    status = DiagnosticStatus(level=LEVELS[level], name=name, message=_text(message), hardware_id="sava_ros")
    status.values = [KeyValue(key=k, value=_text(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = time_msg(stamp_ns)
    arr.status = [status]
    return arr
