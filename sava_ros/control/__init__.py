"""Controllers: pure objects, state in, two valve areas out (see :class:`Controller`).

Build one by name with :func:`make_controller`; ``CONTROLLERS`` lists them all. The names below are
imported on first use (PEP 562), so ``sava_ros.control.case`` and the registry's names cost no numpy/scipy
(``sava --help`` lists them).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sava_ros.control.base import Controller, FixedValves, LawController
    from sava_ros.control.case import Case, parse_case
    from sava_ros.control.registry import CONTROLLERS, make_controller

__all__ = ["CONTROLLERS", "Case", "Controller", "FixedValves", "LawController", "make_controller", "parse_case"]

_HOME = {
    "Case": "case",
    "parse_case": "case",
    "Controller": "base",
    "FixedValves": "base",
    "LawController": "base",
    "CONTROLLERS": "registry",
    "make_controller": "registry",
}


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
