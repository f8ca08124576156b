"""The backend interface: Sample, the /sava/state mapping, the registry."""

from __future__ import annotations

import numpy as np
import pytest

from sava_ros.contract import ACTUATOR_ENTRIES, VALVE_ENTRIES, state_names, unpack_state
from sava_ros.hardware import CHANNELS, HardwareError, Sample, ValveBackend, make_backend, state_from_sample
from sava_ros.hardware.serial_backend import SerialBackend
from sava_ros.hardware.sim_backend import SimBackend
from sava_ros.models.layout import ISO, LUMPED
from tests.hardware.user_backend import EchoBackend


def a_sample() -> Sample:
    return Sample.from_channels(np.arange(1.0, len(CHANNELS) + 1), t_device_ns=7, t_host_ns=9, seq=3, cmd_seq=2)


def test_sample_channels_round_trip_and_read_only() -> None:
    s = a_sample()
    assert s.stroke.tolist() == [1, 2] and s.stroke_rate.tolist() == [3, 4] and s.pressure.tolist() == [5, 6]
    assert s.acceleration.tolist() == [7, 8, 9] and s.valve_area.tolist() == [10, 11]
    assert np.array_equal(s.channels(), np.arange(1.0, len(CHANNELS) + 1))
    with pytest.raises(ValueError):
        s.stroke[0] = 0.0
    assert np.all(np.isnan(Sample(t_device_ns=0, t_host_ns=0).channels()))


def test_sample_rejects_wrong_shapes() -> None:
    with pytest.raises(ValueError, match="acceleration"):
        Sample(t_device_ns=0, t_host_ns=0, acceleration=np.zeros(2))
    with pytest.raises(ValueError):
        Sample.from_channels(np.zeros(3), t_device_ns=0, t_host_ns=0)


@pytest.mark.parametrize("layout", [LUMPED, ISO])
def test_state_from_sample_fills_what_a_rig_measures(layout) -> None:
    msg = state_from_sample(a_sample(), layout)
    assert msg.names == state_names(layout) and msg.stamp_ns == 9  # host time: the ROS clock
    assert state_from_sample(a_sample(), layout, stamp_ns=5).stamp_ns == 5
    k = {n: i for i, n in enumerate(msg.names)}
    assert [msg.position[k[n]] for n in ACTUATOR_ENTRIES] == [1, 2]
    assert [msg.velocity[k[n]] for n in ACTUATOR_ENTRIES] == [3, 4]
    assert [msg.effort[k[n]] for n in ACTUATOR_ENTRIES] == [5, 6]
    assert [msg.effort[k[b]] for b in ("seat", "sprung", "unsprung")] == [7, 8, 9]
    assert [msg.position[k[n]] for n in VALVE_ENTRIES] == [10, 11]
    for body in layout.body_names:  # absolute positions and velocities: no rig sensor gives them
        assert np.isnan(msg.position[k[body]]) and np.isnan(msg.velocity[k[body]])
    x = unpack_state(layout, msg)  # the controller's view: dP and areas known, body states not
    assert x[layout.dp1] == 5 and x[layout.av2] == 11 and np.isnan(x[layout.index("x_s")])


def test_registry_builds_the_builtins_unopened() -> None:
    sim = make_backend("sim", road="swell", seed=3)
    assert isinstance(sim, SimBackend) and isinstance(sim, ValveBackend)
    ser = make_backend("serial", port="/dev/does-not-exist", baudrate=1_000_000)
    assert isinstance(ser, SerialBackend) and isinstance(ser, ValveBackend) and ser.baudrate == 1_000_000


def test_registry_loads_a_user_class_by_dotted_path() -> None:
    with make_backend("tests.hardware.user_backend:EchoBackend", gain=2.0) as b:
        assert isinstance(b, EchoBackend) and b.is_open
        b.write_areas(np.array([1e-6, 2e-6]), 0.5)
        s = b.read_sample(0.0)
        assert s is not None and s.valve_area.tolist() == [2e-6, 4e-6] and s.t_device_ns == 500_000_000
    assert not b.is_open


@pytest.mark.parametrize(
    ("spec", "options", "words"),
    [
        ("nope", {}, "unknown backend 'nope'"),
        ("no_such_pkg.mod:Cls", {}, "cannot import module 'no_such_pkg.mod'"),
        ("tests.hardware.user_backend:Missing", {}, "has no attribute 'Missing'"),
        ("tests.hardware.user_backend:NotABackend", {}, "lacks open, close"),
        ("sim", {"bogus": 1}, "does not take these options"),
        ("serial", {}, "does not take these options"),
    ],
)
def test_registry_errors_are_clear(spec: str, options: dict, words: str) -> None:
    with pytest.raises(HardwareError, match=words.replace("(", r"\(")):
        make_backend(spec, **options)


def test_hardware_error_is_an_oserror_and_a_sava_error() -> None:
    from sava_ros.errors import SavaError
    from sava_ros.hardware.errors import DeviceTimeoutError

    err = DeviceTimeoutError("x")
    assert isinstance(err, SavaError) and isinstance(err, OSError) and isinstance(err, TimeoutError)
