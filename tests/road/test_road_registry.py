"""Every registered road: finite, flat outside its record, displacement consistent with velocity."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import integrate

from sava_ros.errors import ParameterError, RoadError
from sava_ros.road import ROADS, RoadProfile, make_road, road_specs

DURATION = 4.0
RANDOM = [name for name in ROADS if name == "white-noise" or name.startswith("iso8608-")]
#: Displacement change vs the integral of velocity on a 20 kHz grid (10x the profiles' 2 kHz grid):
#: the trapezoid error of a piecewise-linear integrand off its knots, relative to the road's scale.
CONSISTENCY_REL = 1e-3
#: sample() and the array methods compute the same interpolation by different float paths.
SAMPLE_REL = 1e-9


@pytest.fixture
def csv_path(tmp_path: Path) -> Path:
    s = np.linspace(0.0, 40.0, 81)
    path = tmp_path / "road.csv"
    rows = "\n".join(f"{a:.3f},{0.02 * np.sin(a):.6f}" for a in s)
    path.write_text("distance_m,height_m\n" + rows + "\n", encoding="utf-8")
    return path


def _make(name: str, csv_path: Path, **kwargs: object) -> RoadProfile:
    spec = f"csv:{csv_path}" if name == "csv" else name
    return make_road(spec, duration=DURATION, **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", list(ROADS))
def test_every_road_is_finite_flat_and_consistent(name: str, csv_path: Path) -> None:
    road = _make(name, csv_path, seed=3)
    assert isinstance(road, RoadProfile)
    assert road.name.startswith(name)
    t = np.linspace(-1.0, DURATION + 2.0, 140_001)
    x, v = road.displacement(t), road.velocity(t)
    assert x.shape == v.shape == t.shape
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(v))
    assert np.ptp(x) > 0.0
    # Flat before t = 0 and after the record: velocity 0, displacement constant.
    for outside in (t < 0.0, t > DURATION + 1.0):
        assert np.all(v[outside] == 0.0)
        assert np.ptp(x[outside]) == 0.0
    # Displacement change equals the integral of velocity.
    change = x - x[0]
    integral = integrate.cumulative_trapezoid(v, t, initial=0.0)
    np.testing.assert_allclose(change, integral, rtol=0, atol=CONSISTENCY_REL * np.max(np.abs(x)) + 1e-9)


@pytest.mark.parametrize("name", list(ROADS))
def test_scalar_in_and_sample(name: str, csv_path: Path) -> None:
    road = _make(name, csv_path)
    assert road.displacement(1.0).shape == ()
    for t in (-0.5, 0.0, 0.3, 1.2345, DURATION - 0.01, DURATION + 5.0):
        x, v = road.sample(t)
        assert isinstance(x, float) and isinstance(v, float)
        assert x == pytest.approx(float(road.displacement(t)), rel=SAMPLE_REL, abs=1e-15)
        assert v == pytest.approx(float(road.velocity(t)), rel=SAMPLE_REL, abs=1e-15)


@pytest.mark.parametrize("name", RANDOM)
def test_random_roads_are_deterministic(name: str) -> None:
    t = np.linspace(0.0, DURATION, 8001)
    a, b, c = (make_road(name, duration=DURATION, seed=s) for s in (1, 1, 2))
    assert np.array_equal(a.displacement(t), b.displacement(t))
    assert np.array_equal(a.velocity(t), b.velocity(t))
    assert not np.array_equal(a.velocity(t), c.velocity(t))


def test_unknown_spec_lists_every_valid_one() -> None:
    for bad in ("bump", "iso8608-Z", "csv:", "xml:road.xml", "csv"):
        with pytest.raises(RoadError) as info:
            make_road(bad, duration=1.0)
        for spec in road_specs():
            assert spec in str(info.value)
    assert "csv:PATH" in road_specs()


def test_overrides_reach_the_dataclass() -> None:
    swell = make_road("swell", duration=1.0, height=0.05, length=3.0)
    assert float(swell.displacement(0.2 + 1.5 / (50 / 3.6))) == pytest.approx(0.05, rel=1e-12)
    with pytest.raises(RoadError, match="unknown option"):
        make_road("white-noise", duration=1.0, heigth=0.05)
    with pytest.raises(ParameterError) as info:
        make_road("white-noise", duration=1.0, f_low=-1.0)
    assert info.value.field == "f_low"


@pytest.mark.parametrize("bad", [0.0, -10.0, float("nan"), float("inf")])
def test_bad_speed_or_duration(bad: float) -> None:
    with pytest.raises(RoadError, match="speed_kmh"):
        make_road("swell", speed_kmh=bad, duration=1.0)
    with pytest.raises(RoadError, match="duration"):
        make_road("swell", duration=bad)


def test_speed_above_the_limit() -> None:
    with pytest.raises(RoadError, match="speed_kmh"):
        make_road("iso8608-C", speed_kmh=1000.0, duration=1.0)


@pytest.mark.parametrize("spec", ["swell", "white-noise", "iso8608-C", "iso8608-F"])
def test_scalar_sample_is_bit_identical_to_the_vectorised_profile(spec: str) -> None:
    """The road node samples one period at a time, the offline simulator all at once: same bits."""
    road = make_road(spec, duration=3.0, seed=2)
    t = np.arange(3500) * (1.0 / 1000.0)  # the simulators' control instants, past the record's end too
    xs, vs = road.displacement(t), road.velocity(t)
    for k in range(0, len(t), 7):
        assert road.sample(float(t[k])) == (xs[k], vs[k]), t[k]
