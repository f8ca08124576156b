"""Registry of controllers by name: the CLI, the controller node and the experiments build them here."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sava_ros.control.base import Case, Controller, FixedValves, parse_case
from sava_ros.control.baselines import ClippedSkyhook, OnOffGroundhook, OnOffSkyhook
from sava_ros.control.lyapunov import LyapunovBistate
from sava_ros.errors import ControlError
from sava_ros.models.params import PlantParams

ControllerFactory = Callable[..., Controller]

CONTROLLERS: dict[str, ControllerFactory] = {
    "lyapunov": LyapunovBistate,
    "passive": FixedValves,
    "skyhook": OnOffSkyhook,
    "groundhook": OnOffGroundhook,
    "skyhook-continuous": ClippedSkyhook,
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
        return FixedValves(params, case)
    return factory(params, case, **options)
