"""Measured profiles from CSV: a good file round-trips, each bad row names its line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sava_ros.errors import RoadError
from sava_ros.road import CsvRoad, make_road, read_profile_csv

#: Piecewise-linear interpolation of exactly representable knots: only float rounding separates values.
EXACT_REL = 1e-12

GOOD = """# measured on the test track
distance_m,height_m
0.0, 0.010
1.0, 0.020   # a comment after a row

2.0, 0.000
4.0, -0.010
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "profile.csv"
    path.write_text(text, encoding="utf-8")
    return path


def test_read_good_file(tmp_path: Path) -> None:
    dist, height = read_profile_csv(_write(tmp_path, GOOD))
    np.testing.assert_array_equal(dist, [0.0, 1.0, 2.0, 4.0])
    np.testing.assert_array_equal(height, [0.01, 0.02, 0.0, -0.01])


def test_header_is_optional(tmp_path: Path) -> None:
    dist, _ = read_profile_csv(_write(tmp_path, "0,0\n1,0.5\n"))
    np.testing.assert_array_equal(dist, [0.0, 1.0])


def test_resampled_to_time_at_speed(tmp_path: Path) -> None:
    road = CsvRoad(path=str(_write(tmp_path, GOOD)), speed=2.0)
    # Knots at t = distance / speed, heights relative to the first point.
    t_knots = np.array([0.0, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(road.displacement(t_knots), [0.0, 0.01, -0.01, -0.02], rtol=EXACT_REL, atol=1e-15)
    assert float(road.displacement(0.25)) == pytest.approx(0.005, rel=EXACT_REL)
    # Velocity = slope * speed, constant on each segment.
    np.testing.assert_allclose(
        road.velocity([0.1, 0.4, 0.6, 0.9, 1.5]), [0.02, 0.02, -0.04, -0.04, -0.01], rtol=EXACT_REL
    )
    assert road.end_time == 2.0
    assert road.sample(1.5) == pytest.approx((-0.015, -0.01), rel=EXACT_REL)
    assert road.name.startswith("csv:")


def test_flat_outside_the_record(tmp_path: Path) -> None:
    road = CsvRoad(path=str(_write(tmp_path, GOOD)), speed=2.0)
    assert road.sample(-1.0) == (0.0, 0.0)
    assert road.sample(5.0) == pytest.approx((-0.02, 0.0), rel=EXACT_REL)
    absolute = CsvRoad(path=str(_write(tmp_path, GOOD)), speed=2.0, relative=False)
    assert absolute.sample(-1.0) == pytest.approx((0.01, 0.0), rel=EXACT_REL)


def test_make_road_csv_spec(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD)
    road = make_road(f"csv:{path}", speed_kmh=36.0, duration=1.0)
    assert isinstance(road, CsvRoad)
    assert road.speed == pytest.approx(10.0, rel=EXACT_REL)


@pytest.mark.parametrize(
    ("body", "line", "what"),
    [
        ("distance,height\n0,0\n1,abc\n", 3, "not a number"),
        ("0,0\n1,0,5\n", 2, "3 columns"),
        ("# c\n0,0\n\n1\n", 4, "1 columns"),
        ("0,0\n1,0.1\n1,0.2\n", 3, "does not increase"),
        ("0,0\n2,0.1\n1,0.2\n", 3, "does not increase"),
        ("0,0\n1,nan\n", 2, "NaN"),
        ("0,0\ninf,0\n", 2, "NaN or infinite"),
        ("0,0\nx,y\n", 2, "not a number"),
    ],
)
def test_bad_row_names_its_line(tmp_path: Path, body: str, line: int, what: str) -> None:
    path = _write(tmp_path, body)
    with pytest.raises(RoadError) as info:
        CsvRoad(path=str(path))
    message = str(info.value)
    assert f"{path}:{line}:" in message
    assert what in message
    assert "fix or delete the row" in message


def test_too_few_rows_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(RoadError, match="at least two points"):
        read_profile_csv(_write(tmp_path, "distance,height\n0,0\n"))
    with pytest.raises(RoadError, match="cannot read") as info:
        read_profile_csv(tmp_path / "missing.csv")
    assert isinstance(info.value.__cause__, OSError)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("body", "points"),
    [
        ("0,0\n5e-324,1\n", "0.0 m and 5e-324 m"),  # distinct distances, one instant of float time
        ("0,0\n1,1e308\n2,-1e308\n", "0.0 m and 1.0 m"),  # a slope that overflows to an infinite velocity
    ],
)
def test_profile_without_a_finite_velocity_is_refused(tmp_path: Path, body: str, points: str) -> None:
    with pytest.raises(RoadError, match="no finite road velocity") as info:
        CsvRoad(path=str(_write(tmp_path, body)))
    assert points in str(info.value)
