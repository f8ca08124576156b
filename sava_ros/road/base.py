"""The road-profile interface and the helpers every profile shares.

A road profile is the vertical input under the tyre as a function of time: displacement x_d(t) [m] and
velocity x'_d(t) [m/s] (the paper's ``x_d`` and ``x'_d``, Eqs. (1)-(3)). Before t = 0 and after a finite
record ends the road is flat: the displacement is held at its end value and the velocity is 0.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sava_ros.errors import ParameterError
from sava_ros.files import quote

FloatArray = NDArray[np.float64]

#: The paper's test speed (Section 5.1, "the vehicle is traveling at 50Km/hr"), in m/s.
PAPER_SPEED = 50.0 / 3.6


@runtime_checkable
class RoadProfile(Protocol):
    """What the plant, the offline simulator and the ROS road node need from a road."""

    @property
    def name(self) -> str:
        """Registry spec of the profile, e.g. ``"swell"``, ``"iso8608-C"``, ``"csv:PATH"``."""
        ...

    def displacement(self, t: ArrayLike) -> FloatArray:
        """Road displacement x_d [m] at times ``t`` [s]; same shape as ``t``."""
        ...

    def velocity(self, t: ArrayLike) -> FloatArray:
        """Road velocity x'_d [m/s] at times ``t`` [s]; same shape as ``t``."""
        ...

    def sample(self, t: float) -> tuple[float, float]:
        """``(x_d [m], x'_d [m/s])`` at one time ``t`` [s], without array overhead."""
        ...


def as_times(t: ArrayLike) -> FloatArray:
    """Times as a float64 array (a 0-d array for a scalar), so every profile is vectorised alike."""
    return np.asarray(t, dtype=np.float64)


def check_positive(field: str, value: float) -> None:
    """Raise :class:`ParameterError` unless ``value`` is a finite number > 0."""
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ParameterError(field, f"must be a finite number > 0, got {quote(value)}")


def check_non_negative(field: str, value: float) -> None:
    """Raise :class:`ParameterError` unless ``value`` is a finite number >= 0."""
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
        raise ParameterError(field, f"must be a finite number >= 0, got {quote(value)}")


class GriddedRoad:
    """Evaluation of a road stored as samples ``(t_k, x_k, v_k)`` on an increasing time grid.

    Displacement and velocity are linearly interpolated (:func:`numpy.interp`). Outside the grid the
    road is flat: displacement held at the first / last sample, velocity 0. Subclasses set ``_t``,
    ``_x`` and ``_v`` (float64 arrays of equal length >= 2) once, in ``__post_init__``.
    """

    _t: FloatArray
    _x: FloatArray
    _v: FloatArray

    def displacement(self, t: ArrayLike) -> FloatArray:
        return np.asarray(np.interp(as_times(t), self._t, self._x), dtype=np.float64)

    def velocity(self, t: ArrayLike) -> FloatArray:
        tt = as_times(t)
        v = np.interp(tt, self._t, self._v, left=0.0, right=0.0)
        return np.asarray(v, dtype=np.float64)

    def sample(self, t: float) -> tuple[float, float]:
        tf = float(t)
        return float(np.interp(tf, self._t, self._x)), float(np.interp(tf, self._t, self._v, left=0.0, right=0.0))

    @property
    def end_time(self) -> float:
        """Time [s] of the last sample; the road is flat after it."""
        return float(self._t[-1])
