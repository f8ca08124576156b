"""The hardware side of the valve driver: the backend interface, a simulated rig, the serial protocol,
a serial backend and a fake device (pure Python, no ROS). See ``docs/hardware.md``."""

from sava_ros.hardware.base import CHANNELS, Fault, FaultCode, Sample, ValveBackend, state_from_sample
from sava_ros.hardware.errors import (
    DeviceResetError,
    DeviceTimeoutError,
    HardwareError,
    ProtocolError,
    VersionMismatchError,
)
from sava_ros.hardware.options import ResetPolicy, SerialOptions, SimOptions
from sava_ros.hardware.registry import BACKENDS, make_backend

__all__ = [
    "BACKENDS",
    "CHANNELS",
    "DeviceResetError",
    "DeviceTimeoutError",
    "Fault",
    "FaultCode",
    "HardwareError",
    "ProtocolError",
    "ResetPolicy",
    "Sample",
    "SerialOptions",
    "SimOptions",
    "ValveBackend",
    "VersionMismatchError",
    "make_backend",
    "state_from_sample",
]
