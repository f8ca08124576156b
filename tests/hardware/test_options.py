"""Backend options: one definition of defaults and ranges, usable as ROS parameters and by make_backend."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

from sava_ros.errors import ParameterError
from sava_ros.hardware import CHANNELS, make_backend
from sava_ros.hardware.options import ResetPolicy, SerialOptions, SimOptions
from sava_ros.hardware.serial_backend import SerialBackend
from sava_ros.hardware.sim_backend import SimBackend


@pytest.mark.parametrize(
    ("backend", "options", "skip"),
    [
        (SerialBackend, SerialOptions, {"self", "port"}),
        (SimBackend, SimOptions, {"self", "params", "noise", "x0"}),
    ],
)
def test_backend_defaults_come_from_the_options(backend: type, options: type, skip: set[str]) -> None:
    defaults = {f.name: f.default for f in dataclasses.fields(options)}
    params = [p for p in inspect.signature(backend.__init__).parameters.values() if p.name not in skip]
    assert params and all(p.default == defaults[p.name] for p in params)


def test_serial_options_validate_and_build_the_backend() -> None:
    opts = SerialOptions(port="/dev/ttyACM9", baudrate=921_600, on_reset="raise")
    assert opts.on_reset is ResetPolicy.RAISE
    b = make_backend("serial", **opts.backend_options())
    assert isinstance(b, SerialBackend) and b.options == opts
    for bad, field in (
        ({"port": ""}, "port"),
        ({"port": "x", "silence_timeout": 0.0}, "silence_timeout"),
        ({"port": "x", "on_reset": "ignore"}, "on_reset"),
        ({"port": "x", "max_queue": 0}, "max_queue"),
    ):
        with pytest.raises(ParameterError, match=field):
            SerialOptions(**bad)
    with pytest.raises(ParameterError, match="read_timeout"):
        SerialBackend("/dev/ttyACM9", read_timeout=-1.0)


def test_sim_options_build_the_backend_with_noise_by_channel() -> None:
    std = tuple(0.1 if name == "acc_sprung" else 0.0 for name in CHANNELS)
    opts = SimOptions(road="iso8608-C", seed=3, noise_std=std)
    assert opts.backend_options()["noise"] == {"acc_sprung": 0.1}
    with make_backend("sim", **opts.backend_options()) as sim:
        sim.write_areas(np.array([5e-6, 8e-6]), 0.0)
        assert sim.read_sample(0.0) is not None and sim.road.name == "iso8608-C"
    with pytest.raises(ParameterError, match="noise_std"):
        SimOptions(noise_std=(0.1, 0.2))
