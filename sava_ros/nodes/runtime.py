"""The ROS runtime every sava node stands on: QoS, main(), parameters, JointState and clock helpers.

A node module stays a thin adapter over the pure core: it declares its parameters from the core's
frozen dataclass (:func:`declare_dataclass_parameters`), reads them back once
(:func:`read_dataclass_parameters`), builds the core object, and converts messages with
:func:`joint_state` / :func:`joint_arrays`. Its ``main()`` is ``run_node(MyNode, args)``, which turns a
:class:`~sava_ros.errors.SavaError` into one log line and exit code 2 instead of a traceback.

Only this package imports rclpy (see ``sava_ros/__init__.py``).
"""

from __future__ import annotations

import array
import dataclasses
import enum
import faulthandler
import os
import sys
import threading
import types
import typing
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from sava_ros.contract import CLOCK, NS_PER_S, STACK_DUMP_SIGNAL, QosSpec
from sava_ros.errors import ParameterError, SavaError

# --------------------------------------------------------------------------------------------- QoS

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}


def qos_profile(spec: QosSpec) -> QoSProfile:
    """The rclpy profile of a contract :class:`QosSpec` (the contract stays pure data)."""
    return QoSProfile(
        reliability=_RELIABILITY[spec.reliability],
        durability=_DURABILITY[spec.durability],
        history=_HISTORY[spec.history],
        depth=spec.depth,
    )


# ------------------------------------------------------------------------------------------ main()


#: Executor registry: the name a node's main() may pass to run_node. Only the SingleThreadedExecutor: the
#: experimental EventsExecutor of this rclpy (7.1.x) never returns from spin() on Ctrl-C, SIGTERM or
#: rclpy.shutdown() and hangs when a callback raises (measured in docs/ros_runtime.md), so a node run on
#: it could neither be stopped by the launcher nor exit with a clear error.
EXECUTORS: dict[str, Callable[[], Executor]] = {"single": SingleThreadedExecutor}

NodeFactory = Callable[[list[str] | None], Node]

#: Exit code of a node stopped by a SavaError (the same code the ``sava`` CLI uses).
EXIT_SAVA_ERROR = 2


def _error_line(err: SavaError) -> str:
    if isinstance(err, ParameterError):
        return (
            f"bad parameter {err}; fix it with '--ros-args -p {err.field}:=VALUE' or a --params-file, "
            "then restart the node"
        )
    return f"error: {err}"


def run_node(
    factory: NodeFactory,
    args: list[str] | None = None,
    *,
    executor: str = "single",
    name: str | None = None,
) -> int:
    """Run one node to completion: the STYLE.md ``main()`` pattern with clean error exits.

    ``factory(args)`` builds the node (a ``Node`` subclass taking ``args`` works as is). A ``SavaError``
    raised while building or spinning ends the node with one ``[ERROR]`` log line and
    :data:`EXIT_SAVA_ERROR`, and so does a malformed ``--ros-args`` (bad ``-p``, unreadable
    ``--params-file``); Ctrl-C, SIGTERM and an external shutdown end it with 0. ``name`` is the logger
    used when the node could not even be built (default: the factory's name). ``executor`` names an
    entry of :data:`EXECUTORS`.

    Returns the process exit code: ``sys.exit(run_node(PlantNode, args))``.
    """
    log_name = name or getattr(factory, "__name__", "sava_node")
    enable_stack_dumps()
    try:
        rclpy.init(args=args)
    except _rclpy.RCLError as err:
        # A malformed -p, a missing or broken --params-file: the user's command line, not a bug. (rcl
        # itself logs "Failed to parse global arguments" first; that line cannot be suppressed.)
        reason = str(err).removeprefix("failed to initialize rcl: ").split(", at /")[0]
        print(f"[ERROR] [{log_name}]: {reason}; fix the --ros-args and restart the node", file=sys.stderr)
        return EXIT_SAVA_ERROR
    node: Node | None = None
    exe: Executor | None = None
    code = 0
    try:
        exe = EXECUTORS[executor]()
        node = factory(args)
        exe.add_node(node)
        exe.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SavaError as err:
        logger = node.get_logger() if node is not None else rclpy.logging.get_logger(log_name)
        logger.error(_error_line(err))
        code = EXIT_SAVA_ERROR
    finally:
        release_log = rclpy.logging.get_logger(node.get_name() if node is not None else log_name)
        code = teardown(
            exe,
            [node] if node is not None else [],
            code=code,
            name=log_name,
            report=lambda err: release_log.error(_error_line(err)),
        )
    return code


@runtime_checkable
class Releasable(Protocol):
    """A node that owns something outside ROS (a bag file, a serial port) and frees it in ``release()``.

    ``release()`` is idempotent and called before the ROS teardown and its deadline (see :func:`teardown`),
    so a slow close (a big bag's summary, a serial reader thread) is never cut short; ``destroy_node``
    calls it too, for code that destroys the node directly.
    """

    def release(self) -> None: ...


#: Seconds the rclpy/DDS teardown of a finished node may take (it normally takes milliseconds).
TEARDOWN_TIMEOUT_S = 2.0


def enable_stack_dumps() -> None:
    """Dump all threads' stacks on :data:`STACK_DUMP_SIGNAL` (faulthandler: works while a C call holds
    the GIL, which is exactly when a Python-level handler could not run)."""
    faulthandler.register(STACK_DUMP_SIGNAL, file=sys.stderr, all_threads=True)


def teardown(
    executor: Executor | None,
    nodes: Sequence[Node],
    *,
    code: int,
    name: str,
    report: Callable[[SavaError], object] | None = None,
    timeout: float = TEARDOWN_TIMEOUT_S,
) -> int:
    """Release what ``nodes`` own, then shut down ``executor``, destroy ``nodes`` (in order) and rclpy
    within ``timeout`` seconds. Returns the exit code: ``code``, or :data:`EXIT_SAVA_ERROR` when a
    release failed (e.g. no room for a bag's summary), which ``report`` (default: one ``[ERROR]`` line on
    stderr) tells the user.

    The releases (:class:`Releasable`) come first and have no deadline: a big bag's summary or a serial
    reader thread may take their time. The ROS teardown has one because the DDS participant's
    destruction can hang when peers vanish at the same moment (known in Fast DDS; seen here as a road
    node that ignored SIGINT and SIGTERM after a finished run). Everything the node produced is delivered
    and what it owns released by then, so when the deadline passes the process logs one warning with the
    stacks and exits with the code instead of waiting for the launcher's SIGKILL. If the hung call holds
    the GIL, the Python timer cannot run; a faulthandler watchdog (no GIL needed) then exits with code 1
    after 2 x ``timeout``.
    """
    for node in nodes:
        if isinstance(node, Releasable):
            try:
                node.release()
            except SavaError as err:
                (report or (lambda e: print(f"[ERROR] [{name}]: {e}", file=sys.stderr, flush=True)))(err)
                code = EXIT_SAVA_ERROR
    timer = threading.Timer(timeout, _exit_without_teardown, args=(code, name, timeout))
    timer.daemon = True
    timer.start()
    faulthandler.dump_traceback_later(2 * timeout, exit=True, file=sys.stderr)
    try:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        faulthandler.cancel_dump_traceback_later()
        timer.cancel()
    return code


def _exit_without_teardown(code: int, name: str, timeout: float) -> None:
    print(
        f"[WARN] [{name}]: ROS teardown did not finish within {timeout:g} s; exiting without it "
        f"(code {code}); the stacks follow",
        file=sys.stderr,
        flush=True,
    )
    faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


# ------------------------------------------------------------------------------------- parameters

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
        constraints.append(f"range: [{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]")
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
        initial = leaf.ros_type if value is dataclasses.MISSING else leaf.to_ros(value)
        try:
            node.declare_parameter(name, initial, _descriptor(leaf, read_only))
        except InvalidParameterTypeException as err:
            hint = " (write 5.0, not 5)" if leaf.ros_type is Parameter.Type.DOUBLE else ""
            raise ParameterError(name, f"expects a {_TYPE_WORDS[leaf.ros_type]} value{hint}") from err
        except InvalidParameterValueException as err:
            meta = leaf.field.metadata
            raise ParameterError(name, f"must lie in [{meta.get('min', '-inf')}, {meta.get('max', 'inf')}]") from err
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
            raise ParameterError(name, "is required and has no default") from err
        kwargs[f.name] = leaf.from_ros(value)
    try:
        return cls(**kwargs)
    except ParameterError as err:
        if prefix and not err.field.startswith(prefix):
            raise ParameterError(f"{prefix}{err.field}", str(err).removeprefix(f"{err.field}: ")) from err
        raise
    except ValueError as err:
        raise ParameterError(prefix.rstrip(".") or cls.__name__, str(err)) from err


# ------------------------------------------------------------------------------ JointState, clock


def time_msg(stamp_ns: int) -> TimeMsg:
    """``builtin_interfaces/Time`` of integer nanoseconds (exact; no float on the way)."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return TimeMsg(sec=sec, nanosec=nanosec)


def stamp_ns(stamp: TimeMsg) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def _doubles(values: Sequence[float] | np.ndarray) -> array.array[float]:
    # array('d') is the type rclpy stores and the only one it accepts without a per-element check.
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def joint_state(
    names: Sequence[str],
    position: Sequence[float] | np.ndarray,
    velocity: Sequence[float] | np.ndarray = (),
    effort: Sequence[float] | np.ndarray = (),
    stamp_ns: int = 0,
) -> JointState:
    """A ``sensor_msgs/JointState``; each array is empty or as long as ``names`` (a ValueError otherwise)."""
    msg = JointState()
    msg.header.stamp = time_msg(stamp_ns)
    msg.name = list(names)
    n = len(msg.name)
    for field, values in (("position", position), ("velocity", velocity), ("effort", effort)):
        arr = _doubles(values)
        if len(arr) not in (0, n):
            raise ValueError(f"JointState {field} has {len(arr)} values for {n} names")
        setattr(msg, field, arr)
    return msg


def joint_arrays(msg: JointState) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray, int]:
    """``(names, position, velocity, effort, stamp_ns)`` of a JointState; arrays are float64 copies."""
    return (
        tuple(msg.name),
        np.array(msg.position, dtype=np.float64),
        np.array(msg.velocity, dtype=np.float64),
        np.array(msg.effort, dtype=np.float64),
        stamp_ns(msg.header.stamp),
    )


def create_clock_publisher(node: Node) -> Publisher:
    """The ``/clock`` publisher of the node that owns simulation time (the plant in lockstep)."""
    return node.create_publisher(Clock, CLOCK.name, qos_profile(CLOCK.qos))


def clock_msg(t_ns: int) -> Clock:
    return Clock(clock=time_msg(t_ns))


def uses_sim_time(node: Node) -> bool:
    """Whether the node runs on ``/clock`` (``-p use_sim_time:=true``); rclpy declares the parameter."""
    return bool(node.get_parameter("use_sim_time").value)


def now_ns(node: Node) -> int:
    """The node's current time in ns: ``/clock`` time under ``use_sim_time`` (0 before the first
    ``/clock`` message arrives), system time otherwise."""
    return node.get_clock().now().nanoseconds
