"""The valve backend interface: what the valve driver needs from a rig (real, simulated or a user's own).

A backend takes valve areas and gives back sensor samples. The valve-driver node puts every command
through :class:`~sava_ros.safety.CommandGuard` first and then calls :meth:`ValveBackend.write_areas`;
which backend it talks to is one string (``"sim"``, ``"serial"`` or ``"package.module:ClassName"``) given
to :func:`sava_ros.hardware.registry.make_backend`, so swapping the simulated plant for a rig is a configuration change.

A :class:`Sample` holds only what a rig can measure, in the sign conventions of ``/sava/state``
(:mod:`sava_ros.contract`): stroke = extension of the actuator (seat: x_a - x_s, suspension: x_s - x_u),
stroke rate its time derivative, pressure dP as in Eq. (4), absolute body accelerations. A channel the rig
does not have is NaN. :func:`state_from_sample` maps a sample to the ``/sava/state`` entries.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from enum import StrEnum
from types import TracebackType
from typing import Any, Protocol, Self, runtime_checkable

import numpy as np

from sava_ros.contract import ACCEL_BODIES, ACTUATOR_ENTRIES, CHANNELS, VALVE_ENTRIES, JointArrays, state_names
from sava_ros.models.layout import LUMPED, StateLayout

_SLICES = {
    "stroke": slice(0, 2),
    "stroke_rate": slice(2, 4),
    "pressure": slice(4, 6),
    "acceleration": slice(6, 9),
    "valve_area": slice(9, 11),
}


def _frozen(a: Any, n: int, name: str) -> np.ndarray:
    out = np.array(a, dtype=float).reshape(-1)
    if out.shape != (n,):
        raise ValueError(f"Sample.{name} must have {n} values, got shape {np.shape(a)}")
    out.setflags(write=False)
    return out


def _nan(n: int) -> np.ndarray:
    return np.full(n, np.nan)


@dataclass(frozen=True)
class Sample:
    """One sensor sample of the rig. Arrays are read-only; NaN = not measured.

    ``t_device_ns`` is the device clock (monotonic, since its boot); ``t_host_ns`` the host's
    ``time.time_ns()`` when the sample arrived, so latency and clock drift can be read from a log.
    """

    t_device_ns: int
    t_host_ns: int
    seq: int = 0  # device sequence number of the sample frame (0 for backends without one)
    stroke: np.ndarray = field(default_factory=lambda: _nan(2))  # (2,) seat, suspension [m]
    stroke_rate: np.ndarray = field(default_factory=lambda: _nan(2))  # (2,) [m/s]
    pressure: np.ndarray = field(default_factory=lambda: _nan(2))  # (2,) dP [Pa]
    acceleration: np.ndarray = field(default_factory=lambda: _nan(3))  # (3,) seat, sprung, unsprung [m/s^2]
    valve_area: np.ndarray = field(default_factory=lambda: _nan(2))  # (2,) measured orifice area [m^2]
    cmd_seq: int | None = None  # sequence number of the last command the device had applied, if it says

    def __post_init__(self) -> None:
        for name, sl in _SLICES.items():
            object.__setattr__(self, name, _frozen(getattr(self, name), sl.stop - sl.start, name))

    @classmethod
    def from_channels(
        cls, values: np.ndarray, *, t_device_ns: int, t_host_ns: int, seq: int = 0, cmd_seq: int | None = None
    ) -> Sample:
        """A sample from the (len(CHANNELS),) vector in CHANNELS order."""
        v = np.asarray(values, dtype=float)
        if v.shape != (len(CHANNELS),):
            raise ValueError(f"expected {len(CHANNELS)} channel values, got shape {v.shape}")
        return cls(
            t_device_ns=t_device_ns,
            t_host_ns=t_host_ns,
            seq=seq,
            cmd_seq=cmd_seq,
            **{name: v[sl] for name, sl in _SLICES.items()},
        )

    def channels(self) -> np.ndarray:
        """The (len(CHANNELS),) vector in CHANNELS order (inverse of :meth:`from_channels`)."""
        return np.concatenate([getattr(self, name) for name in _SLICES])


class FaultCode(StrEnum):
    """Why a backend raised a fault (the valve driver publishes them on /diagnostics)."""

    SILENCE = "silence"  # no sample within the timeout: read_sample returns None
    CORRUPT = "corrupt"  # frames rejected (CRC, COBS, length); counted, never raised
    PROTOCOL = "protocol"  # a valid frame that makes no sense here (unknown type, bad payload)
    SEQUENCE = "sequence"  # frames lost (sequence gap)
    RESET = "reset"  # the device restarted; the backend re-handshakes
    VERSION = "version"  # protocol version mismatch
    DEVICE = "device"  # the device reported a fault of its own (FAULT message)
    FAILSAFE = "failsafe"  # the device went to its own fail-safe opening (its command watchdog)
    NAK = "nak"  # the device refused a host frame
    OVERRUN = "overrun"  # samples dropped because nobody read them
    IO = "io"  # the port failed (unplugged, permission)


@dataclass(frozen=True)
class Fault:
    """One fault event. ``t_host_ns`` is ``time.time_ns()`` when the host noticed it."""

    code: FaultCode
    message: str
    t_host_ns: int
    device_code: int | None = None  # the device's own fault code, for FaultCode.DEVICE and NAK reasons

    @classmethod
    def now(cls, code: FaultCode, message: str, device_code: int | None = None) -> Fault:
        return cls(code=code, message=message, t_host_ns=time.time_ns(), device_code=device_code)


@runtime_checkable
class ValveBackend(Protocol):
    """What the valve driver calls. Methods are called from one thread (the driver's).

    - ``open()`` connects (and handshakes); raises :class:`HardwareError` when the rig is not usable.
    - ``write_areas(areas, t)`` sets the two valve areas [m^2] (seat, suspension), already checked and
      clamped by the safety layer; ``t`` is the driver's clock [s].
    - ``read_sample(timeout)`` returns the oldest unread sample, waiting at most ``timeout`` [s], or None.
    - ``faults()`` returns the faults raised since the previous call (each is reported once).
    - ``diagnostics()`` key/value counters for /diagnostics (strings, as DiagnosticStatus wants them).
    """

    def open(self) -> None: ...

    def close(self) -> None: ...

    def write_areas(self, areas: np.ndarray, t: float) -> None: ...

    def read_sample(self, timeout: float) -> Sample | None: ...

    def faults(self) -> list[Fault]: ...

    def diagnostics(self) -> dict[str, str]: ...

    def __enter__(self) -> Self: ...

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None: ...


class BackendBase(ABC):
    """The context-manager part every backend shares (``with make_backend(...) as b:`` opens and closes)."""

    @abstractmethod
    def open(self) -> None: ...

    @abstractmethod
    def close(self) -> None: ...

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def state_from_sample(sample: Sample, layout: StateLayout = LUMPED, *, stamp_ns: int | None = None) -> JointArrays:
    """The /sava/state arrays a rig can fill from one sample; NaN where the rig cannot measure.

    Body positions and velocities are absolute (inertial) quantities no rig sensor gives: NaN. Body
    efforts are the accelerometers (NaN for bodies without one, e.g. the ISO human masses); actuator
    entries are stroke / stroke rate / dP; valve positions the area feedback. The stamp defaults to the
    host receive time (``time.time_ns()``, the ROS system clock), so that the command's stamp, the guard's
    clock and the other topics of a bag share one time base; the device time stays in the Sample. See
    docs/hardware.md for what this means for the full-state Lyapunov controller.
    """
    names = state_names(layout)
    index = {n: k for k, n in enumerate(names)}
    position, velocity, effort = _nan(len(names)), _nan(len(names)), _nan(len(names))
    for body, acc in zip(ACCEL_BODIES, sample.acceleration, strict=True):
        if body in index:
            effort[index[body]] = acc
    for i, name in enumerate(ACTUATOR_ENTRIES):
        k = index[name]
        position[k], velocity[k], effort[k] = sample.stroke[i], sample.stroke_rate[i], sample.pressure[i]
    for i, name in enumerate(VALVE_ENTRIES):
        position[index[name]] = sample.valve_area[i]
    return JointArrays(names, position, velocity, effort, sample.t_host_ns if stamp_ns is None else stamp_ns)
