"""Errors of the hardware side: a backend could not reach, understand or trust the rig.

All derive from :class:`HardwareError` (a :class:`~sava_ros.errors.SavaError` and an ``OSError``, so the
CLI prints one line and callers catching ``OSError`` around I/O keep working). A lower-level error (a
``serial.SerialException``) is re-raised as one of these with its cause.
"""

from __future__ import annotations

from sava_ros.errors import SavaError


class HardwareError(SavaError, OSError):
    """A valve backend cannot be built, opened, written or read."""


class DeviceTimeoutError(HardwareError, TimeoutError):
    """The device did not answer within the timeout (no HELLO on open, silence while running)."""


class ProtocolError(HardwareError):
    """Bytes that are not a valid frame or message (bad COBS, CRC mismatch, wrong length, unknown type).

    ``reason`` is a short key the frame parser counts by (``cobs``, ``crc``, ``length``, ``short``,
    ``overlong``, ``payload``, ``type``, ``value``).
    """

    def __init__(self, message: str, *, reason: str = "payload") -> None:
        super().__init__(message)
        self.reason = reason


class VersionMismatchError(HardwareError):
    """The device speaks a protocol major version other than the host's: flash matching firmware."""


class DeviceResetError(HardwareError):
    """The device restarted (unsolicited HELLO, new boot id, clock running backwards)."""
