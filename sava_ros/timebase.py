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


# ----------------------------------------------------------------- valid ranges of time-like inputs
# The one place that bounds every time-like input: ``param_field`` (models/params.py) gives every field
# in seconds or hertz these bounds unless it sets tighter ones, the nodes' ROS parameter ranges and the
# CLI's option checks (``sava_ros/cli/options.py``) are generated from those fields, so nothing starts on a
# value outside them.

#: Longest time span [s] a run, timeout, period, age or lag may have: one hour. Offline, an hour at 1 kHz
#: holds ~0.4 GB of time series; a rig that must run longer runs until stopped (the valve driver's
#: ``duration`` 0).
MAX_TIME_S = 3600.0
#: Shortest positive time span [s]: 1 us, below which no clock, timer or loop of the project resolves.
MIN_TIME_S = 1e-6
#: Fastest loop, publisher or /clock rate [Hz]: a 10 us period, beyond what a Python loop keeps.
MAX_RATE_HZ = 100_000.0
#: Fastest /clock of ``sava bag play --clock`` [Hz]: one tick per millisecond of wall time (rosbag2's
#: default is 40 Hz); a faster clock only starves the player (1e9 Hz played one message in 36 s).
MAX_CLOCK_HZ = 1000.0
#: Largest playback speed factor of ``sava bag play --rate``.
MAX_PLAYBACK_RATE = 1000.0
#: How far in the receiver's future a command may be stamped [s] before the safety layer refuses it:
#: hosts synchronised by NTP/PTP agree within milliseconds; a stamp beyond this is a bad clock or a forgery
#: and would give a negative latency.
FUTURE_STAMP_TOLERANCE_S = 0.05
