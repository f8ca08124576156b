"""The estimator's inputs from the graph's messages (pure: arrays in, arrays out).

:class:`ChannelReader` is the inverse of :func:`sava_ros.hardware.base.state_from_sample`: it reads the rig's
channel vector (:data:`~sava_ros.contract.CHANNELS` order) back out of a ``/sava/state`` message by entry
name: strokes, stroke rates and dP from the actuator entries, accelerations from the body efforts, valve
areas from the valve positions. An entry the message lacks gives NaN, the filter's "not measured", so a
model without one of the bodies (or a rig without a sensor) needs no special case.

:class:`HeldAreas` answers "which areas did the valves hold over the period that ends at this sample?",
the filter's other input: the newest ``/sava/valve_cmd`` if it is fresh, otherwise the fail-safe opening the
driver's watchdog has gone to, so the prediction follows what the valves really did.
"""

from __future__ import annotations

import math

import numpy as np

from sava_ros.contract import ACCEL_BODIES, ACTUATOR_ENTRIES, CHANNELS, VALVE_ENTRIES

#: (channel, array, entry) of every channel: array 0 = position, 1 = velocity, 2 = effort.
_SOURCES: tuple[tuple[str, int, str], ...] = (
    *((f"stroke_{a}", 0, e) for a, e in zip(("seat", "suspension"), ACTUATOR_ENTRIES, strict=True)),
    *((f"stroke_rate_{a}", 1, e) for a, e in zip(("seat", "suspension"), ACTUATOR_ENTRIES, strict=True)),
    *((f"dp_{a}", 2, e) for a, e in zip(("seat", "suspension"), ACTUATOR_ENTRIES, strict=True)),
    *((f"acc_{b}", 2, b) for b in ACCEL_BODIES),
    *((f"area_{a}", 0, e) for a, e in zip(("seat", "suspension"), VALVE_ENTRIES, strict=True)),
)


class ChannelReader:
    """Channel vectors from ``/sava/state`` arrays whose entries are ``names`` (index work done once).

    ``use`` restricts the channels to those a rig has: the others read as NaN even when the message has a
    value, so the estimator runs on the channel set it was configured for (e.g. to rehearse a rig without
    accelerometers on the simulated one).
    """

    def __init__(self, names: tuple[str, ...] | list[str], use: tuple[str, ...] = CHANNELS) -> None:
        unknown = [c for c in use if c not in CHANNELS]
        if unknown:
            raise ValueError(f"unknown channel {unknown[0]!r}; valid: {', '.join(CHANNELS)}")
        index = {n: k for k, n in enumerate(names)}
        picks = [(CHANNELS.index(c), arr, index[entry]) for c, arr, entry in _SOURCES if c in use and entry in index]
        self.names = tuple(names)
        self._to = [np.array([c for c, a, _k in picks if a == arr], dtype=np.int64) for arr in range(3)]
        self._from = [np.array([k for _c, a, k in picks if a == arr], dtype=np.int64) for arr in range(3)]
        self._out = np.full(len(CHANNELS), np.nan)

    def read(self, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> np.ndarray:
        """The (len(CHANNELS),) channel vector (a new array; NaN = not measured)."""
        out = self._out.copy()
        for to, frm, arr in zip(self._to, self._from, (position, velocity, effort), strict=True):
            if to.size:
                out[to] = np.asarray(arr, dtype=float)[frm]
        return out


class HeldAreas:
    """The valve areas [m^2] held over the period ending at a sample, from the commands seen so far.

    A command counts while the sample is at most ``timeout`` [s] newer than the command's stamp (the
    stamp of the state it answered, ``/sava/valve_cmd``); after that, and before the first command, the
    valves sit at ``failsafe`` (the passive opening the driver's watchdog commands).
    """

    def __init__(self, failsafe: tuple[float, float], timeout: float) -> None:
        self.failsafe = (float(failsafe[0]), float(failsafe[1]))
        self.timeout = timeout
        self._areas = self.failsafe
        self._stamp: float | None = None
        self.stale = 0  # samples answered with the fail-safe opening although a command had been seen

    def offer(self, areas: np.ndarray | tuple[float, float], stamp_s: float) -> bool:
        """Take a command; a non-finite one is ignored (the driver's guard refuses it too)."""
        a = (float(areas[0]), float(areas[1]))
        if not (math.isfinite(a[0]) and math.isfinite(a[1])):
            return False
        self._areas, self._stamp = a, stamp_s
        return True

    def at(self, t_s: float) -> tuple[float, float]:
        if self._stamp is None:
            return self.failsafe
        if t_s - self._stamp > self.timeout:
            self.stale += 1
            return self.failsafe
        return self._areas
