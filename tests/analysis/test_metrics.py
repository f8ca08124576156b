"""Metrics on exact inputs: SimResults built by hand so every column has a known value."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sava_ros.analysis import iso2631
from sava_ros.analysis.metrics import (
    MetricSettings,
    comfort,
    command_excess,
    compute_table,
    nperseg_for,
    sample_rate,
    stroke_offset,
    switching_rate,
    time_metric,
    transfer,
    transfer_metric,
    tyre_force_rms,
)
from sava_ros.analysis.paper import TABLES
from sava_ros.control.base import Case
from sava_ros.errors import ParameterError
from sava_ros.models import sava as hyd
from sava_ros.models.layout import LUMPED
from sava_ros.models.params import PlantParams
from sava_ros.sim.result import SimResult

FS = 1000.0
#: Peak and RMS of a sampled sine over whole periods are exact to rounding.
EXACT = 1e-9
#: H1 of a noiseless pure gain is the gain in every bin, to rounding of the FFTs.
H1_REL = 1e-9
#: The digital Wk filter is within 1.5 % of the analog |W(f)| (iso2631 module docstring); the 2 s before
#: the window let its 0.4 Hz high-pass settle.
WK_REL = 0.02


def hand_result(
    n: int,
    *,
    x_a: np.ndarray | None = None,
    x_u: np.ndarray | None = None,
    road_v: np.ndarray | None = None,
    cmd: np.ndarray | None = None,
) -> SimResult:
    params = PlantParams()
    x = np.zeros((n, LUMPED.size))
    x[:, LUMPED.av1], x[:, LUMPED.av2] = hyd.passive_areas(params)
    if x_a is not None:
        x[:, LUMPED.index("x_a")] = x_a
    if x_u is not None:
        x[:, LUMPED.index("x_u")] = x_u
    road = np.zeros((n, 2))
    if road_v is not None:
        road[:, 1] = road_v
    if cmd is None:
        cmd = np.tile(hyd.passive_areas(params), (n, 1))
    return SimResult(params=params, t=np.arange(n) / FS, x=x, cmd=np.asarray(cmd, dtype=float), road=road)


def test_sine_peak_and_rms() -> None:
    amp, f = 0.004, 2.0
    t = np.arange(int(5 * FS)) / FS  # 10 whole periods
    r = hand_result(t.size, x_a=amp * np.sin(2 * np.pi * f * t))
    pr = time_metric(r, "stroke1")
    assert pr.peak == pytest.approx(amp, rel=EXACT)
    assert pr.rms == pytest.approx(amp / math.sqrt(2), rel=EXACT)


def test_time_window_selects_samples() -> None:
    t = np.arange(int(4 * FS)) / FS
    step = np.where(t >= 2.0, 0.01, 0.0)
    r = hand_result(t.size, x_a=step)
    assert time_metric(r, "stroke1", (0.0, 1.9)).peak == 0.0
    assert time_metric(r, "stroke1", (2.0, 3.0)).rms == pytest.approx(0.01, rel=EXACT)
    with pytest.raises(ParameterError):
        time_metric(r, "stroke1", (10.0, 11.0))


def test_window_is_relative_to_the_first_sample() -> None:
    """A recording whose clock starts late (a bag) is windowed like a simulation starting at 0."""
    t = np.arange(int(4 * FS)) / FS
    r = hand_result(t.size, x_a=np.where(t >= 2.0, 0.01, 0.0))
    late = SimResult(params=r.params, t=r.t + 1.7e3, x=r.x, cmd=r.cmd, road=r.road)
    for window in ((0.0, 1.9), (2.0, 3.0), (0.0, 4.0)):
        assert time_metric(late, "stroke1", window) == time_metric(r, "stroke1", window)


def test_h1_of_pure_gain_is_the_gain() -> None:
    gain = 0.37
    v = np.random.default_rng(1).standard_normal(int(20 * FS))
    r = hand_result(v.size, x_a=gain * v, road_v=v)
    tr = transfer(r, "stroke1")
    assert np.allclose(np.abs(tr.h[1:]), gain, rtol=H1_REL)
    pr = transfer_metric(tr, MetricSettings().band)
    assert pr.peak == pytest.approx(gain, rel=H1_REL)
    assert pr.rms == pytest.approx(gain, rel=H1_REL)
    assert tr.unit == "m / (m/s)"


def test_nperseg_is_nearest_power_of_two_within_record() -> None:
    assert nperseg_for(1000.0, 0.125, 10**6) == 8192
    assert nperseg_for(1000.0, 0.125, 5000) == 4096
    assert nperseg_for(500.0, 0.125, 10**6) == 4096


def test_sample_rate_and_non_uniform_time() -> None:
    r = hand_result(100)
    assert sample_rate(r) == pytest.approx(FS, rel=1e-12)
    bad = SimResult(params=r.params, t=np.r_[0.0, 0.001, 0.003, 0.004], x=r.x[:4], cmd=r.cmd[:4], road=r.road[:4])
    with pytest.raises(ParameterError, match="uniformly"):
        sample_rate(bad)


def test_switching_rate_counts_mid_range_crossings() -> None:
    params = PlantParams()
    lim = hyd.area_limits(params)
    n = int(2 * FS)
    k = np.arange(n)
    # seat valve toggles every 100 samples (20 switches in 2 s minus the first edge), suspension stays.
    seat = np.where((k // 100) % 2 == 0, lim[0, 0], lim[0, 1])
    susp = np.full(n, lim[1, 1])
    r = hand_result(n, cmd=np.column_stack([seat, susp]))
    s1, s2 = switching_rate(r)
    assert s1 == pytest.approx(19 / 2.0, rel=EXACT)
    assert s2 == 0.0


def test_command_excess() -> None:
    params = PlantParams()
    lim = hyd.area_limits(params)
    inside = hand_result(10)
    assert command_excess(inside) == 0.0
    cmd = np.tile([lim[0, 1] * 1.1, lim[1, 0]], (10, 1))
    assert command_excess(hand_result(10, cmd=cmd)) == pytest.approx(0.1, rel=1e-9)


def test_tyre_force_rms_of_a_sine() -> None:
    amp = 0.001
    t = np.arange(int(2 * FS)) / FS
    r = hand_result(t.size, x_u=amp * np.sin(2 * np.pi * 5.0 * t))
    k_u = r.params.vehicle.k_u
    assert tyre_force_rms(r) == pytest.approx(k_u * amp / math.sqrt(2), rel=EXACT)


def test_comfort_of_a_sine_follows_the_wk_factor() -> None:
    amp, f = 1.0, 4.0
    t = np.arange(int(12 * FS)) / FS
    r = hand_result(t.size, road_v=amp * np.sin(2 * np.pi * f * t))  # any column: here v_d
    c = comfort(r, "v_d", (2.0, 12.0))
    expected = float(iso2631.weighting_factor(f)) * amp / math.sqrt(2)
    assert c.wk_rms == pytest.approx(expected, rel=WK_REL)
    # VDV of a steady sine over T: (3/8 T)^(1/4) times its weighted amplitude.
    assert c.vdv == pytest.approx((3 / 8 * 10.0) ** 0.25 * expected * math.sqrt(2), rel=WK_REL)


def test_reduction_of_case_1_against_itself_is_zero() -> None:
    v = np.random.default_rng(2).standard_normal(int(10 * FS))
    t = np.arange(v.size) / FS
    r = hand_result(v.size, x_a=0.01 * np.sin(2 * np.pi * 3 * t) + 0.001 * v, road_v=v)
    for spec in TABLES:
        if spec.column != "stroke1":
            continue
        table = compute_table(spec, {c: r for c in Case}, MetricSettings(window=(0.0, 4.0)))
        for red in table.reductions().values():
            assert red == (0.0, 0.0)


def test_compute_table_needs_every_case() -> None:
    r = hand_result(5000)
    with pytest.raises(ParameterError, match="missing"):
        compute_table(TABLES[1], {Case.PASSIVE: r}, MetricSettings())


def test_stroke_offset_of_a_shifted_sine() -> None:
    offset, amp = 0.002, 0.005
    t = np.arange(int(4 * FS)) / FS
    r = hand_result(t.size, x_a=offset + amp * np.sin(2 * np.pi * 2.0 * t))
    off = stroke_offset(r, (2.0, 4.0))
    half = r.params.sava_seat.stroke / 2.0
    assert off.stroke[0] == pytest.approx(offset, rel=1e-3)  # 2 s = 4 periods: mean of the sine ~0
    assert off.stroke[1] == 0.0 and off.force == (0.0, 0.0)
    assert off.fraction[0] == pytest.approx(offset / half, rel=1e-3)
