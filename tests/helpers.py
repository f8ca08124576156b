"""Small test fixtures shared by the core tests (roads with exact shapes, parameter variants)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from sava_ros.models.params import PlantParams


@dataclasses.dataclass(frozen=True)
class SineRoad:
    """x_d = X sin(2 pi f t), for frequency-response tests."""

    freq: float
    amplitude: float = 0.005
    name: str = "sine"

    def displacement(self, t: Any) -> np.ndarray:
        return self.amplitude * np.sin(2 * np.pi * self.freq * np.asarray(t, dtype=float))

    def velocity(self, t: Any) -> np.ndarray:
        w = 2 * np.pi * self.freq
        return self.amplitude * w * np.cos(w * np.asarray(t, dtype=float))


@dataclasses.dataclass(frozen=True)
class FlatRoad:
    name: str = "flat"

    def displacement(self, t: Any) -> np.ndarray:
        return np.zeros_like(np.asarray(t, dtype=float))

    def velocity(self, t: Any) -> np.ndarray:
        return np.zeros_like(np.asarray(t, dtype=float))


def with_integration(params: PlantParams, **changes: Any) -> PlantParams:
    return params.replace(integration=dataclasses.replace(params.integration, **changes))
