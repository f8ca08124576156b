"""The estimator against the plant: error bounds for every robustness case of issue 11.

Each case runs the nonlinear plant on the swell (TEST 1 unless said), seen through the default sensor
model (noise, bias, quantisation, one sample of latency), with the Lyapunov law (case 4) closing the loop
on the estimate, so the valves switch as on a rig. Bounds are on the estimation error RMS over the state's
own RMS (``EstimatedRun.error_rms_ratio``) or on absolute errors, with the reason beside each.
"""

from __future__ import annotations

import numpy as np
import pytest

from sava_ros.contract import CHANNELS
from sava_ros.control.registry import make_controller
from sava_ros.estimation.errors import EstimationError
from sava_ros.estimation.kalman import EstimatorParams, KalmanEstimator
from sava_ros.estimation.model import MEASURED
from sava_ros.estimation.sensors import SensorModel, SensorParams
from sava_ros.models.params import PlantParams
from sava_ros.road import make_road
from sava_ros.sim.simulate import EstimatedRun, simulate_estimated

DURATION = 2.0  # s: the swell (0.2-0.56 s) and 1.4 s of its decay
#: Velocities and pressures: the measured run gives 2-5 %; 10 % leaves room for seeds and platforms.
VELOCITY_PRESSURE_BOUND = 0.10
#: Absolute positions are pinned by the road leak, not by a sensor (docs/estimation.md): ~0.3-0.4 measured.
POSITION_BOUND = 0.6
DYNAMIC = ("v_", "dP")
#: Largest normalised innovation RMS of a channel in a nominal run (measured: <= 1.0, the strokes highest).
NIS_MAX = 2.0


class FaultySensors(SensorModel):
    """The default sensor model with a hook that edits the sample of period k."""

    def __init__(self, params: PlantParams, edit, sensors: SensorParams | None = None) -> None:  # type: ignore[no-untyped-def]
        super().__init__(params, sensors)
        self.edit = edit
        self.k = 0

    def measure(self, x: np.ndarray, road: tuple[float, float]) -> np.ndarray:
        y = super().measure(x, road)
        self.edit(self.k, y)
        self.k += 1
        return y


def run(
    model: str = "lumped",
    *,
    sensors: SensorModel | None = None,
    options: EstimatorParams | None = None,
    x0: np.ndarray | None = None,
    road: str = "swell",
    duration: float = DURATION,
) -> EstimatedRun:
    params = PlantParams.default(model)
    est = KalmanEstimator(params, options, x0=x0)
    return simulate_estimated(
        params,
        make_road(road, duration=duration),
        make_controller("lyapunov", params, "both"),
        duration=duration,
        estimator=est,
        sensors=sensors,
    )


def assert_bounded(r: EstimatedRun, dynamic: float = VELOCITY_PRESSURE_BOUND, position: float = POSITION_BOUND) -> None:
    for name, ratio in r.error_rms_ratio().items():
        bound = dynamic if name.startswith(DYNAMIC) else position
        assert ratio < bound, f"{name}: error RMS / RMS = {ratio:.3f} >= {bound}"


@pytest.fixture(scope="module")
def nominal() -> EstimatedRun:
    return run()


def test_nominal_error_bounds_and_no_outliers(nominal: EstimatedRun) -> None:
    assert_bounded(nominal)
    assert nominal.counters.outliers == 0
    nis = nominal.counters.normalised_innovation_rms()
    # no channel is trusted more than its noise allows (dP and accelerations sit far below 1: the process
    # noise is deliberately generous, docs/estimation.md)
    assert all(v < NIS_MAX for v in nis.values()), nis


def test_iso_model_error_bounds() -> None:
    assert_bounded(run("iso"))


def test_one_missing_sample_is_skipped_and_counted(nominal: EstimatedRun) -> None:
    k_missing = 400  # inside the swell, where the signals move fastest
    acc = CHANNELS.index("acc_sprung")

    def drop(k: int, y: np.ndarray) -> None:
        if k == k_missing:
            y[acc] = np.nan

    r = run(sensors=FaultySensors(PlantParams(), drop))
    assert r.counters.missing_samples == 1
    assert_bounded(r)
    # one missing sample changes the estimate by far less than its own error
    diff = np.abs(r.x_hat[:, :8] - nominal.x_hat[:, :8]).max(axis=0)
    err = np.abs(nominal.x_hat[:, :8] - nominal.result.x[:, :8]).max(axis=0)
    assert np.all(diff <= err)


@pytest.mark.parametrize("lost", [("acc_sprung",), ("dp_seat", "dp_suspension"), ("stroke_rate_seat", "acc_unsprung")])
def test_channels_lost_from_some_time_on(lost: tuple[str, ...]) -> None:
    idx = [CHANNELS.index(c) for c in lost]
    k_lost = 300  # just before the swell

    def drop(k: int, y: np.ndarray) -> None:
        if k >= k_lost:
            y[idx] = np.nan

    r = run(sensors=FaultySensors(PlantParams(), drop))
    n = round(DURATION * 1000)
    assert r.counters.missing_samples == len(lost) * (n - k_lost)
    assert_bounded(r, dynamic=2 * VELOCITY_PRESSURE_BOUND)  # fewer channels: a looser, still tight bound


def test_outlier_is_gated_and_counted(nominal: EstimatedRun) -> None:
    dp = CHANNELS.index("dp_suspension")
    spikes = (350, 420, 900)

    def spike(k: int, y: np.ndarray) -> None:
        if k in spikes:
            y[dp] += 5e6  # 50 bar: a transducer glitch, 5000 sigma

    r = run(sensors=FaultySensors(PlantParams(), spike))
    assert r.counters.outliers == len(spikes)
    assert_bounded(r)
    # the gated estimate equals the nominal one to within the other channels' noise
    np.testing.assert_allclose(r.error_rms_ratio()["dP2"], nominal.error_rms_ratio()["dP2"], rtol=0.5)


def test_without_the_gate_an_outlier_corrupts_the_estimate() -> None:
    dp = CHANNELS.index("dp_suspension")

    def spike(k: int, y: np.ndarray) -> None:
        if k == 350:
            y[dp] += 5e6

    r = run(sensors=FaultySensors(PlantParams(), spike), options=EstimatorParams(gate_sigma=1e9))
    assert r.counters.outliers == 0
    after = slice(350, 353)  # the glitch's sample is read at 350 (one sample of latency)
    err = np.abs(r.x_hat[after, 7] - r.result.x[after, 7]).max()
    assert err > 1e4  # dP2 off by > 0.1 bar right after the glitch (the gated run: ~40 Pa)


#: 6 mg on every accelerometer: three times the default bias std.
LARGE_BIAS = 0.06
#: Absolute-position error with that bias [m], with the bias states (measured 0.0075 in the last quarter)
#: and without them (0.10: bounded by the leak); a double integration of 0.06 m/s^2 would be 12 m in 20 s.
BIAS_POSITION_BOUND = 0.02
BIAS_POSITION_BOUND_WITHOUT_STATES = 0.15
#: Growth allowed between the quarters [m] (the bias-state run sits at the mm level).
BIAS_GROWTH_SLACK = 0.005


def test_accelerometer_bias_does_not_make_the_positions_drift() -> None:
    """A constant bias on every accelerometer over 20 s of a random road: the bias states take it out of
    the absolute positions; without them the leaky road model still keeps the error bounded (a pure random
    walk would integrate the bias twice), but ~20x larger."""
    sensors = SensorModel(PlantParams(), SensorParams(acc_bias_std=0.0))
    sensors.bias[[CHANNELS.index(c) for c in ("acc_seat", "acc_sprung", "acc_unsprung")]] = LARGE_BIAS
    errors = {}
    for estimate_bias in (True, False):
        sensors.reset_noise()
        r = run(
            sensors=sensors, road="white-noise", duration=20.0, options=EstimatorParams(estimate_bias=estimate_bias)
        )
        err = np.abs(r.x_hat[:, :3] - r.result.x[:, :3])
        errors[estimate_bias] = (err[5000:10000].max(), err[15000:].max())
        assert max(r.error_rms_ratio()[n] for n in ("v_a", "v_s", "v_u")) < 3 * VELOCITY_PRESSURE_BOUND
    for first, last in errors.values():
        assert last < 2.0 * first + BIAS_GROWTH_SLACK  # no growth from the second to the last quarter
    assert errors[True][1] < BIAS_POSITION_BOUND
    assert errors[False][1] < BIAS_POSITION_BOUND_WITHOUT_STATES


def test_wrong_initial_state_converges(nominal: EstimatedRun) -> None:
    """Wrong ride height, a wrong seat velocity and wrong pressures: what the sensors see (strokes, stroke
    rates, dP, the velocities relative to each other) is corrected within 0.15 s; the rest projects on the
    common motion of every body, the filter's one slow mode (time constant in the next test), which
    decays. A rig starts at rest, so the filter starts there too (x0 = None)."""
    x0 = np.zeros(10)
    x0[[0, 1, 2]] = 0.03  # 3 cm off on every absolute position
    x0[3] = 0.3  # the seat moving at 0.3 m/s relative to the car
    x0[[6, 7]] = 2e5  # 2 bar off on both pressures
    r = run(x0=x0)
    converged = r.result.t >= 0.15

    def seen(x: np.ndarray) -> np.ndarray:  # strokes, relative velocities, pressures
        return np.column_stack([x[:, 0] - x[:, 1], x[:, 1] - x[:, 2], x[:, 3] - x[:, 4], x[:, 4] - x[:, 5], x[:, 6:8]])

    err = np.abs(seen(r.x_hat[converged]) - seen(r.result.x[converged])).max(axis=0)
    nominal_err = np.abs(seen(nominal.x_hat[converged]) - seen(nominal.result.x[converged])).max(axis=0)
    assert np.all(err <= 2 * nominal_err + CONVERGED_SLACK), (err, nominal_err)
    common = np.abs(r.x_hat[:, 4] - r.result.x[:, 4])  # the sprung mass's absolute velocity error
    assert common[-1] < common[150]


#: Extra error allowed after convergence: 2 mm, 5 mm/s, 2 kPa (the noise floor of one run).
CONVERGED_SLACK = np.r_[[2e-3] * 2, [5e-3] * 2, [2e3] * 2]


def test_slowest_error_modes_are_the_common_motion_and_a_bias() -> None:
    """Without bias states the slowest error mode is the common motion of every body (~8 s); with them
    (the default) it is one accelerometer's bias, held near its prior (~100 s, the bias time constant)."""
    est = KalmanEstimator(PlantParams(), EstimatorParams(estimate_bias=False))
    tau, mode = est.slowest_error_mode()
    assert 1.0 < tau < 30.0  # documented: 8.0 s
    velocities = [k for k, n in enumerate(est.layout.names[: est.n]) if n.startswith("v_")]
    share = np.abs(mode[velocities]) / np.abs(mode[velocities]).max()
    assert np.all(share > 0.9)  # every body's velocity in the same proportion: the common motion
    biased = KalmanEstimator(PlantParams())
    tau_b, mode_b = biased.slowest_error_mode()
    assert 30.0 < tau_b <= 100.0 and np.argmax(np.abs(mode_b)) > biased.n  # a bias state, not X


def test_valves_switch_and_the_prediction_follows_them(nominal: EstimatedRun) -> None:
    """The law switches both valves hundreds of times; the nonlinear prediction uses the commanded
    areas (the linear-only prediction, for comparison, is far worse on dP)."""
    switches = np.count_nonzero(np.diff(nominal.result.cmd, axis=0), axis=0)
    assert np.all(switches > 50)
    linear = run(options=EstimatorParams(nonlinear_prediction=False))
    assert nominal.error_rms_ratio()["dP1"] < 0.1 < linear.error_rms_ratio()["dP1"]


def test_health_rule_and_reason() -> None:
    est = KalmanEstimator(PlantParams())
    assert est.healthy and "all channels" in est.reason
    only = sum(1 << MEASURED.index(c) for c in ("acc_unsprung",))
    ok, reason = est.health(only)
    assert not ok and "no better than the model alone" in reason and "dp_seat" in reason


def test_reason_tells_gated_channels_from_missing_ones() -> None:
    est = KalmanEstimator(PlantParams())
    areas = (5e-6, 1e-5)
    rest = np.zeros(len(CHANNELS))
    for k in range(5):
        est.update(k * 1e-3, rest, areas)
    assert est.reason.startswith("all channels;"), est.reason
    spike = rest.copy()
    spike[CHANNELS.index("dp_suspension")] = 5e6  # a transducer glitch: there, but dropped by the gate
    est.update(5e-3, spike, areas)
    assert est.counters.outliers == 1 and est.counters.missing_samples == 0
    assert est.reason.startswith("gated as outliers: dp_suspension; worst state"), est.reason
    assert "missing" not in est.reason
    hole = spike.copy()
    hole[CHANNELS.index("acc_seat")] = np.nan  # and a channel that is not there at all
    est.update(6e-3, hole, areas)
    assert est.reason.startswith("channels missing: acc_seat; gated as outliers: dp_suspension;"), est.reason
    est.update(7e-3, rest, areas)
    assert est.reason.startswith("all channels;"), est.reason


def test_std_is_the_steady_state_covariance_of_the_channels_used() -> None:
    params = PlantParams()
    est = KalmanEstimator(params)
    n = est.n
    accelerometers = ("acc_seat", "acc_sprung", "acc_unsprung")
    _x, std_all = est.update(0.0, np.zeros(len(CHANNELS)), (5e-6, 1e-5))
    y = np.zeros(len(CHANNELS))
    y[[CHANNELS.index(c) for c in accelerometers]] = np.nan
    _x, std_no_acc = est.update(1e-3, y, (5e-6, 1e-5))
    # one sample of latency: the output is predicted a period ahead, so its std is the predicted covariance's
    levels = est.levels_of((5e-6, 1e-5))
    all_bits = est.expected_bits
    no_acc = all_bits & ~sum(1 << MEASURED.index(c) for c in accelerometers)
    np.testing.assert_array_equal(std_all[:n], est.pattern(all_bits, levels).std_predicted[:n])
    np.testing.assert_array_equal(std_no_acc[:n], est.pattern(no_acc, levels).std_predicted[:n])
    v_u = est.layout.names.index("v_u")
    assert std_no_acc[v_u] > 1.2 * std_all[v_u]  # measured 1.31: the wheel's velocity needs its accelerometer
    assert np.all(std_all[n:] == 0)  # the valve areas are the commanded ones


def test_update_reports_unhealthy_when_channels_are_gone() -> None:
    params = PlantParams()
    est = KalmanEstimator(params)
    y = np.full(len(CHANNELS), np.nan)
    y[CHANNELS.index("stroke_seat")] = 0.0
    x, std = est.update(0.0, y, (5e-6, 1e-5))
    assert not est.healthy and est.counters.unhealthy_updates == 1
    assert np.all(np.isfinite(x)) and np.all(std >= 0)


def test_bad_inputs_raise() -> None:
    with pytest.raises(EstimationError, match="unknown channel"):
        KalmanEstimator(PlantParams(), channels=("acc_wheel",))
    est = KalmanEstimator(PlantParams())
    with pytest.raises(EstimationError, match="finite"):
        est.update(0.0, np.zeros(len(CHANNELS)), (np.nan, 1e-5))


def test_gap_in_time_is_predicted_through() -> None:
    est = KalmanEstimator(PlantParams())
    y = np.zeros(len(CHANNELS))
    est.update(0.0, y, (5e-6, 1e-5))
    est.update(0.005, y, (5e-6, 1e-5))
    assert est.counters.missed_periods == 4


def test_deterministic(nominal: EstimatedRun) -> None:
    again = run()
    np.testing.assert_array_equal(again.x_hat, nominal.x_hat)
