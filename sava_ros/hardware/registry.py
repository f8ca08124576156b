"""Which backend a driver talks to: one string (``"sim"``, ``"serial"`` or ``"package.module:ClassName"``).

Above the backends (it imports them); the types they share are in :mod:`sava_ros.hardware.base`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from sava_ros.hardware.base import ValveBackend
from sava_ros.hardware.errors import HardwareError
from sava_ros.hardware.serial_backend import SerialBackend
from sava_ros.hardware.sim_backend import SimBackend

#: Built-in backends; anything else is ``"package.module:ClassName"``.
BACKENDS: dict[str, Callable[..., ValveBackend]] = {"sim": SimBackend, "serial": SerialBackend}


def _user_class(spec: str) -> Callable[..., Any]:
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise HardwareError(f"unknown backend {spec!r}; use one of {', '.join(BACKENDS)} or 'package.module:ClassName'")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise HardwareError(
            f"backend {spec!r}: cannot import module {module_name!r} ({err}); is it installed in this environment?"
        ) from err
    try:
        cls: Callable[..., Any] = getattr(module, attr)
    except AttributeError as err:
        raise HardwareError(f"backend {spec!r}: module {module_name!r} has no attribute {attr!r}") from err
    return cls


def make_backend(spec: str, **options: Any) -> ValveBackend:
    """Build (not open) the backend ``spec`` with keyword ``options`` for its constructor.

    Raises :class:`HardwareError` for an unknown spec, a class that cannot be imported, bad options, or
    an object that does not implement :class:`ValveBackend`.
    """
    factory = BACKENDS.get(spec) or _user_class(spec)
    try:
        backend = factory(**options)
    except TypeError as err:
        raise HardwareError(f"backend {spec!r} does not take these options ({err}); check the option names") from err
    missing = [
        m
        for m in ("open", "close", "write_areas", "read_sample", "faults", "diagnostics", "__enter__", "__exit__")
        if not callable(getattr(backend, m, None))
    ]
    if missing:
        raise HardwareError(f"backend {spec!r} is not a ValveBackend: it lacks {', '.join(missing)}")
    return backend
