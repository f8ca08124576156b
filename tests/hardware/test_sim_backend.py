"""The simulated rig: its samples are the Plant's state seen through a rig's sensors."""

from __future__ import annotations

import numpy as np
import pytest

from sava_ros.contract import CHANNELS
from sava_ros.errors import ParameterError
from sava_ros.hardware import HardwareError, make_backend
from sava_ros.hardware.sim_backend import SimBackend
from sava_ros.models.params import PlantParams
from sava_ros.plant.step import Plant, body_kinematics
from sava_ros.road import make_road

N_STEPS = 300


def commands(n: int) -> np.ndarray:
    """Bistate-like switching between the extreme openings, in a fixed pseudo-random pattern."""
    rng = np.random.default_rng(1)
    return np.where(rng.random((n, 2)) < 0.5, [3.0e-6, 6.0e-6], [9.0e-6, 1.8e-5])


@pytest.mark.parametrize("model", ["lumped", "iso"])
def test_samples_match_the_plant_for_the_same_commands(model: str) -> None:
    params = PlantParams.default(model)
    road = make_road("swell", duration=1.0)
    plant = Plant(params)
    lay = plant.layout
    with SimBackend(params, road="swell", duration=1.0) as sim:
        first = sim.read_sample(0.0)
        assert first is not None and first.t_device_ns == 0
        for k, a in enumerate(commands(N_STEPS)):
            plant.advance(a, road.sample(plant.t))
            sim.write_areas(a, plant.t)
            s = sim.read_sample(0.0)
            assert s is not None and sim.read_sample(0.0) is None
            x = plant.x
            pos, vel, acc = body_kinematics(params, x, road.sample(plant.t)[0])
            b = {name: i for i, name in enumerate(lay.body_names)}
            assert s.seq == k + 1 and s.t_device_ns == round(plant.t * 1e9)
            np.testing.assert_array_equal(
                s.stroke, [pos[b["seat"]] - pos[b["sprung"]], x[lay.index("x_s")] - x[lay.index("x_u")]]
            )
            np.testing.assert_array_equal(
                s.stroke_rate, [vel[b["seat"]] - vel[b["sprung"]], x[lay.index("v_s")] - x[lay.index("v_u")]]
            )
            np.testing.assert_array_equal(s.pressure, [x[lay.dp1], x[lay.dp2]])
            np.testing.assert_array_equal(s.acceleration, [acc[b["seat"]], acc[b["sprung"]], acc[b["unsprung"]]])
            np.testing.assert_array_equal(s.valve_area, [x[lay.av1], x[lay.av2]])
    assert np.max(np.abs(s.pressure)) > 0  # the swell really moved the plant
    if model == "iso":
        assert np.isnan(s.acceleration[0])  # the massless seat node has no acceleration of its own


def run(sim: SimBackend, n: int) -> np.ndarray:
    out = []
    with sim:
        for a in commands(n):
            sim.write_areas(a, 0.0)
            s = sim.read_sample(0.0)
            assert s is not None
            out.append(s.channels())
    return np.array(out)


def test_noise_is_seeded_and_only_on_the_named_channels() -> None:
    clean = run(SimBackend(seed=4), 50)
    noisy = run(SimBackend(seed=4, noise={"acc_seat": 0.05, "dp_suspension": 1e3}), 50)
    again = run(SimBackend(seed=4, noise={"acc_seat": 0.05, "dp_suspension": 1e3}), 50)
    np.testing.assert_array_equal(noisy, again)
    diff = noisy - clean
    assert np.all(diff[:, [6, 5]] != 0) and np.all(diff[:, [0, 1, 2, 3, 4, 7, 8, 9, 10]] == 0)
    assert 0.02 < np.std(diff[:, 6]) < 0.1  # ~0.05 from 50 draws


def test_reopen_restarts_the_rig() -> None:
    sim = SimBackend(seed=2, noise={"acc_sprung": 0.1})
    np.testing.assert_array_equal(run(sim, 20), run(sim, 20))


def test_no_valve_feedback_means_nan_areas() -> None:
    with make_backend("sim", valve_feedback=False) as sim:
        sim.write_areas(np.array([5e-6, 8e-6]), 0.0)
        s = sim.read_sample(0.0)
        assert s is not None and np.all(np.isnan(s.valve_area)) and np.all(np.isfinite(s.pressure))


def test_options_and_lifecycle_errors() -> None:
    with pytest.raises(ParameterError, match=r"noise\.acc_head"):
        SimBackend(noise={"acc_head": 0.1})
    with pytest.raises(ParameterError, match=r"noise\.acc_seat"):
        SimBackend(noise={"acc_seat": -1.0})
    sim = SimBackend()
    with pytest.raises(HardwareError, match="not open"):
        sim.write_areas(np.array([5e-6, 8e-6]), 0.0)
    with sim:
        assert sim.faults() == [] and sim.diagnostics()["backend"] == "sim"
    assert sim.read_sample(0.0) is None


def test_rig_sensor_model_is_seeded_delayed_and_noisy() -> None:
    """sensor_model='rig' emits through the estimation package's default sensor model: same seed, same
    samples; one sample of latency; noise of the documented size on top of the exact channels."""
    a, b = run(SimBackend(seed=7, sensor_model="rig"), 200), run(SimBackend(seed=7, sensor_model="rig"), 200)
    np.testing.assert_array_equal(a, b)
    exact = run(SimBackend(seed=7), 200)
    dp = CHANNELS.index("dp_seat")
    delayed = a[1:, dp] - exact[:-1, dp]  # sample k+1 of the rig = state of step k, plus noise
    assert 500 < np.std(delayed) < 2000  # SensorParams.dp_noise_std = 1 kPa
    with pytest.raises(ParameterError, match="sensor_model"):
        SimBackend(sensor_model="perfect")
