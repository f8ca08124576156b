"""ISO 2631-1 weightings against the standards' own tables; digital filter, r.m.s. and VDV.

Reference values
----------------
* ISO 8041-1:2017 Annex B, Table B.8 (Wk) and Table B.3 (Wd): design-goal weighting factors at the
  exact one-third-octave centres 10^(n/10) Hz, printed to 4 significant figures. Transcribed from the
  standard in the ``jmrplens/phonometry`` repository, ``tests/reference_data/vibration.py``
  (``ISO8041_1_ANNEX_B_FACTORS``, commit 2bcd6ea6accf88bc5a0addaf5c68f44d4f44e60a), whose author checks
  each cell against the printed dB column.
* ISO 2631-1:1997 Table 3 (Wk, factors printed x 1000, 3 digits, at the nominal band centres
  0.5-80 Hz), as transcribed in public whole-body-vibration code and consistent with Table B.8.
* ISO 8041-1:2017 Tables 4 and 5 (same source): the tolerance on a realised weighting is +12 %/-11 %
  between ft2 = 10^-0.2 Hz and ft3 = 10^1.8 Hz and +26 %/-21 % out to ft1 = 10^-0.6, ft4 = 10^2.2 Hz.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from sava_ros.analysis.iso2631 import (
    WD,
    WK,
    Weighting,
    digital_sos,
    get_weighting,
    vdv,
    weight,
    weighted_rms,
    weighting_factor,
)
from sava_ros.errors import ParameterError

# ISO 8041-1:2017 Table B.8 (Wk), band number n -> factor at 10^(n/10) Hz.
ISO8041_WK = {
    -10: 0.03121, -9: 0.04931, -8: 0.07756, -7: 0.1207, -6: 0.1832, -5: 0.2644, -4: 0.3504,
    -3: 0.4188, -2: 0.4588, -1: 0.4767, 0: 0.4825, 1: 0.4846, 2: 0.4935, 3: 0.5308, 4: 0.6335,
    5: 0.8071, 6: 0.9648, 7: 1.039, 8: 1.054, 9: 1.037, 10: 0.9884, 11: 0.8989, 12: 0.7743,
    13: 0.6373, 14: 0.5103, 15: 0.4031, 16: 0.316, 17: 0.2451, 18: 0.1857, 19: 0.1339, 20: 0.08873,
    21: 0.05311, 22: 0.02922, 23: 0.01528, 24: 0.007795, 25: 0.003935, 26: 0.001978,
}  # fmt: skip
# ISO 8041-1:2017 Table B.3 (Wd).
ISO8041_WD = {
    -10: 0.06242, -9: 0.09867, -8: 0.1553, -7: 0.242, -6: 0.3682, -5: 0.533, -4: 0.7097,
    -3: 0.854, -2: 0.9443, -1: 0.9914, 0: 1.011, 1: 1.007, 2: 0.9707, 3: 0.8913, 4: 0.7733,
    5: 0.6398, 6: 0.5143, 7: 0.4081, 8: 0.3226, 9: 0.255, 10: 0.2017, 11: 0.1597, 12: 0.1266,
    13: 0.1004, 14: 0.07958, 15: 0.06299, 16: 0.04965, 17: 0.03872, 18: 0.02946, 19: 0.0213,
    20: 0.01414, 21: 0.008478, 22: 0.004668, 23: 0.002442, 24: 0.001246, 25: 0.0006293,
    26: 0.0003164,
}  # fmt: skip
# ISO 2631-1:1997 Table 3, Wk at the nominal one-third-octave centres [Hz].
ISO2631_TABLE3_WK = {
    0.5: 0.418, 0.63: 0.459, 0.8: 0.477, 1.0: 0.482, 1.25: 0.484, 1.6: 0.494, 2.0: 0.531,
    2.5: 0.631, 3.15: 0.804, 4.0: 0.967, 5.0: 1.039, 6.3: 1.054, 8.0: 1.036, 10.0: 0.988,
    12.5: 0.902, 16.0: 0.768, 20.0: 0.636, 25.0: 0.513, 31.5: 0.405, 40.0: 0.314, 50.0: 0.246,
    63.0: 0.186, 80.0: 0.132,
}  # fmt: skip

#: 4 significant figures: half a unit in the 4th figure is at most 5e-4 of the value.
PRINT_REL_4SF = 5e-4
#: Table 3 prints 3 decimals of factors evaluated at nominal (not exact) centres: one unit in the last place.
TABLE3_ABS = 1e-3
#: ISO 8041-1 Table 5 tolerances on a realised weighting: (upper, lower) as fractions.
ISO8041_TOL_MID = (0.12, 0.11)  # ft2 <= f <= ft3
ISO8041_TOL_OUTER = (0.26, 0.21)  # ft1 < f < ft2 and ft3 < f < ft4
FT1, FT2, FT3, FT4 = 10**-0.6, 10**-0.2, 10**1.8, 10**2.2
#: What the pre-warped bilinear realisation achieves at fs = 1 kHz, 0.5-80 Hz (the 100 Hz low-pass warps).
DIGITAL_TOL_1KHZ = 0.015
FS = 1000.0


@pytest.mark.parametrize(("table", "weighting"), [(ISO8041_WK, WK), (ISO8041_WD, WD)], ids=["Wk", "Wd"])
def test_analog_factors_match_iso8041_annex_b(table: dict[int, float], weighting: Weighting) -> None:
    n = np.array(list(table))
    expected = np.array(list(table.values()))
    np.testing.assert_allclose(weighting_factor(10.0 ** (n / 10.0), weighting), expected, rtol=PRINT_REL_4SF)


def test_analog_wk_matches_iso2631_table3() -> None:
    f = np.array(list(ISO2631_TABLE3_WK))
    expected = np.array(list(ISO2631_TABLE3_WK.values()))
    np.testing.assert_allclose(weighting_factor(f, "Wk"), expected, rtol=0, atol=TABLE3_ABS)


def test_named_and_object_weightings_agree() -> None:
    assert get_weighting("Wk") is WK
    np.testing.assert_array_equal(weighting_factor([1.0, 8.0], "Wd"), weighting_factor([1.0, 8.0], WD))
    with pytest.raises(ParameterError) as info:
        get_weighting("Wz")
    assert info.value.field == "weighting"


def _digital_error(fs: float, weighting: Weighting, f: np.ndarray) -> np.ndarray:
    _, h = signal.sosfreqz(digital_sos(fs, weighting), worN=f, fs=fs)
    return np.asarray(np.abs(h) / weighting_factor(f, weighting) - 1.0)


@pytest.mark.parametrize("weighting", [WK, WD], ids=["Wk", "Wd"])
def test_digital_matches_analog_at_1khz(weighting: Weighting) -> None:
    f = np.logspace(np.log10(0.5), np.log10(80.0), 300)
    assert np.max(np.abs(_digital_error(FS, weighting, f))) < DIGITAL_TOL_1KHZ


@pytest.mark.parametrize("weighting", [WK, WD], ids=["Wk", "Wd"])
def test_digital_within_iso8041_tolerance(weighting: Weighting) -> None:
    mid = np.logspace(np.log10(FT2), np.log10(FT3), 200)
    err = _digital_error(FS, weighting, mid)
    assert np.all(err < ISO8041_TOL_MID[0]) and np.all(err > -ISO8041_TOL_MID[1])
    outer = np.concatenate(
        [np.logspace(np.log10(FT1), np.log10(FT2), 50), np.logspace(np.log10(FT3), np.log10(FT4), 50)]
    )[1:-1]
    err = _digital_error(FS, weighting, outer)
    assert np.all(err < ISO8041_TOL_OUTER[0]) and np.all(err > -ISO8041_TOL_OUTER[1])


def test_digital_needs_fs_above_twice_the_band_limit() -> None:
    with pytest.raises(ParameterError) as info:
        digital_sos(150.0, "Wk")
    assert info.value.field == "fs"


#: Steady-state r.m.s. of a weighted sine vs |W(f)| A / sqrt(2): the digital error at f (< 0.4 % to 40 Hz)
#: plus the truncation of a non-integer number of periods (none here: whole periods are kept).
SINE_RMS_REL = 5e-3
SETTLE = 5.0  # s; the 0.4 Hz high-pass transient has decayed to < 1e-4


@pytest.mark.parametrize("f0", [1.0, 4.0, 6.3, 16.0, 40.0])
def test_rms_of_a_pure_sine(f0: float) -> None:
    amplitude = 2.0
    t = np.arange(0.0, SETTLE + 20.0, 1.0 / FS)
    a = amplitude * np.sin(2 * np.pi * f0 * t)
    aw = weight(a, FS)[int(SETTLE * FS) :]
    expected = float(weighting_factor(f0)) * amplitude / math.sqrt(2.0)
    assert math.sqrt(float(np.mean(aw**2))) == pytest.approx(expected, rel=SINE_RMS_REL)
    # weighted_rms() over the whole record includes the start-up; on a long record it converges.
    long = amplitude * np.sin(2 * np.pi * f0 * np.arange(0.0, 200.0, 1.0 / FS))
    assert weighted_rms(long, FS) == pytest.approx(expected, rel=2 * SINE_RMS_REL)


def test_vdv_of_a_pure_sine() -> None:
    # For a_w = B sin(w t) over T whole periods, integral a_w^4 dt = 3/8 B^4 T.
    f0, amplitude, duration = 6.3, 1.5, 200.0
    a = amplitude * np.sin(2 * np.pi * f0 * np.arange(0.0, duration, 1.0 / FS))
    b = float(weighting_factor(f0)) * amplitude
    assert vdv(a, FS) == pytest.approx((3.0 / 8.0 * b**4 * duration) ** 0.25, rel=SINE_RMS_REL)


def test_vdv_weighs_shocks_more_than_rms() -> None:
    # A short burst in a long quiet record: doubling the quiet time halves the mean square (r.m.s. / sqrt 2)
    # but leaves the VDV, a dose, unchanged.
    burst = np.sin(2 * np.pi * 5.0 * np.arange(0.0, 1.0, 1.0 / FS))
    short = np.concatenate([np.zeros(2000), burst, np.zeros(8000)])
    long = np.concatenate([short, np.zeros(11000)])
    assert weighted_rms(long, FS) == pytest.approx(weighted_rms(short, FS) / math.sqrt(2.0), rel=1e-6)
    assert vdv(long, FS) == pytest.approx(vdv(short, FS), rel=1e-6)


def test_bad_signal() -> None:
    for bad in ([], [[1.0, 2.0]], [1.0, float("nan")]):
        with pytest.raises(ParameterError) as info:
            weighted_rms(bad, FS)
        assert info.value.field == "a"
