"""H1 estimates against an analytic system; peak/RMS/reduction helpers on exact inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from sava_ros.analysis.spectra import (
    PeakRms,
    band_peak_rms,
    coherence,
    h1_estimate,
    percent_reduction,
    time_peak_rms,
)
from sava_ros.errors import ParameterError

FS = 200.0
DURATION = 300.0
NPERSEG = 2048  # 0.1 Hz bins, ~58 Welch averages over 300 s
FN, ZETA = 5.0, 0.2  # half-power bandwidth 2 zeta fn = 2 Hz >> 0.1 Hz bins: negligible resolution bias
#: Output noise of 2 % of the output RMS gives coherence > 0.98 up to 20 Hz (|H| = 0.07 there), so the H1
#: random error sqrt((1 - g^2) / (2 n g^2)) stays < 1.5 % per bin (4 sigma < 6 %, 5 % holds for this seed).
H1_MAG_REL = 0.05
H1_PHASE_DEG = 3.0
EXACT = 1e-12


def _system() -> signal.TransferFunction:
    wn = 2 * math.pi * FN
    return signal.TransferFunction([wn**2], [1.0, 2 * ZETA * wn, wn**2])


@pytest.fixture(scope="module")
def records() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(42)
    t = np.arange(0.0, DURATION, 1.0 / FS)
    x = rng.standard_normal(t.size)
    _, y, _ = signal.lsim(_system(), x, t)
    noise = 0.02 * np.std(y) * rng.standard_normal(t.size)
    return t, x, y + noise


def test_h1_recovers_the_analytic_transfer_function(records: tuple[np.ndarray, ...]) -> None:
    _, x, y = records
    f, h = h1_estimate(x, y, FS, nperseg=NPERSEG)
    band = (f >= 0.5) & (f <= 20.0)
    _, exact = signal.freqresp(_system(), 2 * np.pi * f[band])
    # lsim drives the system with the linearly interpolated input: a triangular (zero-phase) hold whose
    # spectrum is sinc^2(f / fs), 3 % at 20 Hz; part of the exact answer, not of the estimator's error.
    exact = exact * np.sinc(f[band] / FS) ** 2
    np.testing.assert_allclose(np.abs(h[band]), np.abs(exact), rtol=H1_MAG_REL)
    phase_err = np.degrees(np.angle(h[band] / exact))
    assert np.max(np.abs(phase_err)) < H1_PHASE_DEG
    # The resonance peak is where the analytic one is: fn sqrt(1 - 2 zeta^2).
    peak = band_peak_rms(f, np.abs(h), 1.0, 20.0).peak
    assert peak == pytest.approx(1.0 / (2 * ZETA * math.sqrt(1 - ZETA**2)), rel=H1_MAG_REL)


def test_coherence_high_where_signal_dominates(records: tuple[np.ndarray, ...]) -> None:
    _, x, y = records
    f, c = coherence(x, y, FS, nperseg=NPERSEG)
    assert np.all((c >= 0.0) & (c <= 1.0 + 1e-12))
    # Output noise is 2 % of the output RMS: near the resonance the SNR per bin is highest.
    assert np.mean(c[(f >= 3.0) & (f <= 7.0)]) > 0.95
    # Far above the resonance |H| -> 0 and the noise dominates.
    assert np.mean(c[(f >= 60.0) & (f <= 90.0)]) < 0.5


def test_h1_argument_errors() -> None:
    with pytest.raises(ParameterError) as info:
        h1_estimate(np.zeros(100), np.zeros(99), FS, nperseg=32)
    assert info.value.field == "x"
    with pytest.raises(ParameterError) as info:
        h1_estimate(np.zeros(100), np.zeros(100), FS, nperseg=1000)
    assert info.value.field == "nperseg"


def test_band_peak_rms_exact() -> None:
    f = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    mag = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    result = band_peak_rms(f, mag, 1.0, 3.0)
    assert result == PeakRms(peak=4.0, rms=pytest.approx(math.sqrt((4 + 9 + 16) / 3), rel=EXACT))
    # Complex input: the magnitude counts.
    assert band_peak_rms(f, mag * np.exp(1j * f), 1.0, 3.0).rms == pytest.approx(result.rms, rel=EXACT)


def test_band_peak_rms_errors() -> None:
    f = np.array([0.0, 1.0, 2.0])
    with pytest.raises(ParameterError, match="no frequency bin"):
        band_peak_rms(f, f, 1.2, 1.8)
    with pytest.raises(ParameterError):
        band_peak_rms(f, f, 2.0, 1.0)
    with pytest.raises(ParameterError):
        band_peak_rms(f, f[:2], 0.0, 2.0)


def test_time_peak_rms_exact() -> None:
    assert time_peak_rms([3.0, -4.0]) == PeakRms(4.0, math.sqrt(12.5))
    t = np.arange(0.0, 1.0, 1e-3)
    sine = time_peak_rms(2.0 * np.sin(2 * np.pi * 5.0 * t))
    assert sine.rms == pytest.approx(2.0 / math.sqrt(2.0), rel=EXACT)
    assert sine.peak == pytest.approx(2.0, rel=EXACT)
    with pytest.raises(ParameterError):
        time_peak_rms([])


def test_percent_reduction_exact() -> None:
    assert percent_reduction(0.62, 1.0) == pytest.approx(38.0, rel=EXACT)
    assert percent_reduction(1.2, 1.0) == pytest.approx(-20.0, rel=EXACT)
    assert percent_reduction(3.0, 3.0) == 0.0
    with pytest.raises(ParameterError) as info:
        percent_reduction(1.0, 0.0)
    assert info.value.field == "baseline_value"
    with pytest.raises(ParameterError):
        percent_reduction(float("nan"), 1.0)
