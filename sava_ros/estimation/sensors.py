"""What a rig measures, from the true state: the sensor model of the simulated rig (pure, seeded).

Channels are :data:`sava_ros.contract.CHANNELS` (strokes, stroke rates, dP, three accelerations, valve
areas), in the sign conventions of ``/sava/state``. What no rig sensor gives (absolute positions and
velocities, the ISO human's internal states) is simply not a channel; the ISO model's massless seat node
has no acceleration of its own in the plant (``body_kinematics`` gives NaN), so its ``acc_seat`` is NaN.

Defaults (:class:`SensorParams`) and where they come from (also in docs/estimation.md):

- accelerometers: white noise of density 100 ug/sqrt(Hz) over the Nyquist band (DC MEMS test
  accelerometers of +-10..50 g range are 25-300 ug/sqrt(Hz); ADXL355 datasheet: 25 ug/sqrt(Hz) at +-2 g,
  too small a range for the unsprung mass); a constant bias per channel drawn with 2 mg standard deviation
  (the residual of zeroing at rest plus ~0.1 mg/K of thermal offset drift over 10-20 K, ADXL355-class);
- strokes: LVDT read by a 16-bit converter over the suspension's 76.2 mm (1.2 um steps) with 5 um of
  noise (0.01 % of a 50 mm full scale, a typical LVDT conditioner figure);
- stroke rates: 5 mm/s noise (an LVDT differentiated through a ~100 Hz filter, or a velocity transducer);
- dP: 1 kPa noise (0.05 % of a 20 bar differential transducer; the passive SAVAs' dP is ~70 kPa at 0.1 m/s);
- valve areas: the valve's own feedback, exact (or NaN when the valve has none);
- latency: one sample (the converter and the bus deliver the state of the previous period).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from sava_ros.contract import ACCEL_BODIES, ACTUATOR_ENTRIES, CHANNELS, VALVE_ENTRIES, pack_state
from sava_ros.models.params import PlantParams, Validated, param_field

G0 = 9.80665  # m/s^2 per g
_ACC = np.array([c.startswith("acc_") for c in CHANNELS])
_STROKE = np.array([c.startswith("stroke_") and "rate" not in c for c in CHANNELS])
_RATE = np.array([c.startswith("stroke_rate_") for c in CHANNELS])
_DP = np.array([c.startswith("dp_") for c in CHANNELS])


@dataclass(frozen=True)
class SensorParams(Validated):
    """Noise, bias, resolution and latency of the rig's sensors (sources in the module docstring)."""

    acc_noise_density: float = param_field(
        100e-6 * G0, "m/s^2/sqrt(Hz)", "accelerometer white-noise density", ge=0, source="datasheets"
    )
    acc_bias_std: float = param_field(
        2e-3 * G0, "m/s^2", "standard deviation of each accelerometer's constant bias", ge=0, source="datasheets"
    )
    stroke_noise_std: float = param_field(5e-6, "m", "stroke (LVDT) noise", ge=0, source="datasheets")
    stroke_resolution: float = param_field(
        0.0762 / 2**16, "m", "stroke quantisation step (16-bit over 76.2 mm; 0 = none)", ge=0, source="datasheets"
    )
    stroke_rate_noise_std: float = param_field(5e-3, "m/s", "stroke-rate noise", ge=0, source="assumed")
    dp_noise_std: float = param_field(1e3, "Pa", "differential-pressure noise", ge=0, source="datasheets")
    latency_samples: int = param_field(1, "-", "samples of delay between the state and its sample", ge=0, le=10)
    valve_feedback: bool = True

    @classmethod
    def ideal(cls) -> SensorParams:
        """Exact, undelayed channels (the simulated rig's default: its tests compare with the plant)."""
        return cls(
            acc_noise_density=0.0,
            acc_bias_std=0.0,
            stroke_noise_std=0.0,
            stroke_resolution=0.0,
            stroke_rate_noise_std=0.0,
            dp_noise_std=0.0,
            latency_samples=0,
        )

    def noise_std(self, sample_rate_hz: float) -> np.ndarray:
        """White-noise standard deviation of every channel (CHANNELS order) at ``sample_rate_hz``; the
        quantisation adds its uniform variance step^2 / 12 to the strokes."""
        std = np.zeros(len(CHANNELS))
        std[_ACC] = self.acc_noise_density * np.sqrt(sample_rate_hz / 2.0)
        std[_STROKE] = np.hypot(self.stroke_noise_std, self.stroke_resolution / np.sqrt(12.0))
        std[_RATE] = self.stroke_rate_noise_std
        std[_DP] = self.dp_noise_std
        return std


def ideal_channels(
    params: PlantParams, x: np.ndarray, road: tuple[float, float], *, valve_feedback: bool
) -> np.ndarray:
    """The exact (len(CHANNELS),) measurement of state ``x`` with road sample (x_d, x'_d)."""
    st = pack_state(params, x, road, 0)
    k = {n: i for i, n in enumerate(st.names)}
    act = [k[n] for n in ACTUATOR_ENTRIES]
    area = st.position[[k[n] for n in VALVE_ENTRIES]] if valve_feedback else np.full(2, np.nan)
    return np.concatenate(
        [st.position[act], st.velocity[act], st.effort[act], st.effort[[k[b] for b in ACCEL_BODIES]], area]
    )


class SensorModel:
    """Seeded sensor model: :meth:`measure` turns the true state of each period into the rig's sample.

    ``extra_noise`` (CHANNELS order, channel units) adds white noise on top of the parameters' (the
    simulated rig's per-channel ``noise`` option). The same seed gives the same samples, bit for bit.
    """

    def __init__(
        self,
        params: PlantParams,
        sensors: SensorParams | None = None,
        *,
        seed: int = 0,
        extra_noise: np.ndarray | None = None,
    ) -> None:
        self.params = params
        self.sensors = SensorParams() if sensors is None else sensors
        self._seed = seed
        std = self.sensors.noise_std(params.integration.control_rate_hz)
        self._std = std if extra_noise is None else np.hypot(std, np.asarray(extra_noise, dtype=float))
        self.reset()

    def reset(self) -> None:
        """Back to the first sample: same bias draw, same noise sequence, empty delay line."""
        self._rng = np.random.default_rng(self._seed)
        self.bias = np.zeros(len(CHANNELS))
        self.bias[_ACC] = self.sensors.acc_bias_std * self._rng.standard_normal(int(_ACC.sum()))
        self._delay: deque[np.ndarray] = deque(maxlen=self.sensors.latency_samples + 1)

    def reset_noise(self) -> None:
        """Restart the noise sequence and the delay line, keeping the bias (which a test may have set)."""
        bias = self.bias.copy()
        self.reset()
        self.bias = bias

    def measure(self, x: np.ndarray, road: tuple[float, float]) -> np.ndarray:
        """The sample the rig delivers now, given the true state ``x`` of this period (CHANNELS order)."""
        clean = ideal_channels(self.params, x, road, valve_feedback=self.sensors.valve_feedback)
        self._delay.append(clean)
        delayed = self._delay[0]  # latency_samples periods old (the first sample repeats at start-up)
        out = delayed + self.bias + self._std * self._rng.standard_normal(len(CHANNELS))
        step = self.sensors.stroke_resolution
        if step > 0:
            out[_STROKE] = np.round(out[_STROKE] / step) * step
        return out
