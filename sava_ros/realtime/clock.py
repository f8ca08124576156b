"""Absolute deadlines on CLOCK_MONOTONIC, and what a fixed-rate loop measures about its own ticks.

A periodic loop that sleeps *for* a period drifts by its own work and wakes late by the scheduler's
latency each time; one that sleeps *until* the k-th deadline ``t0 + k * period`` keeps the rate whatever
each tick cost (the ROS 2 real-time working group's ``minimal_realtime_loop``). ``clock_nanosleep`` with
``TIMER_ABSTIME`` is that sleep; it is called through ctypes (Python's ``time.sleep`` takes a duration).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import time

from sava_ros.realtime.stats import LatencyStats

CLOCK_MONOTONIC = time.CLOCK_MONOTONIC
TIMER_ABSTIME = 1
_EINTR = 4


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _libc_sleeper():  # type: ignore[no-untyped-def]
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.clock_nanosleep
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.POINTER(_Timespec)]
    fn.restype = ctypes.c_int
    return fn


_clock_nanosleep = _libc_sleeper()


def monotonic_ns() -> int:
    return time.clock_gettime_ns(CLOCK_MONOTONIC)


def sleep_until_ns(deadline_ns: int) -> None:
    """Sleep until CLOCK_MONOTONIC reaches ``deadline_ns`` (returns at once for a past deadline).

    ``clock_nanosleep(TIMER_ABSTIME)`` (the GIL is released while it sleeps); where libc has none, a
    relative ``time.sleep`` (one clock read of error)."""
    if _clock_nanosleep is None:
        remaining = deadline_ns - monotonic_ns()
        if remaining > 0:
            time.sleep(remaining / 1e9)
        return
    ts = _Timespec(deadline_ns // 1_000_000_000, deadline_ns % 1_000_000_000)
    while _clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None) == _EINTR:
        pass


class Schedule:
    """The deadlines ``t0 + k * period`` of a fixed-rate loop, and its own timing statistics.

    :meth:`next_deadline` returns the next deadline that is not already past: a tick that overran skips
    the deadlines it missed (counted in :attr:`missed`) instead of bursting to catch up; the caller decides
    what a missed period means (the plant integrates it, see ``PlantLoop.realtime_tick``). :meth:`woke`
    records how late a wake-up was against its deadline (the loop's jitter, reported in /diagnostics).
    """

    def __init__(self, period_ns: int, t0_ns: int | None = None) -> None:
        if period_ns <= 0:
            raise ValueError(f"period must be > 0 ns, got {period_ns}")
        self.period_ns = int(period_ns)
        self.t0_ns = monotonic_ns() if t0_ns is None else int(t0_ns)
        self.k = 0  # index of the deadline last returned
        self.ticks = 0
        self.missed = 0
        self.lateness = LatencyStats()

    def deadline(self, k: int) -> int:
        return self.t0_ns + k * self.period_ns

    def next_deadline(self, now_ns: int | None = None) -> int:
        """The next deadline after the current one; skips (and counts) the ones already past."""
        now = monotonic_ns() if now_ns is None else now_ns
        k = self.k + 1
        if self.deadline(k) + self.period_ns <= now:  # a whole period or more behind: skip
            behind = (now - self.t0_ns) // self.period_ns
            self.missed += int(behind) - k + 1
            k = int(behind) + 1
        self.k = k
        return self.deadline(k)

    def woke(self, deadline_ns: int, now_ns: int | None = None) -> int:
        """Record a wake-up for ``deadline_ns``; returns its lateness [ns]."""
        late = (monotonic_ns() if now_ns is None else now_ns) - deadline_ns
        self.ticks += 1
        self.lateness.add(late / 1e9)
        return late

    def diagnostics(self) -> dict[str, object]:
        """Tick count, missed deadlines and the wake-up lateness p50/p99/max [ms]."""
        return {"ticks": self.ticks, "missed_deadlines": self.missed, **self.lateness.diagnostics_ms("tick_late")}
