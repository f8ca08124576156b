"""A measured road profile from a CSV file, driven over at constant speed.

File format: two comma-separated columns, distance [m] and height [m], one point a line. Blank lines
and everything after ``#`` are ignored; the first data line may be a header (it is skipped when neither
cell is a number). Distances must be finite and strictly increasing, heights finite.

Time is t = (distance - distance_0) / speed. Between points the displacement is piecewise linear, so
the velocity is piecewise constant: the segment's slope times the speed (exactly the derivative of the
displacement, taken from the right at a point). Heights are measured from the first point when
``relative`` is set, because the plant starts at its static equilibrium for x_d = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from sava_ros.errors import RoadError
from sava_ros.files import CSV_LIMIT, quote, read_text
from sava_ros.progress import Bar, progress_bar
from sava_ros.road.base import PAPER_SPEED, FloatArray, GriddedRoad, as_times, check_positive

_FIX = "expected two numbers 'distance_m,height_m' with distance strictly increasing; fix or delete the row"


def read_profile_csv(path: str | Path) -> tuple[FloatArray, FloatArray]:
    """Read ``(distance [m], height [m])`` from ``path``; a bad row is a :class:`RoadError` with its line."""
    p = Path(path)
    text = read_text(p, what="road profile", limit=CSV_LIMIT, error=RoadError)
    dist: list[float] = []
    height: list[float] = []
    # read_text has turned \r\n and \r into \n; splitlines() would also split at \f, \v, \x1c...
    # and so number the lines differently from an editor
    lines = text.split("\n")
    # ~1 s per million rows: a bar on a terminal, from half a second on (a short profile shows none)
    bar = progress_bar(len(lines), desc=f"reading {p.name}", unit="row", delay=0.5)
    try:
        _parse_rows(p, lines, dist, height, bar)
    finally:
        bar.close()
    if len(dist) < 2:
        raise RoadError(f"{p}: {len(dist)} data rows; a profile needs at least two points")
    return np.asarray(dist, dtype=np.float64), np.asarray(height, dtype=np.float64)


#: Rows between two updates of the reading bar (an update per row would cost more than the parse).
_BAR_STEP = 20_000


def _parse_rows(p: Path, lines: list[str], dist: list[float], height: list[float], bar: Bar) -> None:
    """Append each data row of ``lines`` to ``dist`` / ``height``; a bad row is a :class:`RoadError`."""
    seen_data_line = False
    for lineno, raw in enumerate(lines, start=1):
        if lineno % _BAR_STEP == 0:
            bar.update(_BAR_STEP)
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        cells = [c.strip() for c in line.split(",")]
        first_line = not seen_data_line
        seen_data_line = True
        if len(cells) != 2:
            raise RoadError(f"{p}:{lineno}: {len(cells)} columns in {quote(raw.strip())}; {_FIX}")
        try:
            s, z = float(cells[0]), float(cells[1])
        except ValueError as err:
            if first_line and not any(_is_number(c) for c in cells):
                continue  # a header row such as "distance_m,height_m"
            raise RoadError(f"{p}:{lineno}: not a number in {quote(raw.strip())}; {_FIX}") from err
        if not (math.isfinite(s) and math.isfinite(z)):
            raise RoadError(f"{p}:{lineno}: NaN or infinite value in {quote(raw.strip())}; {_FIX}")
        if dist and s <= dist[-1]:
            raise RoadError(f"{p}:{lineno}: distance {s} m does not increase (previous point {dist[-1]} m); {_FIX}")
        dist.append(s)
        height.append(z)


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class CsvRoad(GriddedRoad):
    """Road read from a CSV profile (distance [m], height [m]) and resampled to time at ``speed``."""

    path: str = ""
    """Path of the CSV file (see the module docstring for the format)."""
    speed: float = PAPER_SPEED
    """Vehicle speed [m/s]; the paper's 50 km/h."""
    relative: bool = True
    """Measure heights from the first point [m], so the run starts at x_d = 0."""

    _t: FloatArray = field(init=False, repr=False, compare=False)
    _x: FloatArray = field(init=False, repr=False, compare=False)
    _v: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_positive("speed", self.speed)
        dist, height = read_profile_csv(self.path)
        t = (dist - dist[0]) / self.speed
        x = height - height[0] if self.relative else height
        # Segment k (t_k <= t < t_k+1) has the constant velocity slope_k * speed; 0 after the last point.
        dt = np.diff(t)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            v = np.append(np.diff(x) / dt, 0.0)
        bad = np.flatnonzero(~(dt > 0) | ~np.isfinite(v[:-1]))
        if bad.size:  # distinct distances can still meet in float time, or give an overflowing slope
            k = int(bad[0])
            raise RoadError(
                f"{self.path}: the points at {float(dist[k])!r} m and {float(dist[k + 1])!r} m give no finite "
                f"road velocity at {self.speed:g} m/s (too close together or too steep); check the units "
                "(metres) or resample the profile"
            )
        object.__setattr__(self, "_t", t)
        object.__setattr__(self, "_x", x)
        object.__setattr__(self, "_v", v)

    @property
    def name(self) -> str:
        return f"csv:{self.path}"

    def velocity(self, t: ArrayLike) -> FloatArray:
        tt = as_times(t)
        k = np.searchsorted(self._t, tt, side="right") - 1
        inside = (k >= 0) & (k < self._t.size - 1)
        return np.where(inside, self._v[np.clip(k, 0, self._t.size - 1)], 0.0)

    def sample(self, t: float) -> tuple[float, float]:
        return float(self.displacement(float(t))), float(self.velocity(float(t)))
