"""The ride swell: exact closed-form values of the (1 - cos) bump."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sava_ros.errors import ParameterError
from sava_ros.road import PAPER_SPEED, RideSwell, make_road

#: Closed-form values computed two ways differ only by float rounding of the phase (a few ulp of 2 pi).
EXACT_REL = 1e-12
#: Central difference with h = 1e-6 s: truncation ~ h^2 |x'''| / 6 ~ 1e-10 m/s, rounding ~ eps * h / 1e-6.
DERIVATIVE_ATOL = 1e-7
H = 1e-6


def test_defaults_are_the_documented_ones() -> None:
    swell = RideSwell()
    assert (swell.height, swell.length, swell.delay, swell.speed) == (0.04, 5.0, 0.2, PAPER_SPEED)
    assert swell.duration == pytest.approx(5.0 / (50 / 3.6), rel=EXACT_REL)


def test_peak_height_at_bump_centre() -> None:
    swell = RideSwell()
    t_centre = swell.delay + 0.5 * swell.length / swell.speed
    assert float(swell.displacement(t_centre)) == pytest.approx(swell.height, rel=EXACT_REL)
    assert float(swell.velocity(t_centre)) == pytest.approx(0.0, abs=1e-12)
    t = np.linspace(0.0, 1.0, 10_001)
    assert np.max(swell.displacement(t)) <= swell.height


def test_peak_velocity_at_quarter_points() -> None:
    swell = RideSwell(height=0.05, length=4.0, delay=0.1, speed=10.0)
    v_peak = 0.5 * 0.05 * 2.0 * math.pi * 10.0 / 4.0
    t_quarter = 0.1 + 0.25 * 4.0 / 10.0
    assert float(swell.velocity(t_quarter)) == pytest.approx(v_peak, rel=EXACT_REL)
    assert float(swell.velocity(t_quarter + 0.5 * 4.0 / 10.0)) == pytest.approx(-v_peak, rel=EXACT_REL)
    assert float(swell.displacement(t_quarter)) == pytest.approx(0.025, rel=EXACT_REL)


def test_flat_before_and_after() -> None:
    swell = RideSwell()
    before = np.linspace(-1.0, swell.delay, 200)
    after = np.linspace(swell.end_time, swell.end_time + 5.0, 200)
    for t in (before, after):
        assert np.all(swell.displacement(t) == 0.0)
        assert np.all(np.abs(swell.velocity(t)) < 1e-15)
    assert swell.sample(-0.5) == (0.0, 0.0)
    assert swell.sample(swell.end_time + 1.0) == (0.0, 0.0)


def test_velocity_is_derivative_of_displacement() -> None:
    swell = RideSwell()
    t = np.linspace(swell.delay + 1e-4, swell.end_time - 1e-4, 997)
    numeric = (swell.displacement(t + H) - swell.displacement(t - H)) / (2 * H)
    np.testing.assert_allclose(swell.velocity(t), numeric, rtol=0, atol=DERIVATIVE_ATOL)


def test_sample_equals_arrays() -> None:
    swell = RideSwell()
    for t in np.linspace(-0.1, 1.0, 113):
        x, v = swell.sample(float(t))
        assert x == pytest.approx(float(swell.displacement(t)), rel=EXACT_REL, abs=1e-15)
        assert v == pytest.approx(float(swell.velocity(t)), rel=EXACT_REL, abs=1e-15)


def test_speed_sets_the_crossing_time() -> None:
    slow = make_road("swell", speed_kmh=25.0, duration=2.0)
    assert isinstance(slow, RideSwell)
    assert slow.duration == pytest.approx(5.0 / (25.0 / 3.6), rel=EXACT_REL)


@pytest.mark.parametrize(
    ("field", "value"), [("height", -0.01), ("length", 0.0), ("delay", -1.0), ("speed", float("nan"))]
)
def test_bad_field_names_the_field(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=field) as info:
        RideSwell(**{field: value})
    assert info.value.field == field
