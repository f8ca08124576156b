"""Spectral estimates and the reduction figures of the paper's Tables 2-9.

The paper compares designs by transfer functions from road velocity to seat acceleration or
displacement (Figs. 8-10, 14, 15; Tables 4, 5, 8, 9) and by time responses to the swell (Tables 2, 3,
6, 7), each summarised by a peak and an RMS and reported as a percentage reduction against case 1.

* :func:`h1_estimate`: H1 = P_xy / P_xx (Welch averages), unbiased by noise on the output y.
* :func:`band_peak_rms`: peak of |H| in a band and its RMS, *defined here* as
  sqrt(mean |H|^2 over the frequency bins inside [f_lo, f_hi]) - on an evenly spaced grid this is the
  root of the band-averaged power gain, i.e. the output RMS per unit white input PSD divided by
  sqrt(bandwidth). The paper does not define its "RMS reduction" of a transfer function; this is the
  reading that makes it an average of the plotted curve.
* :func:`time_peak_rms`: peak |y| and RMS of a time response.
* :func:`percent_reduction`: 100 (1 - case / baseline).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from sava_ros.errors import ParameterError
from sava_ros.files import quote

FloatArray = NDArray[np.float64]


class PeakRms(NamedTuple):
    """A peak and an RMS of the same quantity (same units)."""

    peak: float
    rms: float


def _signals(x: ArrayLike, y: ArrayLike, nperseg: int) -> tuple[FloatArray, FloatArray]:
    xa = np.asarray(x, dtype=np.float64)
    ya = np.asarray(y, dtype=np.float64)
    if xa.ndim != 1 or xa.shape != ya.shape:
        raise ParameterError("x", f"x and y must be 1-D arrays of equal length, got {xa.shape} and {ya.shape}")
    if not (isinstance(nperseg, int) and 8 <= nperseg <= xa.size):
        raise ParameterError("nperseg", f"must be an integer in [8, len(x) = {xa.size}], got {quote(nperseg)}")
    if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
        raise ParameterError("x", "x and y must be finite")
    return xa, ya


def h1_estimate(
    x: ArrayLike, y: ArrayLike, fs: float, *, nperseg: int, window: str = "hann"
) -> tuple[FloatArray, NDArray[np.complex128]]:
    """H1 transfer-function estimate from input ``x`` to output ``y`` sampled at ``fs`` [Hz].

    Returns ``(f [Hz], H)`` with H = P_xy / P_xx (cross and auto spectral densities, Welch, 50 %
    overlap); units of H are units(y) / units(x). Bins where P_xx = 0 give NaN.
    """
    xa, ya = _signals(x, y, nperseg)
    f, pxx = signal.welch(xa, fs=fs, window=window, nperseg=nperseg)
    _, pxy = signal.csd(xa, ya, fs=fs, window=window, nperseg=nperseg)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(pxx > 0, pxy / pxx, np.nan)
    return np.asarray(f, dtype=np.float64), np.asarray(h, dtype=np.complex128)


def coherence(
    x: ArrayLike, y: ArrayLike, fs: float, *, nperseg: int, window: str = "hann"
) -> tuple[FloatArray, FloatArray]:
    """Magnitude-squared coherence |P_xy|^2 / (P_xx P_yy) in [0, 1]; ~1 where y is linear in x."""
    xa, ya = _signals(x, y, nperseg)
    f, c = signal.coherence(xa, ya, fs=fs, window=window, nperseg=nperseg)
    return np.asarray(f, dtype=np.float64), np.asarray(c, dtype=np.float64)


def band_peak_rms(f: ArrayLike, mag: ArrayLike, f_lo: float, f_hi: float) -> PeakRms:
    """Peak of ``mag`` and sqrt(mean mag^2) over the bins with f_lo <= f <= f_hi (see module docstring)."""
    fa = np.asarray(f, dtype=np.float64)
    ma = np.abs(np.asarray(mag))
    if fa.shape != ma.shape or fa.ndim != 1:
        raise ParameterError("mag", f"f and mag must be 1-D arrays of equal length, got {fa.shape}, {ma.shape}")
    if not f_lo < f_hi:
        raise ParameterError("f_hi", f"band must have f_lo < f_hi, got [{f_lo}, {f_hi}]")
    band = (fa >= f_lo) & (fa <= f_hi)
    if not np.any(band):
        raise ParameterError("f_lo", f"no frequency bin in [{f_lo}, {f_hi}] Hz; widen the band or refine f")
    values = ma[band]
    if not np.all(np.isfinite(values)):
        raise ParameterError("mag", f"non-finite values in [{f_lo}, {f_hi}] Hz (P_xx = 0 in a bin?)")
    return PeakRms(float(np.max(values)), float(np.sqrt(np.mean(values**2))))


def time_peak_rms(y: ArrayLike) -> PeakRms:
    """Peak |y| and RMS sqrt(mean y^2) of a uniformly sampled time response (units of y)."""
    ya = np.asarray(y, dtype=np.float64)
    if ya.ndim != 1 or ya.size == 0 or not np.all(np.isfinite(ya)):
        raise ParameterError("signal", "must be a non-empty 1-D array of finite values")
    return PeakRms(float(np.max(np.abs(ya))), float(np.sqrt(np.mean(ya**2))))


def percent_reduction(case_value: float, baseline_value: float) -> float:
    """Reduction of ``case_value`` against ``baseline_value`` [%]: 100 (1 - case / baseline).

    Positive when the case is better (smaller) than the baseline, as in the paper's tables.
    """
    if not (math.isfinite(baseline_value) and baseline_value > 0):
        raise ParameterError("baseline_value", f"must be finite and > 0, got {quote(baseline_value)}")
    if not math.isfinite(case_value):
        raise ParameterError("case_value", f"must be finite, got {quote(case_value)}")
    return 100.0 * (1.0 - case_value / baseline_value)
