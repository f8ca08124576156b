"""ROS parameters generated from the core's frozen dataclasses: declared once, read once, errors that name
the dotted parameter and say how to fix it.

A node declares its parameters from the dataclass (:func:`declare_dataclass_parameters`) and reads them
back into an instance (:func:`read_dataclass_parameters`), so every option, its default, unit and range
is defined once, in the core (``models/params.py``, ``runconfig.py``).
"""

from __future__ import annotations

import dataclasses
import enum
import types
import typing
from collections.abc import Iterator, Mapping
from typing import Any, Literal

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from sava_ros.errors import ParameterError, SavaError
from sava_ros.files import quote
from sava_ros.models.params import range_text


def error_line(err: SavaError) -> str:
    """The one line a node logs for a SavaError; for a bad parameter it says how to fix it."""
    if isinstance(err, ParameterError):
        return (
            f"bad parameter {err}; fix it with '--ros-args -p {err.field}:=VALUE' or a --params-file, "
            "then restart the node"
        )
    return f"error: {err}"


_SCALARS: dict[type, Parameter.Type] = {
    bool: Parameter.Type.BOOL,
    int: Parameter.Type.INTEGER,
    float: Parameter.Type.DOUBLE,
    str: Parameter.Type.STRING,
}
_ARRAYS: dict[type, Parameter.Type] = {
    bool: Parameter.Type.BOOL_ARRAY,
    int: Parameter.Type.INTEGER_ARRAY,
    float: Parameter.Type.DOUBLE_ARRAY,
    str: Parameter.Type.STRING_ARRAY,
}
_TYPE_WORDS: dict[Parameter.Type, str] = {
    Parameter.Type.BOOL: "boolean (true/false)",
    Parameter.Type.INTEGER: "integer",
    Parameter.Type.DOUBLE: "floating-point",
    Parameter.Type.STRING: "string",
    Parameter.Type.BOOL_ARRAY: "boolean list",
    Parameter.Type.INTEGER_ARRAY: "integer list",
    Parameter.Type.DOUBLE_ARRAY: "floating-point list ([1.0, 2.0])",
    Parameter.Type.STRING_ARRAY: "string list",
}
_INT64 = (-(2**63), 2**63 - 1)


@dataclasses.dataclass(frozen=True)
class _Leaf:
    """One ROS parameter generated from a dataclass field: its dotted name, ROS type and converter."""

    name: str
    field: dataclasses.Field[Any]
    ros_type: Parameter.Type
    py_type: Any  # the annotation (float, an Enum class, tuple[float, ...], a Literal[...])
    item: type | None  # element type of a tuple field

    def to_ros(self, value: Any) -> Any:
        if isinstance(value, enum.Enum):
            return str(value.value)
        if self.item is not None:
            return [self.item(v) for v in value]
        if self.ros_type is Parameter.Type.DOUBLE:
            return float(value)
        return value

    def from_ros(self, value: Any) -> Any:
        if isinstance(self.py_type, type) and issubclass(self.py_type, enum.Enum):
            try:
                return self.py_type(value)
            except ValueError as err:
                raise ParameterError(self.name, f"{value!r} is not one of {self.choices()}") from err
        if typing.get_origin(self.py_type) is Literal and value not in self.choices():
            raise ParameterError(self.name, f"{value!r} is not one of {self.choices()}")
        if self.item is not None:
            return tuple(self.item(v) for v in value)
        return value

    def choices(self) -> list[str]:
        if isinstance(self.py_type, type) and issubclass(self.py_type, enum.Enum):
            return [str(m.value) for m in self.py_type]
        if typing.get_origin(self.py_type) is Literal:
            return [str(a) for a in typing.get_args(self.py_type)]
        return []


def _classify(name: str, hint: Any) -> tuple[Parameter.Type, type | None]:
    """ROS type (and tuple element type) of one field annotation; TypeError for what ROS cannot hold."""
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return Parameter.Type.STRING, None
    if typing.get_origin(hint) is Literal:
        args = typing.get_args(hint)
        if all(isinstance(a, str) for a in args):
            return Parameter.Type.STRING, None
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        items = {a for a in args if a is not Ellipsis}
        if len(items) == 1 and (item := items.pop()) in _ARRAYS:
            return _ARRAYS[item], item
    if hint in _SCALARS:
        return _SCALARS[hint], None
    raise TypeError(f"parameter {name}: a field of type {hint!r} cannot be a ROS parameter")


def _is_dataclass_type(hint: Any) -> bool:
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def _leaves(cls: type, prefix: str) -> Iterator[tuple[_Leaf | None, str, dataclasses.Field[Any], Any]]:
    """Walk the fields of ``cls`` in order: (leaf or None for a nested dataclass, name, field, hint)."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        name = f"{prefix}{f.name}"
        hint = hints[f.name]
        if typing.get_origin(hint) in (typing.Union, types.UnionType):
            raise TypeError(f"parameter {name}: optional/union fields cannot be ROS parameters")
        if _is_dataclass_type(hint):
            yield None, name, f, hint
        else:
            ros_type, item = _classify(name, hint)
            yield _Leaf(name, f, ros_type, hint, item), name, f, hint


def _field_default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _descriptor(leaf: _Leaf, read_only: bool) -> ParameterDescriptor:
    meta: Mapping[str, Any] = leaf.field.metadata
    text = str(meta.get("doc") or meta.get("description") or "")
    unit = meta.get("unit")
    if unit:
        text = f"{text} [{unit}]" if text else f"[{unit}]"
    constraints = []
    if unit:
        constraints.append(f"unit: {unit}")
    if choices := leaf.choices():
        constraints.append("one of: " + ", ".join(choices))
    lo, hi = meta.get("min"), meta.get("max")
    desc = ParameterDescriptor(
        name=leaf.name,
        type=leaf.ros_type.value,
        description=text,
        read_only=bool(meta.get("read_only", read_only)),
    )
    if lo is not None or hi is not None:
        constraints.append(f"range: {range_text(meta)}")
        if leaf.ros_type is Parameter.Type.DOUBLE:
            desc.floating_point_range = [
                FloatingPointRange(
                    from_value=float(lo) if lo is not None else -float("inf"),
                    to_value=float(hi) if hi is not None else float("inf"),
                    step=0.0,
                )
            ]
        elif leaf.ros_type is Parameter.Type.INTEGER:
            desc.integer_range = [
                IntegerRange(
                    from_value=int(lo) if lo is not None else _INT64[0],
                    to_value=int(hi) if hi is not None else _INT64[1],
                    step=0,
                )
            ]
    desc.additional_constraints = "; ".join(constraints)
    return desc


def _promote_integer_list(node: Node, leaf: _Leaf) -> None:
    """A float list given as whole numbers (``sim.noise_std:=[0, 0, 1]``: rcl types it as an integer list
    and refuses a mixed one) is taken as the float list it means, before rclpy checks its type."""
    override = node._parameter_overrides.get(leaf.name)
    if (
        leaf.ros_type is Parameter.Type.DOUBLE_ARRAY
        and override is not None
        and override.type_ is Parameter.Type.INTEGER_ARRAY
    ):
        values = [float(v) for v in override.value]
        node._parameter_overrides[leaf.name] = Parameter(leaf.name, Parameter.Type.DOUBLE_ARRAY, values)


def _given(node: Node, name: str) -> Any:
    """The value a ``-p``/``--params-file`` override gave ``name`` (rclpy keeps it only in the node)."""
    override = getattr(node, "_parameter_overrides", {}).get(name)
    return getattr(override, "value", None)


def _type_hint(leaf: _Leaf, given: Any) -> str:
    """What a value of the wrong type should have been, quoting (a truncation of) the given value."""
    if leaf.ros_type is Parameter.Type.DOUBLE and isinstance(given, int) and not isinstance(given, bool):
        return f"expects a floating-point value: write {given}.0, not {given}"
    if leaf.ros_type in (Parameter.Type.DOUBLE, Parameter.Type.INTEGER):
        return f"expects a number ({_TYPE_WORDS[leaf.ros_type]}), got {quote(given)}"
    return f"expects a {_TYPE_WORDS[leaf.ros_type]} value, got {quote(given)}"


def declare_dataclass_parameters(
    node: Node,
    cls: type,
    *,
    prefix: str = "",
    defaults: Any = None,
    read_only: bool = True,
) -> list[str]:
    """Declare one ROS parameter per (nested) field of the frozen dataclass ``cls``; return their names.

    Defaults come from ``defaults`` (an instance of ``cls``, e.g. ``PlantParams.default(kind)``) or else
    from the field defaults; a field with neither is declared typed but unset, so reading it fails with a
    "required" error. Field metadata gives the descriptor: ``doc``/``description``, ``unit``, ``min``/``max``
    (a ROS range, checked by rclpy on ``-p``/``--params-file`` overrides too) and ``read_only``. Parameters
    are read-only by default because a node reads them once: a later ``set_parameters`` would not reach
    the core object, so it is refused rather than silently ignored.

    Nested dataclasses become dotted names (``vehicle.m_s``); enums, ``Literal`` strings and ``str`` become
    string parameters; ``tuple[float, ...]`` a double array.
    """
    names: list[str] = []
    for leaf, name, f, hint in _leaves(cls, prefix):
        value = getattr(defaults, f.name) if defaults is not None else _field_default(f)
        if leaf is None:
            nested = value if value is not dataclasses.MISSING else None
            names += declare_dataclass_parameters(node, hint, prefix=f"{name}.", defaults=nested, read_only=read_only)
            continue
        # an empty list cannot carry its element type through rclpy: declare it typed-but-unset instead, so
        # that an override ([1], ["/a"]) is checked against the right type; reading it back gives the default
        empty = value is not dataclasses.MISSING and leaf.item is not None and len(value) == 0
        _promote_integer_list(node, leaf)
        initial = leaf.ros_type if value is dataclasses.MISSING or empty else leaf.to_ros(value)
        try:
            node.declare_parameter(name, initial, _descriptor(leaf, read_only))
        except InvalidParameterTypeException as err:
            hint = _type_hint(leaf, _given(node, name))
            if leaf.ros_type is Parameter.Type.DOUBLE_ARRAY:
                hint += " (all whole numbers or all with a decimal point: rcl refuses a list that mixes 0 and 0.5)"
            raise ParameterError(name, hint) from err
        except InvalidParameterValueException as err:
            given = _given(node, name)
            raise ParameterError(name, f"must be {range_text(leaf.field.metadata)}, got {quote(given)}") from err
        names.append(name)
    return names


def read_dataclass_parameters(node: Node, cls: type, *, prefix: str = "") -> Any:
    """Build an instance of ``cls`` from the parameters :func:`declare_dataclass_parameters` declared.

    The dataclass's own ``__post_init__`` validation runs; a ``ParameterError`` (or ``ValueError``) it
    raises is re-raised as a ``ParameterError`` naming the full dotted parameter.
    """
    kwargs: dict[str, Any] = {}
    for leaf, name, f, hint in _leaves(cls, prefix):
        if leaf is None:
            kwargs[f.name] = read_dataclass_parameters(node, hint, prefix=f"{name}.")
            continue
        try:
            value = node.get_parameter(name).value
        except ParameterUninitializedException as err:
            default = _field_default(f)
            if leaf.item is not None and default is not dataclasses.MISSING and len(default) == 0:
                kwargs[f.name] = tuple(default)  # an empty list default (see declare_dataclass_parameters)
                continue
            raise ParameterError(name, "is required and has no default") from err
        kwargs[f.name] = leaf.from_ros(value)
    try:
        return cls(**kwargs)
    except ParameterError as err:
        # the core names a field 'RoadRunConfig.speed_kmh'; the user types the parameter 'speed_kmh'
        name = err.field.removeprefix(f"{cls.__name__}.")
        if not name.startswith(prefix):
            name = f"{prefix}{name}"
        if name != err.field:
            raise ParameterError(name, str(err).removeprefix(f"{err.field}: ")) from err
        raise
    except ValueError as err:
        raise ParameterError(prefix.rstrip(".") or cls.__name__, str(err)) from err
