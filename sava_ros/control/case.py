"""The paper's four cases, apart from the controllers so that naming one (the CLI's choices) costs no numpy."""

from __future__ import annotations

from enum import StrEnum

from sava_ros.errors import ControlError


class Case(StrEnum):
    """The paper's four configurations (§5.1): which SAVA is controlled; the other is held passive."""

    PASSIVE = "passive"  # 1: passive suspension / passive seat
    SEAT = "seat"  # 2: passive suspension / SAVA seat
    SUSPENSION = "suspension"  # 3: SAVA suspension / passive seat
    BOTH = "both"  # 4: SAVA suspension / SAVA seat

    @property
    def number(self) -> int:
        return {Case.PASSIVE: 1, Case.SEAT: 2, Case.SUSPENSION: 3, Case.BOTH: 4}[self]

    @property
    def controlled(self) -> tuple[bool, bool]:
        """(seat valve controlled, suspension valve controlled)."""
        return (self in (Case.SEAT, Case.BOTH), self in (Case.SUSPENSION, Case.BOTH))


def parse_case(value: Case | str | int) -> Case:
    if isinstance(value, Case):
        return value
    by_number = {c.number: c for c in Case}
    try:
        return by_number[int(value)] if str(value).isdigit() else Case(str(value))
    except (KeyError, ValueError) as err:
        raise ControlError(
            f"unknown case {value!r}; use one of passive, seat, suspension, both (or 1-4 as in the paper)"
        ) from err
