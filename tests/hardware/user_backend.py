"""A user's own backend, loaded by dotted path in the registry tests (it subclasses nothing)."""

from __future__ import annotations

import time
from types import TracebackType

import numpy as np

from sava_ros.hardware.base import Fault, Sample


class EchoBackend:
    """Echoes each written command back as the valve area feedback of the next sample."""

    def __init__(self, *, gain: float = 1.0) -> None:
        self.gain = gain
        self.is_open = False
        self._last: Sample | None = None

    def open(self) -> None:
        self.is_open = True

    def close(self) -> None:
        self.is_open = False

    def write_areas(self, areas: np.ndarray, t: float) -> None:
        self._last = Sample(
            t_device_ns=round(t * 1e9), t_host_ns=time.time_ns(), valve_area=self.gain * np.asarray(areas, dtype=float)
        )

    def read_sample(self, timeout: float) -> Sample | None:
        sample, self._last = self._last, None
        return sample

    def faults(self) -> list[Fault]:
        return []

    def diagnostics(self) -> dict[str, str]:
        return {"backend": "echo"}

    def __enter__(self) -> EchoBackend:
        self.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


class NotABackend:
    """Lacks every backend method."""
