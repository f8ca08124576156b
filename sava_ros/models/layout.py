"""State layouts: the names and indices of every state, defined once.

The model kernels, the result object, the ``/sava/state`` message and every exported column use these
layouts, so a state is never addressed by a bare number anywhere else.

The vector is the paper's ``X`` (Eq. 5 for TEST 1; the TEST 2 equivalent) followed by the two actual
valve areas, which are states of their own only when the optional valve lag is on (otherwise they equal
the held command).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class ModelKind(StrEnum):
    """Which occupant model the plant uses."""

    LUMPED = "lumped"  # TEST 1: quarter car + seat + lumped occupant mass m_a, Eqs. (1)-(3)
    ISO = "iso"  # TEST 2: ISO two-mass seated human on a massless cushion node, Eqs. (13)-(15)


@dataclass(frozen=True)
class StateLayout:
    """Names and indices of one model's state vector.

    ``bodies`` maps a body name to ``(position index, velocity index or None)``; the seat node of the ISO
    model has no velocity state (its velocity follows from Eq. 15).
    """

    kind: ModelKind
    names: tuple[str, ...]
    bodies: tuple[tuple[str, int, int | None], ...]
    n_paper: int  # length of the paper's X (controller input)

    def index(self, name: str) -> int:
        return self.names.index(name)

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def dp1(self) -> int:
        return self.names.index("dP1")

    @property
    def dp2(self) -> int:
        return self.names.index("dP2")

    @property
    def av1(self) -> int:
        return self.names.index("Av1")

    @property
    def av2(self) -> int:
        return self.names.index("Av2")

    @property
    def body_names(self) -> tuple[str, ...]:
        return tuple(b[0] for b in self.bodies)


#: Units of every state name (SI).
STATE_UNITS: dict[str, str] = {
    **{f"x_{b}": "m" for b in "hbasu"},
    **{f"v_{b}": "m/s" for b in "hbasu"},
    "dP1": "Pa",
    "dP2": "Pa",
    "Av1": "m^2",
    "Av2": "m^2",
}

LUMPED = StateLayout(
    kind=ModelKind.LUMPED,
    names=("x_a", "x_s", "x_u", "v_a", "v_s", "v_u", "dP1", "dP2", "Av1", "Av2"),
    bodies=(("seat", 0, 3), ("sprung", 1, 4), ("unsprung", 2, 5)),
    n_paper=8,
)

ISO = StateLayout(
    kind=ModelKind.ISO,
    names=("x_h", "x_b", "x_a", "x_s", "x_u", "v_h", "v_b", "v_s", "v_u", "dP1", "dP2", "Av1", "Av2"),
    bodies=(
        ("human_upper", 0, 5),
        ("human_lower", 1, 6),
        ("seat", 2, None),
        ("sprung", 3, 7),
        ("unsprung", 4, 8),
    ),
    n_paper=11,
)

LAYOUTS: dict[ModelKind, StateLayout] = {ModelKind.LUMPED: LUMPED, ModelKind.ISO: ISO}

#: Actuator names, index 0 = seat SAVA (paper's i = 1), index 1 = suspension SAVA (i = 2).
ACTUATORS: tuple[str, str] = ("sava_seat", "sava_suspension")
VALVES: tuple[str, str] = ("valve_seat", "valve_suspension")


def layout_for(kind: ModelKind | str) -> StateLayout:
    return LAYOUTS[ModelKind(kind)]
