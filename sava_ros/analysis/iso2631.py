"""ISO 2631-1:1997 frequency weightings (Wk vertical seated, Wd horizontal) and the comfort metrics.

Each weighting is the cascade of the standard's analog filter definitions (ISO 2631-1 Annex A, written
as in ISO 8041-1:2017 Table 3), with s = j 2 pi f and omega_i = 2 pi f_i::

    band-limiting high-pass   H_h = s^2 / (s^2 + omega_1 s / Q_1 + omega_1^2),           Q_1 = 1/sqrt(2)
    band-limiting low-pass    H_l = omega_2^2 / (s^2 + omega_2 s / Q_2 + omega_2^2),     Q_2 = 1/sqrt(2)
    a-v transition            H_t = (1 + s / omega_3) / (1 + s / (Q_4 omega_4) + s^2 / omega_4^2)
    upward step               H_s = (s^2 + omega_5 s / Q_5 + omega_5^2) / (s^2 + omega_6 s / Q_6 + omega_6^2)
    weighting                 W   = K H_h H_l H_t H_s

The upward step goes from (f5 / f6)^2 at low frequency to 1 at high frequency; this is the form whose
magnitude reproduces the tabulated weighting factors (ISO 2631-1 Table 3, ISO 8041-1 Annex B) to their
printed precision. A weighting without a step (Wd) has f5 = f6 = inf.

The digital filter for a sampled signal is the bilinear transform of each section with its corner
frequencies pre-warped (omega -> 2 fs tan(omega / (2 fs))), so every corner lands exactly; at fs = 1 kHz
the magnitude stays within 1.5 % of the analog one up to 80 Hz, far inside ISO 8041-1's +12 %/-11 %.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from sava_ros.errors import ParameterError
from sava_ros.files import quote

FloatArray = NDArray[np.float64]
Poly = tuple[list[float], list[float]]  # (numerator, denominator) in s, highest power first

_Q_BUTTERWORTH = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class Weighting:
    """Parameters of one ISO 2631-1 / ISO 8041-1 frequency weighting (frequencies in Hz)."""

    name: str
    f3: float
    """a-v transition zero [Hz] (acceleration-proportional below, velocity-proportional above)."""
    f4: float
    """a-v transition pole pair [Hz]."""
    q4: float
    """Quality factor of the a-v transition pole pair [-]."""
    f5: float = math.inf
    """Upward-step zero pair [Hz]; inf = no step."""
    q5: float = 1.0
    f6: float = math.inf
    """Upward-step pole pair [Hz]; inf = no step."""
    q6: float = 1.0
    f1: float = 0.4
    """Band-limiting high-pass corner [Hz] (2nd-order Butterworth)."""
    f2: float = 100.0
    """Band-limiting low-pass corner [Hz] (2nd-order Butterworth)."""
    gain: float = 1.0
    """Overall gain K [-]."""

    def __post_init__(self) -> None:
        for field in ("f1", "f2", "f3", "f4", "f5", "f6", "q4", "q5", "q6", "gain"):
            value = getattr(self, field)
            if not value > 0:
                raise ParameterError(field, f"must be > 0 (inf for an absent section), got {quote(value)}")

    @property
    def has_step(self) -> bool:
        return math.isfinite(self.f5) and math.isfinite(self.f6)


#: Wk: vertical (z) whole-body vibration at the seat surface (ISO 2631-1 Table A.2; health, comfort).
WK = Weighting("Wk", f3=12.5, f4=12.5, q4=0.63, f5=2.37, q5=0.91, f6=3.35, q6=0.91)
#: Wd: horizontal (x, y) whole-body vibration at the seat surface.
WD = Weighting("Wd", f3=2.0, f4=2.0, q4=0.63)
WEIGHTINGS: dict[str, Weighting] = {"Wk": WK, "Wd": WD}


def get_weighting(weighting: str | Weighting) -> Weighting:
    """A :class:`Weighting` from itself or its name in :data:`WEIGHTINGS`."""
    if isinstance(weighting, Weighting):
        return weighting
    try:
        return WEIGHTINGS[weighting]
    except KeyError:
        raise ParameterError("weighting", f"unknown weighting {weighting!r}; valid: {', '.join(WEIGHTINGS)}") from None


def _sections(w: Weighting, omega: Callable[[float], float]) -> list[Poly]:
    """The analog sections in s, with each corner frequency [Hz] mapped to rad/s by ``omega``."""
    w1, w2, w3, w4 = omega(w.f1), omega(w.f2), omega(w.f3), omega(w.f4)
    sections: list[Poly] = [
        ([1.0, 0.0, 0.0], [1.0, w1 / _Q_BUTTERWORTH, w1**2]),
        ([w2**2], [1.0, w2 / _Q_BUTTERWORTH, w2**2]),
        # (1 + s/w3) / (1 + s/(q4 w4) + s^2/w4^2), multiplied through by w4^2.
        ([w4**2 / w3, w4**2] if math.isfinite(w3) else [w4**2], [1.0, w4 / w.q4, w4**2]),
    ]
    if w.has_step:
        w5, w6 = omega(w.f5), omega(w.f6)
        sections.append(([1.0, w5 / w.q5, w5**2], [1.0, w6 / w.q6, w6**2]))
    return sections


def _analog_omega(f: float) -> float:
    return 2.0 * math.pi * f


def analog_response(f: ArrayLike, weighting: str | Weighting = "Wk") -> NDArray[np.complex128]:
    """Complex analog response W(j 2 pi f) of ``weighting`` at frequencies ``f`` [Hz]."""
    w = get_weighting(weighting)
    s = 2j * np.pi * np.asarray(f, dtype=np.float64)
    h = np.full(s.shape, w.gain, dtype=np.complex128)
    for num, den in _sections(w, _analog_omega):
        h *= np.polyval(num, s) / np.polyval(den, s)
    return h


def weighting_factor(f: ArrayLike, weighting: str | Weighting = "Wk") -> FloatArray:
    """Weighting factor |W(f)| [-] at ``f`` [Hz]: the quantity ISO 2631-1 Table 3 tabulates."""
    return np.abs(analog_response(f, weighting))


def digital_sos(fs: float, weighting: str | Weighting = "Wk") -> FloatArray:
    """Second-order sections (scipy ``sos``, shape (n, 6)) realising ``weighting`` at ``fs`` [Hz].

    Bilinear transform with every corner pre-warped; ``fs`` must exceed 2 * f2 (200 Hz) so that the
    band-limiting low-pass corner is below Nyquist.
    """
    w = get_weighting(weighting)
    if not (math.isfinite(fs) and fs > 2.0 * w.f2):
        raise ParameterError("fs", f"must exceed 2 * f2 = {2 * w.f2:g} Hz for {w.name}, got {quote(fs)}")

    def prewarped(f: float) -> float:
        return 2.0 * fs * math.tan(math.pi * f / fs) if math.isfinite(f) else math.inf

    sos = [
        signal.tf2sos(*signal.bilinear(np.asarray(num), np.asarray(den), fs)) for num, den in _sections(w, prewarped)
    ]
    out = np.vstack(sos).astype(np.float64)
    out[0, :3] *= w.gain
    return out


def weight(a: ArrayLike, fs: float, weighting: str | Weighting = "Wk") -> FloatArray:
    """Frequency-weighted acceleration a_w(t) [m/s^2] of ``a`` [m/s^2] sampled at ``fs`` [Hz].

    Causal filtering from rest, as a vibration meter does; discard the first seconds (the 0.4 Hz
    high-pass settles in about 2 s) if the record does not start at rest.
    """
    x = np.asarray(a, dtype=np.float64)
    if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)):
        raise ParameterError("a", "must be a non-empty 1-D array of finite accelerations")
    return np.asarray(signal.sosfilt(digital_sos(fs, weighting), x), dtype=np.float64)


def weighted_rms(a: ArrayLike, fs: float, weighting: str | Weighting = "Wk") -> float:
    """Weighted r.m.s. acceleration a_w = sqrt(mean(a_w(t)^2)) [m/s^2] (ISO 2631-1 6.1, Eq. 1)."""
    aw = weight(a, fs, weighting)
    return float(np.sqrt(np.mean(aw**2)))


def vdv(a: ArrayLike, fs: float, weighting: str | Weighting = "Wk") -> float:
    """Vibration dose value VDV = (integral of a_w(t)^4 dt)^(1/4) [m/s^1.75] (ISO 2631-1 6.3.2).

    The fourth power makes it sensitive to shocks such as the ride swell, where the r.m.s. is not.
    """
    aw = weight(a, fs, weighting)
    return float((np.sum(aw**4) / fs) ** 0.25)
