"""``sava topic hz``: the statistics ``ros2 topic hz`` prints, over the intervals between receive times.

Same definitions as ros2topic's ``ROSTopicHz``: over the last ``window`` intervals, average rate = 1 / mean
interval, min / max interval, standard deviation of the intervals (population, /n); ``window`` printed is
the number of messages the intervals span. Times are the middleware's receive times [ns], not the moment
Python got to the message, so a tool that is late to take its messages does not distort the figures.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

#: ros2 topic hz's default window (messages).
DEFAULT_WINDOW = 10_000


@dataclass(frozen=True)
class RateStats:
    rate_hz: float
    min_s: float
    max_s: float
    std_s: float
    window: int  # messages the statistics span

    def format(self) -> str:
        """``ros2 topic hz``'s two lines."""
        return (
            f"average rate: {self.rate_hz:.3f}\n"
            f"\tmin: {self.min_s:.3f}s max: {self.max_s:.3f}s std dev: {self.std_s:.5f}s window: {self.window}"
        )


class RateWindow:
    """Receive times of the last ``window`` + 1 messages (bounded: flat memory at any rate). ``add`` is a
    deque append, the cheapest thing Python does per message; the statistics are computed when asked."""

    def __init__(self, window: int = DEFAULT_WINDOW, *, span_s: float | None = None) -> None:
        if window < 1:
            raise ValueError(f"window must be at least 1 interval, got {window}")
        self._times: deque[int] = deque(maxlen=window + 1)
        self.span_ns = None if span_s is None else round(span_s * 1e9)
        self.count = 0  # messages ever added

    def add(self, t_ns: int) -> None:
        self._times.append(t_ns)
        self.count += 1

    def _recent(self, now_ns: int | None) -> np.ndarray:
        times = np.fromiter(self._times, dtype=np.int64, count=len(self._times))
        if self.span_ns is not None and now_ns is not None:
            times = times[times >= now_ns - self.span_ns]
        return times

    def stats(self, now_ns: int | None = None) -> RateStats | None:
        """The statistics, or None before two messages (with ``span_s``: two within the span before now)."""
        times = self._recent(now_ns)
        if len(times) < 2:
            return None
        deltas = np.diff(times) / 1e9
        mean = float(np.mean(deltas))
        return RateStats(
            rate_hz=1.0 / mean if mean > 0 else 0.0,
            min_s=float(np.min(deltas)),
            max_s=float(np.max(deltas)),
            std_s=float(np.sqrt(np.mean((deltas - mean) ** 2))),
            window=len(times),
        )
