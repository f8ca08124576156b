"""Statistics a fixed-rate loop keeps about itself, with flat memory however long it runs."""

from __future__ import annotations

import numpy as np

#: Latency samples kept for the percentiles (a ring buffer: memory stays flat on long runs).
LATENCY_WINDOW = 20_000


class LatencyStats:
    """State-to-command latency [s] over the last LATENCY_WINDOW commands, plus counters."""

    def __init__(self) -> None:
        self._buf = np.zeros(LATENCY_WINDOW)
        self._n = 0

    def add(self, latency_s: float) -> None:
        self._buf[self._n % LATENCY_WINDOW] = latency_s
        self._n += 1

    @property
    def count(self) -> int:
        return self._n

    def percentiles(self) -> dict[str, float]:
        """p50, p99 and max [s]; NaN before the first sample."""
        if self._n == 0:
            return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
        data = self._buf[: min(self._n, LATENCY_WINDOW)]
        p50, p99 = np.percentile(data, [50, 99])
        return {"p50": float(p50), "p99": float(p99), "max": float(np.max(data))}

    def diagnostics_ms(self, prefix: str = "latency") -> dict[str, float]:
        """``{prefix}_p50_ms``, ``_p99_ms``, ``_max_ms``: the form /diagnostics and the run summaries use."""
        return {f"{prefix}_{k}_ms": round(1e3 * v, 4) for k, v in self.percentiles().items()}
