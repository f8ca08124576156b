"""Registry of controllers by name: the CLI, the controller node and the experiments build them here.

The built-in factories import their module on first call, so the names (the CLI's choices and help) cost
no numpy/scipy.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from sava_ros.control.case import Case, parse_case
from sava_ros.errors import ControlError

if TYPE_CHECKING:
    from sava_ros.control.base import Controller
    from sava_ros.models.params import PlantParams

ControllerFactory = Callable[..., "Controller"]


def _lazy(module: str, cls: str) -> ControllerFactory:
    """A factory that imports ``sava_ros.control.MODULE`` when a controller is first built."""

    def factory(*args: Any, **kwargs: Any) -> Controller:
        built: Controller = getattr(importlib.import_module(f"sava_ros.control.{module}"), cls)(*args, **kwargs)
        return built

    factory.__qualname__ = factory.__name__ = cls
    return factory


CONTROLLERS: dict[str, ControllerFactory] = {
    "lyapunov": _lazy("lyapunov", "LyapunovBistate"),
    "passive": _lazy("base", "FixedValves"),
    "skyhook": _lazy("baselines", "OnOffSkyhook"),
    "groundhook": _lazy("baselines", "OnOffGroundhook"),
    "skyhook-continuous": _lazy("baselines", "ClippedSkyhook"),
}


def register(name: str, factory: ControllerFactory) -> None:
    CONTROLLERS[name] = factory


def make_controller(name: str, params: PlantParams, case: Case | str | int = Case.BOTH, **options: Any) -> Controller:
    """Build controller ``name`` for ``params`` and ``case``; unknown names list the valid ones."""
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        raise ControlError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}") from None
    case = parse_case(case)
    if case is Case.PASSIVE:
        from sava_ros.control.base import FixedValves

        return FixedValves(params, case)
    return factory(params, case, **options)
