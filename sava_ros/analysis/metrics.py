"""From a :class:`~sava_ros.sim.result.SimResult` to the numbers of the paper's tables and beyond.

Every function takes any SimResult (offline runs, or recorded bags converted to SimResults), reads its
columns by name and its sample rate from its time vector, so the same tables can be computed from a
simulation and from a bench recording.

Definitions (see ``docs/experiments.md`` for why):

* time metrics (Tables 2, 3, 6, 7): peak |y| and RMS of y over the window [t0, t1] of the swell run;
* transfer metrics (Tables 4, 5, 8, 9; Figs. 8-10, 14, 15): H1 = P_xy / P_xx from the road velocity v_d
  to the output (Welch, Hann, ~``resolution_hz`` bins), summarised by the peak of |H| and the RMS of |H|
  over the analysis band (:func:`sava_ros.analysis.spectra.band_peak_rms`);
* reductions: 100 (1 - case / case 1), as in the paper;
* comfort: ISO 2631-1 Wk-weighted RMS and VDV of an acceleration;
* switching rate: crossings of the middle of [A_vmin, A_vmax] per second, i.e. the bistate switches of
  an on/off law (a continuous law counts as switching when it crosses mid-range).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sava_ros.analysis import iso2631
from sava_ros.analysis.paper import Kind, TableSpec
from sava_ros.analysis.spectra import PeakRms, band_peak_rms, h1_estimate, percent_reduction, time_peak_rms
from sava_ros.control.base import Case
from sava_ros.errors import ParameterError
from sava_ros.files import quote
from sava_ros.models import sava as hyd
from sava_ros.sim.result import SimResult

FloatArray = NDArray[np.float64]

#: Relative spread of the sampling intervals above which a record is not uniformly sampled.
UNIFORM_SAMPLING_REL = 1e-6
#: Input of every transfer function of the paper: the road velocity (Figs. 7-10, 14, 15).
ROAD_VELOCITY = "v_d"


@dataclass(frozen=True)
class MetricSettings:
    """How the tables are computed from runs (documented in docs/experiments.md)."""

    band: tuple[float, float] = (0.5, 20.0)
    """Analysis band [Hz] of the transfer metrics: body (~1.3 Hz), seat (~3.3 Hz), human (6-9 Hz) and
    wheel-hop (~11.7 Hz) modes, inside the white-noise road's 0.5-30 Hz band."""
    resolution_hz: float = 0.125
    """Target Welch bin width [Hz]: nperseg is the power of two nearest fs / resolution_hz."""
    window: tuple[float, float] = (0.0, 4.0)
    """Time window [s] of the swell peak and RMS: from rest until the response has decayed."""

    def __post_init__(self) -> None:
        lo, hi = self.band
        if not 0 < lo < hi:
            raise ParameterError("band", f"must satisfy 0 < f_lo < f_hi [Hz], got {quote(self.band)}")
        if not self.resolution_hz > 0:
            raise ParameterError("resolution_hz", f"must be > 0 Hz, got {quote(self.resolution_hz)}")
        if not 0 <= self.window[0] < self.window[1]:
            raise ParameterError("window", f"must satisfy 0 <= t0 < t1 [s], got {quote(self.window)}")


@dataclass(frozen=True)
class Transfer:
    """A transfer-function estimate: frequencies [Hz] and complex H [units(output) / (m/s)]."""

    f: FloatArray
    h: NDArray[np.complex128]
    output: str
    unit: str

    @property
    def magnitude(self) -> FloatArray:
        return np.asarray(np.abs(self.h), dtype=np.float64)


@dataclass(frozen=True)
class Comfort:
    """ISO 2631-1 comfort figures of one acceleration signal."""

    wk_rms: float
    """Wk-weighted RMS acceleration [m/s^2]."""
    vdv: float
    """Vibration dose value [m/s^1.75]."""


def sample_rate(result: SimResult) -> float:
    """Sample rate [Hz] of a uniformly sampled result; raises ParameterError otherwise."""
    t = np.asarray(result.t, dtype=np.float64)
    if t.size < 2:
        raise ParameterError("t", "a result needs at least two samples")
    dt = np.diff(t)
    mean = float(np.mean(dt))
    if not mean > 0 or float(np.max(np.abs(dt - mean))) > UNIFORM_SAMPLING_REL * mean + 1e-12:
        raise ParameterError("t", "the result is not uniformly sampled; resample it first")
    return 1.0 / mean


def window_mask(result: SimResult, window: tuple[float, float]) -> NDArray[np.bool_]:
    """Samples with t0 <= t - t_first <= t1: the window is relative to the record's first sample, so a
    recording whose clock does not start at 0 (a bag) is windowed like a simulation."""
    t = np.asarray(result.t, dtype=np.float64)
    rel = t - t[0]
    mask = (rel >= window[0]) & (rel <= window[1])
    if not np.any(mask):
        raise ParameterError(
            "window", f"no samples of the result in [{window[0]}, {window[1]}] s after its first sample"
        )
    return mask


def windowed(result: SimResult, column: str, window: tuple[float, float] | None = None) -> FloatArray:
    """Samples of ``column`` inside ``window`` [s] (see :func:`window_mask`; None = the whole record)."""
    y = np.asarray(result[column], dtype=np.float64)
    return y if window is None else y[window_mask(result, window)]


def time_metric(result: SimResult, column: str, window: tuple[float, float] | None = None) -> PeakRms:
    """Peak |y| and RMS of ``column`` over ``window`` [s] (Tables 2, 3, 6, 7)."""
    return time_peak_rms(windowed(result, column, window))


def nperseg_for(fs: float, resolution_hz: float, n: int) -> int:
    """Welch segment length: the power of two nearest fs / resolution_hz, at most the record length."""
    target = 2 ** round(math.log2(fs / resolution_hz))
    return int(min(target, 2 ** int(math.log2(n))))


def transfer(
    result: SimResult, output: str, *, resolution_hz: float = MetricSettings.resolution_hz, input_: str = ROAD_VELOCITY
) -> Transfer:
    """H1 estimate from ``input_`` (default road velocity) to ``output`` (Figs. 8-10, 14, 15)."""
    fs = sample_rate(result)
    x = np.asarray(result[input_], dtype=np.float64)
    f, h = h1_estimate(x, result[output], fs, nperseg=nperseg_for(fs, resolution_hz, x.size))
    return Transfer(f=f, h=h, output=output, unit=f"{result.units(output)} / ({result.units(input_)})")


def transfer_metric(tr: Transfer, band: tuple[float, float]) -> PeakRms:
    """Peak and RMS of |H| over ``band`` [Hz] (Tables 4, 5, 8, 9)."""
    return band_peak_rms(tr.f, tr.magnitude, band[0], band[1])


def velocity_psd(
    result: SimResult, *, resolution_hz: float = MetricSettings.resolution_hz, column: str = ROAD_VELOCITY
) -> tuple[FloatArray, FloatArray]:
    """One-sided Welch PSD [(m/s)^2/Hz] of the road velocity (the content of the paper's Fig. 7)."""
    from scipy import signal

    fs = sample_rate(result)
    v = np.asarray(result[column], dtype=np.float64)
    f, p = signal.welch(v, fs=fs, window="hann", nperseg=nperseg_for(fs, resolution_hz, v.size))
    return np.asarray(f, dtype=np.float64), np.asarray(p, dtype=np.float64)


def reduction(value: PeakRms, baseline: PeakRms) -> tuple[float, float]:
    """(peak, RMS) reduction [%] of ``value`` against ``baseline``: 100 (1 - case / case 1)."""
    return (percent_reduction(value.peak, baseline.peak), percent_reduction(value.rms, baseline.rms))


def table_value(result: SimResult, spec: TableSpec, settings: MetricSettings) -> PeakRms:
    """The peak/RMS pair a table reports for one run (time response or transmissibility)."""
    if spec.kind is Kind.TIME:
        return time_metric(result, spec.column, settings.window)
    return transfer_metric(transfer(result, spec.column, resolution_hz=settings.resolution_hz), settings.band)


@dataclass(frozen=True)
class TableRow:
    case: Case
    value: PeakRms
    """Absolute peak and RMS (signal units for time tables, |H| units for transfer tables)."""
    reduction: tuple[float, float]
    """(peak, RMS) reduction against case 1 [%]."""
    paper: tuple[int, int] | None
    """The paper's (peak, RMS) reduction [%]; None for case 1."""


@dataclass(frozen=True)
class TableResult:
    spec: TableSpec
    rows: tuple[TableRow, ...]
    unit: str

    def row(self, case: Case) -> TableRow:
        return next(r for r in self.rows if r.case is case)

    def reductions(self) -> dict[int, tuple[float, float]]:
        """Case number (2-4) -> our (peak, RMS) reduction [%]."""
        return {r.case.number: r.reduction for r in self.rows if r.case is not Case.PASSIVE}


def compute_table(spec: TableSpec, runs: Mapping[Case, SimResult], settings: MetricSettings) -> TableResult:
    """One of Tables 2-9 from the four runs of its model and road (keyed by case)."""
    missing = [c.value for c in Case if c not in runs]
    if missing:
        raise ParameterError("runs", f"table {spec.number} needs a run of every case; missing {missing}")
    values = {c: table_value(runs[c], spec, settings) for c in Case}
    base = values[Case.PASSIVE]
    rows = tuple(TableRow(c, values[c], reduction(values[c], base), spec.paper.get(c.number)) for c in Case)
    base_run = runs[Case.PASSIVE]
    unit = (
        base_run.units(spec.column)
        if spec.kind is Kind.TIME
        else f"{base_run.units(spec.column)} / ({base_run.units(ROAD_VELOCITY)})"
    )
    return TableResult(spec=spec, rows=rows, unit=unit)


def comfort(result: SimResult, column: str, window: tuple[float, float] | None = None) -> Comfort:
    """ISO 2631-1 Wk-weighted RMS and VDV of the acceleration ``column`` [m/s^2] over ``window``."""
    fs = sample_rate(result)
    if window is None:
        a = np.asarray(result[column], dtype=np.float64)
        return Comfort(wk_rms=iso2631.weighted_rms(a, fs, "Wk"), vdv=iso2631.vdv(a, fs, "Wk"))
    # Weight the whole record first (a meter running from the start), then keep the window, so the
    # filter's start-up transient does not land inside the window. ISO 2631-1 Eqs. (1) and (9).
    inside = iso2631.weight(result[column], fs, "Wk")[window_mask(result, window)]
    return Comfort(wk_rms=float(np.sqrt(np.mean(inside**2))), vdv=float((np.sum(inside**4) / fs) ** 0.25))


def switching_rate(result: SimResult) -> tuple[float, float]:
    """Valve switches per second (seat, suspension): crossings of mid-range of [A_vmin, A_vmax]."""
    duration = len(result.t) / sample_rate(result)
    lim = hyd.area_limits(result.params)
    rates = []
    for i in range(2):
        high = result.cmd[:, i] > 0.5 * (lim[i, 0] + lim[i, 1])
        rates.append(float(np.count_nonzero(high[1:] != high[:-1])) / duration)
    return (rates[0], rates[1])


def command_excess(result: SimResult) -> float:
    """Largest command outside [A_vmin, A_vmax] of either valve, relative to A_vmax (0 when inside)."""
    lim = hyd.area_limits(result.params)
    excess = 0.0
    for i in range(2):
        c = result.cmd[:, i]
        over = max(float(np.max(c - lim[i, 1])), float(np.max(lim[i, 0] - c)), 0.0)
        excess = max(excess, over / lim[i, 1])
    return excess


def tyre_force_rms(result: SimResult, window: tuple[float, float] | None = None) -> float:
    """RMS of the tyre-force variation F_tire [N] about the static load (the handling measure of §5.1)."""
    return time_metric(result, "F_tire", window).rms


@dataclass(frozen=True)
class Offset:
    """Mean stroke of each SAVA and the mean SAVA force holding it (a static offset of the closed loop)."""

    stroke: tuple[float, float]
    """Mean stroke [m] of (seat, suspension) SAVA: stroke1 = x_a - x_s, stroke2 = x_s - x_u."""
    force: tuple[float, float]
    """Mean SAVA force A_p dP [N] of (seat, suspension)."""
    fraction: tuple[float, float]
    """|mean stroke| / half stroke [-]: the share of the rattle space the offset uses up."""


def stroke_offset(result: SimResult, window: tuple[float, float] | None = None) -> Offset:
    """Mean strokes and SAVA forces over ``window``. With the valves never shut, a passive SAVA cannot
    hold a pressure, so a mean stroke away from 0 on a zero-mean road means the closed loop settled in
    another equilibrium (the paper notes the system "may have more than one equilibrium point", §4)."""
    strokes = tuple(float(np.mean(windowed(result, f"stroke{i}", window))) for i in (1, 2))
    forces = tuple(float(np.mean(windowed(result, f"F{i}", window))) for i in (1, 2))
    frac = tuple(abs(m) / (sv.stroke / 2.0) for m, sv in zip(strokes, result.params.savas, strict=True))
    return Offset(stroke=(strokes[0], strokes[1]), force=(forces[0], forces[1]), fraction=(frac[0], frac[1]))
