"""Command-line options checked against the field they set: one range, the field's metadata (for time
spans and rates the project's bounds in ``sava_ros.timebase``), refused by argparse before anything
starts, in the same words a parameter file or ``-p`` gets."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from sava_ros.errors import ParameterError
from sava_ros.files import shorten
from sava_ros.models.params import check_range


class FieldType:
    """An argparse ``type=`` that parses a number for the field ``name`` of the dataclass ``cls`` and
    checks it against that field's range (an int field takes an integer)."""

    def __init__(self, cls: type, name: str) -> None:
        self.field: dataclasses.Field[Any] = {f.name: f for f in dataclasses.fields(cls)}[name]
        self.integer = isinstance(self.field.default, int) and not isinstance(self.field.default, bool)
        self.__name__ = name

    @property
    def bounds(self) -> tuple[float | None, float | None]:
        """The inclusive (min, max) of the field, None where unbounded."""
        return self.field.metadata.get("min"), self.field.metadata.get("max")

    def __call__(self, text: str) -> float:
        unit = self.field.metadata.get("unit", "-")
        try:
            value = int(text) if self.integer else float(text)
        except ValueError:
            kind = "an integer" if self.integer else "a number"
            raise argparse.ArgumentTypeError(
                f"expects {kind}{'' if unit == '-' else f' [{unit}]'}, got {shorten(text)}"
            ) from None
        try:
            check_range(self.__name__, float(value), self.field.metadata)
        except ParameterError as err:
            raise argparse.ArgumentTypeError(str(err).removeprefix(f"{self.__name__}: ")) from None
        return value


def field_type(cls: type, name: str) -> FieldType:
    """The ``type=`` of an option that sets the field ``name`` of ``cls``."""
    return FieldType(cls, name)
