"""The tuner's settings, apart from the tuner so that ``sava tune --help`` shows its defaults without numpy."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TuneSettings:
    swell_duration: float = 5.0  # s
    noise_duration: float = 20.0  # s
    speed_kmh: float = 50.0
    seed: int = 0
    maxiter: int = 25
    popsize: int = 12
