"""White-noise velocity road and ISO 8608 classes: level, band, RMS and the spatial mapping."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import signal

from sava_ros.errors import ParameterError
from sava_ros.road import (
    DEFAULT_G_V,
    ISO8608_GD_N0,
    PAPER_SPEED,
    ISO8608Road,
    WhiteNoiseRoad,
    iso8608_velocity_psd,
)

#: Long record so the Welch estimates are tight: 300 s / 4.1 s segments, 50 % overlap -> ~146 averages,
#: i.e. ~8 % scatter per bin, ~0.7 % on a 1-20 Hz band mean.
DURATION = 300.0
NPERSEG = 2**13
#: Band mean of the PSD vs the requested level: > 4 sigma of the estimate plus the < 1 % passband ripple.
PSD_BAND_TOL = 0.04
#: Each octave sub-band (>= 4 bins, ~4 % scatter) vs the level: ~4 sigma.
PSD_OCTAVE_TOL = 0.15
#: Out of band the realised PSD is below 1 % of the level (order-6 edges filtered twice).
STOPBAND_FRACTION = 0.01
#: RMS vs sqrt(g_v * (f_high - f_low)): 0.3 % statistical + 0.25 % noise-bandwidth deviation.
RMS_TOL = 0.02


def _welch(road: WhiteNoiseRoad, skip: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(skip, road.duration - skip, 1.0 / road.fs)
    f, pv = signal.welch(road.velocity(t), fs=road.fs, nperseg=NPERSEG)
    _, px = signal.welch(road.displacement(t), fs=road.fs, nperseg=NPERSEG)
    return f, pv, px


@pytest.fixture(scope="module")
def white() -> WhiteNoiseRoad:
    return WhiteNoiseRoad(duration=DURATION, seed=7)


def test_default_level_is_iso_class_c_at_50_kmh() -> None:
    # (2 pi n0)^2 G_d(n0) V = (0.2 pi)^2 * 256e-6 m^3 * 13.889 m/s, worked by hand.
    by_hand = 0.39478418 * 256e-6 * 13.8888889
    assert by_hand == pytest.approx(DEFAULT_G_V, rel=1e-7)
    assert WhiteNoiseRoad().g_v == DEFAULT_G_V


def test_psd_is_flat_at_the_level_inside_the_band(white: WhiteNoiseRoad) -> None:
    f, pv, _ = _welch(white)
    band = (f >= 2 * white.f_low) & (f <= white.f_high / 1.5)
    assert np.mean(pv[band]) == pytest.approx(white.g_v, rel=PSD_BAND_TOL)
    for lo in (1.0, 2.0, 4.0, 8.0):
        octave = (f >= lo) & (f < 2 * lo)
        assert np.mean(pv[octave]) == pytest.approx(white.g_v, rel=PSD_OCTAVE_TOL), lo


def test_psd_is_band_limited(white: WhiteNoiseRoad) -> None:
    f, pv, _ = _welch(white)
    assert np.all(pv[(f > 2.5 * white.f_high)] < STOPBAND_FRACTION * white.g_v)
    # Below the band, a 32 s segment (0.03 Hz bins) keeps the Hann main lobe of the 0.5 Hz edge away.
    t = np.arange(1.0, white.duration - 1.0, 1.0 / white.fs)
    f_fine, pv_fine = signal.welch(white.velocity(t), fs=white.fs, nperseg=2**16)
    assert np.all(pv_fine[(f_fine > 0) & (f_fine < 0.5 * white.f_low)] < STOPBAND_FRACTION * white.g_v)
    # Half-power edges of the realised response, by design.
    np.testing.assert_allclose(white.power_response([white.f_low, white.f_high]), 0.5, rtol=1e-3)


def test_rms_matches_level_times_bandwidth(white: WhiteNoiseRoad) -> None:
    t = np.arange(1.0, white.duration - 1.0, 1.0 / white.fs)
    rms = math.sqrt(float(np.mean(white.velocity(t) ** 2)))
    assert rms == pytest.approx(math.sqrt(white.g_v * (white.f_high - white.f_low)), rel=RMS_TOL)
    assert white.noise_bandwidth == pytest.approx(white.f_high - white.f_low, rel=0.005)


def test_custom_band_and_level() -> None:
    road = WhiteNoiseRoad(duration=120.0, g_v=2e-3, f_low=1.0, f_high=10.0, seed=3)
    f, pv, _ = _welch(road)
    band = (f >= 2.0) & (f <= 6.0)
    assert np.mean(pv[band]) == pytest.approx(2e-3, rel=PSD_OCTAVE_TOL)
    assert np.all(pv[f > 25.0] < STOPBAND_FRACTION * 2e-3)


def test_same_seed_identical_different_seed_different() -> None:
    t = np.linspace(-1.0, 12.0, 5001)
    a, b, c = (WhiteNoiseRoad(duration=10.0, seed=s) for s in (5, 5, 6))
    assert np.array_equal(a.velocity(t), b.velocity(t))
    assert np.array_equal(a.displacement(t), b.displacement(t))
    assert not np.array_equal(a.velocity(t), c.velocity(t))


def test_record_starts_and_ends_flat() -> None:
    road = WhiteNoiseRoad(duration=10.0, seed=1)
    assert road.sample(0.0) == (0.0, 0.0)
    assert road.sample(-3.0) == (0.0, 0.0)
    x_end = float(road.displacement(10.0))
    assert road.sample(11.0) == (x_end, 0.0)
    # The filter start-up transient is cropped away: no slow drift of displacement.
    t = np.linspace(0.0, 10.0, 20001)
    assert np.max(np.abs(road.displacement(t))) < 0.05


#: sample() weights by t * fs - k, np.interp by (t - t_k) / (t_k+1 - t_k): equal up to a few ulp of t * fs.
SAMPLE_REL = 1e-9


def test_uniform_grid_sample_matches_interpolation() -> None:
    road = WhiteNoiseRoad(duration=5.0, seed=2)
    for t in np.linspace(-0.01, 5.01, 777):
        x, v = road.sample(float(t))
        assert x == pytest.approx(float(road.displacement(t)), rel=SAMPLE_REL, abs=1e-15)
        assert v == pytest.approx(float(road.velocity(t)), rel=SAMPLE_REL, abs=1e-15)


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("duration", {"duration": -1.0}),
        ("g_v", {"g_v": -1e-3}),
        ("f_low", {"f_low": 0.0}),
        ("f_high", {"f_high": 0.4}),
        ("f_high", {"f_high": 990.0}),
        ("seed", {"seed": -1}),
        ("order", {"order": 0}),
        ("ramp", {"ramp": 20.0}),
    ],
)
def test_white_noise_bad_field(field: str, kwargs: dict[str, float]) -> None:
    with pytest.raises(ParameterError) as info:
        WhiteNoiseRoad(duration=kwargs.pop("duration", 10.0), **kwargs)  # type: ignore[arg-type]
    assert info.value.field == field


def test_iso_class_levels_step_by_four() -> None:
    classes = list(ISO8608_GD_N0)
    assert classes == list("ABCDEFGH")
    assert ISO8608_GD_N0["C"] == 256e-6
    assert ISO8608_GD_N0["H"] == pytest.approx(262144e-6, rel=1e-15)
    for lower, upper in itertools.pairwise(classes):
        ratio = iso8608_velocity_psd(upper, PAPER_SPEED) / iso8608_velocity_psd(lower, PAPER_SPEED)
        assert ratio == pytest.approx(4.0, rel=1e-12)


def test_iso_band_maps_spatial_to_time_frequency() -> None:
    road = ISO8608Road(road_class="D", speed=20.0, duration=5.0)
    assert road.white.f_low == pytest.approx(0.011 * 20.0, rel=1e-15)
    assert road.white.f_high == pytest.approx(2.83 * 20.0, rel=1e-15)
    assert road.white.g_v == pytest.approx((2 * math.pi * 0.1) ** 2 * 1024e-6 * 20.0, rel=1e-12)
    assert road.name == "iso8608-D"


def test_iso_realised_psd_ratio_between_classes() -> None:
    # Independent seeds, so the ratio is a statistical check of the class table, not an identity.
    b = ISO8608Road(road_class="B", duration=DURATION, seed=11).white
    c = ISO8608Road(road_class="C", duration=DURATION, seed=12).white
    f, pb, _ = _welch(b)
    _, pc, _ = _welch(c)
    band = (f >= 1.0) & (f <= 20.0)
    assert np.mean(pc[band]) / np.mean(pb[band]) == pytest.approx(4.0, rel=2 * PSD_BAND_TOL)
    assert np.mean(pc[band]) == pytest.approx(c.g_v, rel=PSD_BAND_TOL)


def test_iso_displacement_psd_follows_the_spatial_spectrum() -> None:
    # G_d,time(f) = G_d(n = f / V) / V with G_d(n) = G_d(n0) (n / n0)^-2: the ISO 8608 definition.
    speed = PAPER_SPEED
    road = ISO8608Road(road_class="C", speed=speed, duration=DURATION, seed=4).white
    f, _, px = _welch(road)
    for lo in (1.0, 2.0, 4.0, 8.0):
        octave = (f >= lo) & (f < 2 * lo)
        n = f[octave] / speed
        expected = 256e-6 * (n / 0.1) ** -2 / speed
        assert np.mean(px[octave] / expected) == pytest.approx(1.0, rel=PSD_OCTAVE_TOL), lo


def test_iso_bad_class_and_band() -> None:
    with pytest.raises(ParameterError) as info:
        ISO8608Road(road_class="Z", duration=5.0)
    assert info.value.field == "road_class"
    with pytest.raises(ParameterError) as info:
        ISO8608Road(n_max=100.0, duration=5.0)
    assert info.value.field == "n_max"
