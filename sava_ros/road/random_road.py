"""Random roads: the paper's white-noise velocity input (Fig. 7) and the ISO 8608 road classes.

Both are one generator, :class:`WhiteNoiseRoad`: Gaussian white noise with one-sided velocity PSD
``g_v`` [(m/s)^2/Hz], band-limited by a zero-phase Butterworth band-pass (``sosfiltfilt`` over the
whole pre-generated record, so the passband has no phase error), faded in and out over ``ramp``
seconds, and integrated (trapezoidal rule) into displacement so that x_d and x'_d are consistent.
Arbitrary times are linearly interpolated on the ``fs`` grid.

The band-pass is a Butterworth high-pass cascaded with a Butterworth low-pass (rather than the
low-pass-to-band-pass transform, whose passband sags on a 60:1 band), each cornered so that the
*realised* zero-phase power response |H|^4 is exactly 1/2 at ``f_low`` and ``f_high``. With those
half-power edges the equivalent noise bandwidth equals f_high - f_low to within 0.3 % (order 6), so
the velocity RMS is sqrt(g_v (f_high - f_low)). The noise is generated with ``8 / f_low`` seconds of
extra record on each side and cropped, so the filter's start-up transient (a slow drift of
displacement) never reaches the road.

ISO 8608 with waviness w = 2 has a displacement PSD G_d(n) = G_d(n0) (n / n0)^-2 over spatial
frequency n [cycles/m], n0 = 0.1 cycles/m. At speed V the temporal frequency is f = n V and the
one-sided velocity PSD is flat::

    G_v = (2 pi n0)^2 G_d(n0) V        [(m/s)^2/Hz]

so an ISO 8608 road at constant speed *is* a band-limited white-noise velocity road
(:class:`ISO8608Road` builds one with this level and the band [n_min V, n_max V]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy import integrate, signal

from sava_ros.errors import ParameterError
from sava_ros.files import quote
from sava_ros.road.base import (
    PAPER_SPEED,
    FloatArray,
    GriddedRoad,
    as_times,
    check_non_negative,
    check_positive,
)
from sava_ros.road.iso8608 import ISO8608_GD_N0 as ISO8608_GD_N0  # re-exported: where the PSD is
from sava_ros.road.iso8608 import ISO8608_N0 as ISO8608_N0


def iso8608_velocity_psd(road_class: str, speed: float) -> float:
    """One-sided temporal velocity PSD G_v [(m/s)^2/Hz] of ISO 8608 class ``road_class`` at ``speed`` [m/s].

    G_v = (2 pi n0)^2 G_d(n0) V, valid for waviness w = 2 (see the module docstring).
    """
    if road_class not in ISO8608_GD_N0:
        raise ParameterError("road_class", f"must be one of {', '.join(ISO8608_GD_N0)}, got {quote(road_class)}")
    check_positive("speed", speed)
    return (2.0 * math.pi * ISO8608_N0) ** 2 * ISO8608_GD_N0[road_class] * speed


#: Default white-noise level: ISO 8608 class C (an average road) at the paper's 50 km/h,
#: (2 pi 0.1)^2 * 256e-6 * 13.89 = 1.404e-3 (m/s)^2/Hz, i.e. about 0.20 m/s RMS over 0.5-30 Hz.
DEFAULT_G_V = iso8608_velocity_psd("C", PAPER_SPEED)


@dataclass(frozen=True)
class WhiteNoiseRoad(GriddedRoad):
    """Band-limited white-noise velocity road, seeded and pre-generated on an ``fs`` grid."""

    duration: float = 30.0
    """Record length [s]; flat road after it. 30 s gives Welch estimates with ~60 averages at 0.5 Hz."""
    g_v: float = DEFAULT_G_V
    """One-sided velocity PSD level [(m/s)^2/Hz] inside the band (default: ISO 8608 class C, 50 km/h)."""
    f_low: float = 0.5
    """Lower band edge [Hz], half-power point of the realised PSD. Below the ~1-1.5 Hz body mode."""
    f_high: float = 30.0
    """Upper band edge [Hz], half-power point. Above the ~10-15 Hz wheel-hop mode (Figs. 7-10)."""
    fs: float = 2000.0
    """Internal sample rate [Hz]; far above f_high so linear interpolation is accurate."""
    seed: int = 0
    """Seed of the numpy Generator; the same seed gives identical arrays."""
    order: int = 6
    """Butterworth order per band edge (filtfilt doubles it); PSD flat within 1 % on [2 f_low, f_high/1.5]."""
    ramp: float = 0.25
    """Raised-cosine fade-in/out of the velocity [s], so the record starts and ends without a step."""
    name: str = "white-noise"

    _t: FloatArray = field(init=False, repr=False, compare=False)
    _x: FloatArray = field(init=False, repr=False, compare=False)
    _v: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_positive("duration", self.duration)
        check_non_negative("g_v", self.g_v)
        check_positive("fs", self.fs)
        check_positive("f_low", self.f_low)
        if not (isinstance(self.order, int) and 1 <= self.order <= 10):
            raise ParameterError("order", f"must be an integer in 1..10, got {quote(self.order)}")
        f_max = 0.5 * self.fs / _edge_factor(self.order)
        if not (math.isfinite(self.f_high) and self.f_low < self.f_high < f_max):
            raise ParameterError(
                "f_high",
                f"must lie in (f_low, {f_max:.4g}) Hz (below fs/2 with room for the roll-off), "
                f"got {quote(self.f_high)}; raise fs or lower f_high",
            )
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ParameterError("seed", f"must be an integer >= 0, got {quote(self.seed)}")
        check_non_negative("ramp", self.ramp)
        if 2.0 * self.ramp > self.duration:
            raise ParameterError("ramp", f"fade-in plus fade-out ({2 * self.ramp} s) exceeds duration")
        t, x, v = self._generate()
        object.__setattr__(self, "_t", t)
        object.__setattr__(self, "_x", x)
        object.__setattr__(self, "_v", v)

    def _sos(self) -> FloatArray:
        k = _edge_factor(self.order)
        high = signal.butter(self.order, self.f_low / k, btype="highpass", fs=self.fs, output="sos")
        low = signal.butter(self.order, self.f_high * k, btype="lowpass", fs=self.fs, output="sos")
        return np.asarray(np.vstack([high, low]), dtype=np.float64)

    def _generate(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        n = round(self.duration * self.fs) + 1
        pad = math.ceil(8.0 / self.f_low * self.fs)
        t = np.arange(n, dtype=np.float64) / self.fs
        rng = np.random.default_rng(self.seed)
        # One-sided PSD g_v of sampled white noise <=> variance g_v * fs / 2.
        white = rng.standard_normal(n + 2 * pad) * math.sqrt(self.g_v * self.fs / 2.0)
        v = signal.sosfiltfilt(self._sos(), white)[pad : pad + n]
        v *= _fade(t, self.ramp, self.duration)
        x = integrate.cumulative_trapezoid(v, dx=1.0 / self.fs, initial=0.0)
        return t, x, np.asarray(v, dtype=np.float64)

    def _on_grid(self, t: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Displacement and velocity by linear interpolation on the uniform grid: index arithmetic instead
        of a search, and the one formula both the vectorised and the scalar path use, so a road node that
        samples one period at a time gets bit-identical values to the offline simulator."""
        u = as_times(t) * self.fs
        last = self._t.size - 1
        k = np.clip(np.floor(u), 0, last - 1).astype(np.intp)
        w = u - k
        x = self._x[k] + w * (self._x[k + 1] - self._x[k])
        v = self._v[k] + w * (self._v[k + 1] - self._v[k])
        before, after = u < 0.0, u > last
        x = np.where(before, self._x[0], np.where(after, self._x[last], x))
        v = np.where(before | after, 0.0, v)
        return np.asarray(x, dtype=np.float64), np.asarray(v, dtype=np.float64)

    def displacement(self, t: ArrayLike) -> FloatArray:
        return self._on_grid(t)[0]

    def velocity(self, t: ArrayLike) -> FloatArray:
        return self._on_grid(t)[1]

    def sample(self, t: float) -> tuple[float, float]:
        x, v = self._on_grid(float(t))
        return float(x), float(v)

    def power_response(self, f: ArrayLike) -> FloatArray:
        """|H(f)|^4 of the zero-phase band-pass: the realised PSD is ``g_v * power_response(f)``."""
        _, h = signal.sosfreqz(self._sos(), worN=np.atleast_1d(np.asarray(f, dtype=np.float64)), fs=self.fs)
        return np.asarray(np.abs(h) ** 4, dtype=np.float64)

    @property
    def noise_bandwidth(self) -> float:
        """Equivalent noise bandwidth, the integral of |H|^4 over [0, fs/2] [Hz]; ~ f_high - f_low."""
        f = np.linspace(0.0, 0.5 * self.fs, 400_001)
        return float(integrate.trapezoid(self.power_response(f), f))

    @property
    def expected_rms(self) -> float:
        """Expected RMS velocity [m/s] of the record away from the fades: sqrt(g_v * noise_bandwidth)."""
        return math.sqrt(self.g_v * self.noise_bandwidth)


def _edge_factor(order: int) -> float:
    """Corner shift k so that a Butterworth pass of ``order`` filtered twice is at half power at its edge.

    |H|^4 = 1/2  <=>  (f / f_c)^(2 order) = sqrt(2) - 1; the low-pass corner is f_high * k, the high-pass
    corner f_low / k.
    """
    return float((math.sqrt(2.0) - 1.0) ** (-1.0 / (2.0 * order)))


def _fade(t: FloatArray, ramp: float, duration: float) -> FloatArray:
    """Raised-cosine window: 0 -> 1 over [0, ramp], 1, then 1 -> 0 over [duration - ramp, duration]."""
    if ramp == 0.0:
        return np.ones_like(t)
    up = np.clip(t / ramp, 0.0, 1.0)
    down = np.clip((duration - t) / ramp, 0.0, 1.0)
    return np.asarray(0.25 * (1.0 - np.cos(np.pi * up)) * (1.0 - np.cos(np.pi * down)), dtype=np.float64)


@dataclass(frozen=True)
class ISO8608Road:
    """ISO 8608 random road of class A-H (waviness 2) at constant speed, as a white-noise velocity road."""

    road_class: str = "C"
    """ISO 8608 class, 'A' (very good) to 'H' (very poor); G_d(n0) = 16e-6 * 4**index m^3."""
    speed: float = PAPER_SPEED
    """Vehicle speed [m/s]; maps spatial frequency n to time frequency f = n * speed."""
    duration: float = 30.0
    """Record length [s]."""
    seed: int = 0
    """Seed of the numpy Generator."""
    n_min: float = 0.011
    """Lowest spatial frequency [cycles/m] (ISO 8608's band, wavelength 90 m); 0.15 Hz at 50 km/h."""
    n_max: float = 2.83
    """Highest spatial frequency [cycles/m] (ISO 8608's band, wavelength 0.35 m); 39 Hz at 50 km/h."""
    fs: float = 2000.0
    """Internal sample rate [Hz]."""
    order: int = 6
    """Butterworth order per band edge (see :class:`WhiteNoiseRoad`)."""
    ramp: float = 0.25
    """Fade-in/out of the velocity [s]."""

    _white: WhiteNoiseRoad = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_positive("speed", self.speed)
        check_positive("n_min", self.n_min)
        n_top = 0.5 * self.fs / (_edge_factor(self.order) * self.speed)
        if not (math.isfinite(self.n_max) and self.n_min < self.n_max < n_top):
            raise ParameterError(
                "n_max",
                f"must lie in (n_min, {n_top:.4g}) cycles/m at {self.speed:.4g} m/s and fs = {self.fs:g} Hz, "
                f"got {quote(self.n_max)}; raise fs or lower n_max",
            )
        white = WhiteNoiseRoad(
            duration=self.duration,
            g_v=iso8608_velocity_psd(self.road_class, self.speed),
            f_low=self.n_min * self.speed,
            f_high=self.n_max * self.speed,
            fs=self.fs,
            seed=self.seed,
            order=self.order,
            ramp=self.ramp,
            name=self.name,
        )
        object.__setattr__(self, "_white", white)

    @property
    def name(self) -> str:
        return f"iso8608-{self.road_class}"

    @property
    def white(self) -> WhiteNoiseRoad:
        """The equivalent white-noise velocity road (its g_v, f_low, f_high are this class at this speed)."""
        return self._white

    def displacement(self, t: ArrayLike) -> FloatArray:
        return self._white.displacement(t)

    def velocity(self, t: ArrayLike) -> FloatArray:
        return self._white.velocity(t)

    def sample(self, t: float) -> tuple[float, float]:
        return self._white.sample(t)
