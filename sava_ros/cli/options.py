"""Command-line options checked against the field they set: one range, the field's metadata (for time
spans and rates the project's bounds in ``sava_ros.timebase``), refused by argparse before anything
starts, in the same words a parameter file or ``-p`` gets."""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable

from sava_ros.errors import ParameterError
from sava_ros.files import shorten
from sava_ros.models.params import check_range


def field_type(cls: type, name: str) -> Callable[[str], float]:
    """An argparse ``type=`` that parses a number for the field ``name`` of the dataclass ``cls`` and
    checks it against that field's range (an int field takes an integer)."""
    f = {x.name: x for x in dataclasses.fields(cls)}[name]
    integer = isinstance(f.default, int) and not isinstance(f.default, bool)
    unit = f.metadata.get("unit", "-")

    def parse(text: str) -> float:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise argparse.ArgumentTypeError(
                f"expects {kind}{'' if unit == '-' else f' [{unit}]'}, got {shorten(text)}"
            ) from None
        try:
            check_range(name, float(value), f.metadata)
        except ParameterError as err:
            raise argparse.ArgumentTypeError(str(err).removeprefix(f"{name}: ")) from None
        return value

    parse.__name__ = name
    return parse
