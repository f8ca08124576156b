"""Command-line options checked against the field they set: one range, the field's metadata (for time
spans and rates the project's bounds in ``sava_ros.timebase``), refused by argparse before anything
starts, in the same words a parameter file or ``-p`` gets."""

from __future__ import annotations

import argparse
import dataclasses
import importlib
from functools import cached_property
from typing import Any

from sava_ros.errors import ParameterError
from sava_ros.files import quote


class FieldType:
    """An argparse ``type=`` that parses a number for the field ``name`` of the dataclass ``cls`` and
    checks it against that field's range (an int field takes an integer).

    ``cls`` is named ``"module:Class"`` and imported on first use (a value to parse, or ``bounds``), so
    building a parser (``sava --help``) imports none of the parameter modules and what they pull in."""

    def __init__(self, cls: str, name: str) -> None:
        self._cls = cls
        self.__name__ = name

    @cached_property
    def field(self) -> dataclasses.Field[Any]:
        module, _, attr = self._cls.partition(":")
        cls = getattr(importlib.import_module(module), attr)
        return {f.name: f for f in dataclasses.fields(cls)}[self.__name__]

    @property
    def integer(self) -> bool:
        default = self.field.default
        return isinstance(default, int) and not isinstance(default, bool)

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
                f"expects {kind}{'' if unit == '-' else f' [{unit}]'}, got {quote(text)}"
            ) from None
        from sava_ros.models.params import check_range

        try:
            check_range(self.__name__, float(value), self.field.metadata)
        except ParameterError as err:
            raise argparse.ArgumentTypeError(str(err).removeprefix(f"{self.__name__}: ")) from None
        return value


def field_type(cls: str, name: str) -> FieldType:
    """The ``type=`` of an option that sets the field ``name`` of ``cls`` (``"module:Class"``)."""
    return FieldType(cls, name)
