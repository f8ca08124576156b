"""Controllers: pure objects, state in, two valve areas out (see :class:`Controller`).

Build one by name with :func:`make_controller`; ``CONTROLLERS`` lists them all.
"""

from sava_ros.control.base import Case, Controller, FixedValves, LawController, parse_case
from sava_ros.control.registry import CONTROLLERS, make_controller

__all__ = ["CONTROLLERS", "Case", "Controller", "FixedValves", "LawController", "make_controller", "parse_case"]
