"""Options of the built-in backends as frozen dataclasses: defaults, units and ranges defined once.

The backends take their defaults from these classes and validate through them; the valve-driver node
generates its ROS parameters from their fields (as every node does from its run config) and builds the
backend with ``make_backend(spec, **options.backend_options())``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from sava_ros.errors import ParameterError
from sava_ros.estimation.sensors import SensorParams
from sava_ros.files import quote
from sava_ros.hardware.base import CHANNELS
from sava_ros.models.params import Validated, param_field


class ResetPolicy(StrEnum):
    """What the serial backend does when the device resets mid-run."""

    RECOVER = "recover"  # report a fault, handshake again, carry on
    RAISE = "raise"  # also make the next write_areas raise DeviceResetError (a reset invalidates the run)


@dataclass(frozen=True)
class SerialOptions(Validated):
    """Options of :class:`~sava_ros.hardware.serial_backend.SerialBackend` (``port`` is required)."""

    port: str = field(
        default="",
        metadata={
            "unit": "-",
            "doc": "serial device, e.g. /dev/serial/by-id/usb-... (stable across replugs)",
            "source": "-",
        },
    )
    baudrate: int = param_field(
        115_200,
        "baud",
        "UART speed (USB CDC ignores it); see docs/hardware.md for what a sample rate needs",
        gt=0,
        source="-",
    )
    read_timeout: float = param_field(
        0.02, "s", "longest blocking read of the reader thread (bounds close())", gt=0.0, source="-"
    )
    handshake_timeout: float = param_field(
        2.0, "s", "open() waits this long for the device's HELLO", gt=0.0, source="-"
    )
    silence_timeout: float = param_field(0.25, "s", "no frame for this long is a silence fault", gt=0.0, source="-")
    max_queue: int = param_field(1000, "-", "unread samples kept (oldest dropped as overruns)", ge=1, source="-")
    on_reset: ResetPolicy = field(
        default=ResetPolicy.RECOVER,
        metadata={
            "unit": "-",
            "doc": "recover (fault, new handshake) or raise (the next write_areas raises)",
            "source": "-",
            "choices": [p.value for p in ResetPolicy],
        },
    )

    def _check(self) -> None:
        if not self.port:
            raise ParameterError("port", "must name the serial device of the rig, e.g. /dev/ttyACM0")

    def backend_options(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: The simulated rig's sensor models by name (SimOptions.sensor_model).
SENSOR_MODELS: dict[str, SensorParams] = {"ideal": SensorParams.ideal(), "rig": SensorParams()}


@dataclass(frozen=True)
class SimOptions(Validated):
    """Options of :class:`~sava_ros.hardware.sim_backend.SimBackend` other than the plant parameters."""

    road: str = field(
        default="swell", metadata={"unit": "-", "doc": "swell, white-noise, iso8608-A..H or csv:PATH", "source": "-"}
    )
    speed_kmh: float = param_field(50.0, "km/h", "vehicle speed", gt=0.0, le=300.0, source="-")
    duration: float = param_field(10.0, "s", "length of random road records", gt=0.0, source="-")
    seed: int = param_field(0, "-", "seed of the road and of the sensor noise", ge=0, source="-")
    valve_feedback: bool = field(
        default=True,
        metadata={
            "unit": "-",
            "doc": "the valves report their actual area (false: NaN, like valves without feedback)",
            "source": "-",
        },
    )
    sensor_model: str = field(
        default="ideal",
        metadata={
            "unit": "-",
            "doc": "ideal: exact channels; rig: the default sensor model of sava_ros.estimation.sensors "
            "(noise, bias, LVDT steps, one sample of latency; docs/estimation.md)",
            "source": "-",
            "choices": ["ideal", "rig"],
        },
    )
    noise_std: tuple[float, ...] = field(
        default=(),
        metadata={
            "unit": "channel units",
            "doc": "sensor noise standard deviation per channel in CHANNELS order "
            "(strokes m, rates m/s, dP Pa, accelerations m/s^2, areas m^2); empty = none",
            "source": "-",
        },
    )

    def _check(self) -> None:
        if self.sensor_model not in SENSOR_MODELS:
            raise ParameterError(
                "sensor_model", f"must be one of {', '.join(SENSOR_MODELS)}, got {quote(self.sensor_model)}"
            )
        if self.noise_std and len(self.noise_std) != len(CHANNELS):
            raise ParameterError(
                "noise_std", f"needs {len(CHANNELS)} values ({', '.join(CHANNELS)}) or none, got {len(self.noise_std)}"
            )

    def backend_options(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "noise_std"}
        out["noise"] = {name: std for name, std in zip(CHANNELS, self.noise_std, strict=False) if std}
        return out
