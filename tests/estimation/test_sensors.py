"""The sensor model: exact when ideal, seeded and deterministic, with the documented noise and latency."""

from __future__ import annotations

import numpy as np

from sava_ros.contract import CHANNELS
from sava_ros.estimation.sensors import SensorModel, SensorParams, ideal_channels
from sava_ros.models.params import PlantParams
from sava_ros.plant.step import initial_state

RNG_STATES = 200


def states(n: int = RNG_STATES) -> np.ndarray:
    rng = np.random.default_rng(3)
    x = np.tile(initial_state(PlantParams()), (n, 1))
    x[:, :6] += 0.01 * rng.standard_normal((n, 6))
    x[:, 6:8] += 1e5 * rng.standard_normal((n, 2))
    return x


def test_ideal_sensors_are_exact() -> None:
    params = PlantParams()
    model = SensorModel(params, SensorParams.ideal())
    for x in states(20):
        np.testing.assert_array_equal(
            model.measure(x, (0.0, 0.0)), ideal_channels(params, x, (0.0, 0.0), valve_feedback=True)
        )


def test_same_seed_same_samples_and_one_sample_of_latency() -> None:
    params = PlantParams()
    a, b = SensorModel(params, seed=5), SensorModel(params, seed=5)
    xs = states()
    ya = np.array([a.measure(x, (0.0, 0.0)) for x in xs])
    yb = np.array([b.measure(x, (0.0, 0.0)) for x in xs])
    np.testing.assert_array_equal(ya, yb)
    exact = np.array([ideal_channels(params, x, (0.0, 0.0), valve_feedback=True) for x in xs])
    dp = CHANNELS.index("dp_seat")
    noise = ya[1:, dp] - exact[:-1, dp]  # sample k+1 describes state k
    assert 0.7e3 < np.std(noise) < 1.3e3  # SensorParams.dp_noise_std = 1 kPa, 199 draws
    step = SensorParams().stroke_resolution
    strokes = ya[:, CHANNELS.index("stroke_seat")] / step
    np.testing.assert_allclose(strokes, np.round(strokes), atol=1e-6)  # quantised to the LVDT steps


def test_bias_is_constant_per_run_and_reset_repeats_it() -> None:
    model = SensorModel(PlantParams(), seed=1)
    bias = model.bias.copy()
    acc = [CHANNELS.index(c) for c in ("acc_seat", "acc_sprung", "acc_unsprung")]
    assert np.all(bias[acc] != 0) and np.all(np.abs(bias[acc]) < 5 * SensorParams().acc_bias_std)
    model.measure(states(1)[0], (0.0, 0.0))
    model.reset()
    np.testing.assert_array_equal(model.bias, bias)
