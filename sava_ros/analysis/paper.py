"""What the paper's Tables 2-9 measure and the values it prints, copied exactly (percent reductions).

Each table compares cases 2-4 with case 1 (passive suspension / passive seat) by a peak and an RMS
reduction (§5.1, §5.2). Tables 2, 3, 6, 7 are time responses to the ride swell at 50 km/h; Tables 4, 5,
8, 9 are transfer functions from the white-noise road velocity.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from sava_ros.control.case import Case
from sava_ros.models.layout import ModelKind


class Road(StrEnum):
    """The two road inputs of §5 (registry specs of :func:`sava_ros.road.make_road`)."""

    SWELL = "swell"
    WHITE_NOISE = "white-noise"


class Kind(StrEnum):
    """How a table summarises a run: a time response or a transfer function from road velocity."""

    TIME = "time"
    TRANSFER = "transfer"


@dataclass(frozen=True)
class TableSpec:
    """One of the paper's reduction tables: which model, road and signal, and the paper's numbers."""

    number: int
    title: str
    model: ModelKind
    road: Road
    column: str
    """SimResult column of the output (a_a, stroke1, a_h, a_b)."""
    kind: Kind
    figure: int
    """The paper's figure of the same signal."""
    paper: dict[int, tuple[int, int]]
    """Case number (2-4) -> (peak reduction %, RMS reduction %) as printed."""


TABLES: tuple[TableSpec, ...] = (
    TableSpec(
        2,
        "Reduction of seat acceleration amplitude response (Fig. 5)",
        ModelKind.LUMPED,
        Road.SWELL,
        "a_a",
        Kind.TIME,
        5,
        {2: (23, 18), 3: (19, 20), 4: (38, 36)},
    ),
    TableSpec(
        3,
        "Reduction of seat vertical deflection for the ride swell (Fig. 6)",
        ModelKind.LUMPED,
        Road.SWELL,
        "stroke1",
        Kind.TIME,
        6,
        {2: (26, 22), 3: (20, 21), 4: (42, 41)},
    ),
    TableSpec(
        4,
        "Reduction of seat transmissibility (seat acceleration vs. road velocity, Fig. 8)",
        ModelKind.LUMPED,
        Road.WHITE_NOISE,
        "a_a",
        Kind.TRANSFER,
        8,
        {2: (31, 24), 3: (33, 33), 4: (45, 41)},
    ),
    TableSpec(
        5,
        "Reduction of seat vertical displacement transmissibility (Fig. 9)",
        ModelKind.LUMPED,
        Road.WHITE_NOISE,
        "stroke1",
        Kind.TRANSFER,
        9,
        {2: (27, 23), 3: (23, 27), 4: (39, 41)},
    ),
    TableSpec(
        6,
        "Reduction of upper-mass acceleration response to the swell (Fig. 12)",
        ModelKind.ISO,
        Road.SWELL,
        "a_h",
        Kind.TIME,
        12,
        {2: (20, 15), 3: (26, 23), 4: (40, 35)},
    ),
    TableSpec(
        7,
        "Reduction of lower-mass acceleration response to the swell (Fig. 13)",
        ModelKind.ISO,
        Road.SWELL,
        "a_b",
        Kind.TIME,
        13,
        {2: (17, 16), 3: (22, 22), 4: (36, 35)},
    ),
    TableSpec(
        8,
        "Reduction of upper-mass transmissibility (Fig. 14)",
        ModelKind.ISO,
        Road.WHITE_NOISE,
        "a_h",
        Kind.TRANSFER,
        14,
        {2: (17, 11), 3: (20, 18), 4: (32, 24)},
    ),
    TableSpec(
        9,
        "Reduction of lower-mass transmissibility (Fig. 15)",
        ModelKind.ISO,
        Road.WHITE_NOISE,
        "a_b",
        Kind.TRANSFER,
        15,
        {2: (17, 15), 3: (20, 16), 4: (33, 30)},
    ),
)

TABLES_BY_NUMBER: dict[int, TableSpec] = {t.number: t for t in TABLES}

#: Case labels as the paper prints them.
CASE_LABELS: dict[Case, str] = {
    Case.PASSIVE: "1. Passive suspension / Passive seat",
    Case.SEAT: "2. Passive suspension / SAVA seat",
    Case.SUSPENSION: "3. SAVA suspension / Passive seat",
    Case.BOTH: "4. SAVA suspension / SAVA seat",
}
