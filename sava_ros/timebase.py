"""The one conversion between the two time representations of the project.

Bag and message times are integer nanoseconds (exact, as rosbag2 and ``builtin_interfaces/Time`` keep
them); the core computes in float seconds. Convert only with these helpers (the contract re-exports them).
"""

from __future__ import annotations

from enum import StrEnum

NS_PER_S = 1_000_000_000


def ns_from_s(t: float) -> int:
    """Float seconds -> integer nanoseconds, rounded to the nearest ns (not truncated)."""
    return round(t * NS_PER_S)


def s_from_ns(ns: float) -> float:
    """Integer nanoseconds -> float seconds."""
    return ns / NS_PER_S


def ns_from_stamp(sec: int, nanosec: int) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time`` (sec, nanosec), exact."""
    return int(sec) * NS_PER_S + int(nanosec)


class Mode(StrEnum):
    """How the graph keeps time: ``lockstep`` (sim time carried by the stamps; every period waits for its
    messages, so a run equals the offline simulation bit for bit) or ``realtime`` (wall clock, for HIL)."""

    LOCKSTEP = "lockstep"
    REALTIME = "realtime"
