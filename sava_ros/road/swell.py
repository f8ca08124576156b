"""The ride swell of the paper's TEST 1 and TEST 2 (Section 5, Fig. 4) as a closed-form bump.

Fig. 4 (the swell's geometry) is missing from the available text, so its shape is an assumption: one
period of a (1 - cos) bump of height ``height`` over a road length ``length``, met at ``speed`` after
``delay`` seconds of flat road (start distance = ``speed * delay``), so the car first sits still at its
static equilibrium. With s(t) = speed * (t - delay) and 0 <= s <= length::

    x_d(t)  = height / 2 * (1 - cos(2 pi s / length))
    x'_d(t) = height / 2 * (2 pi speed / length) * sin(2 pi s / length)

and x_d = x'_d = 0 elsewhere. The velocity is the exact time derivative of the displacement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sava_ros.road.base import PAPER_SPEED, FloatArray, as_times, check_non_negative, check_positive


@dataclass(frozen=True)
class RideSwell:
    """A single (1 - cos) bump; the defaults are the one place the swell is tuned."""

    height: float = 0.04
    """Peak height of the bump [m]. 4 cm: a noticeable but not harsh swell (assumption, Fig. 4 missing)."""
    length: float = 5.0
    """Road length of the bump [m]. 5 m at 50 km/h lasts 0.36 s (2.8 Hz, near the seat/body modes)."""
    delay: float = 0.2
    """Time [s] of flat road before the bump starts, so the run starts at rest."""
    speed: float = PAPER_SPEED
    """Vehicle speed [m/s]; the paper's 50 km/h."""
    name: str = "swell"

    def __post_init__(self) -> None:
        check_non_negative("height", self.height)
        check_positive("length", self.length)
        check_non_negative("delay", self.delay)
        check_positive("speed", self.speed)

    @property
    def duration(self) -> float:
        """Time [s] the tyre takes to cross the bump."""
        return self.length / self.speed

    @property
    def end_time(self) -> float:
        """Time [s] after which the road is flat again."""
        return self.delay + self.duration

    def _phase(self, t: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Bump phase 2 pi s / length [rad] and the mask of times on the bump."""
        phase = 2.0 * np.pi * self.speed * (t - self.delay) / self.length
        on = (phase >= 0.0) & (phase <= 2.0 * np.pi)
        return phase, on

    def displacement(self, t: ArrayLike) -> FloatArray:
        phase, on = self._phase(as_times(t))
        return np.where(on, 0.5 * self.height * (1.0 - np.cos(phase)), 0.0)

    def velocity(self, t: ArrayLike) -> FloatArray:
        phase, on = self._phase(as_times(t))
        amp = 0.5 * self.height * 2.0 * np.pi * self.speed / self.length
        return np.where(on, amp * np.sin(phase), 0.0)

    def sample(self, t: float) -> tuple[float, float]:
        phase = 2.0 * math.pi * self.speed * (float(t) - self.delay) / self.length
        if not 0.0 <= phase <= 2.0 * math.pi:
            return 0.0, 0.0
        amp = 0.5 * self.height * 2.0 * math.pi * self.speed / self.length
        return 0.5 * self.height * (1.0 - math.cos(phase)), amp * math.sin(phase)
