"""The node runtime every sava node runs on: a fixed-rate loop that owns its wait set.

Why not rclpy's executor: ``SingleThreadedExecutor.spin_once`` rebuilds its wait set from every entity of
every node on each call and runs each message through task and future bookkeeping; on this 2-core
machine that was about half of a cross-process round trip, and the experimental ``EventsExecutor`` of
rclpy 7.1 never returns from ``spin()`` on shutdown (docs/ros_runtime.md has the measured comparison).
The loop here is the rclcpp ``WaitSet`` pattern the ROS 2 real-time guidance recommends (and rclpy's own
``wait_for_message`` uses): one ``WaitSet`` over the loop's inputs and a stop guard condition,
``take_message`` on each ready subscription, serialized bytes in and out on the hot path.

A node (:class:`LoopNode`) declares, in its constructor:

- inputs (:meth:`LoopNode.add_input`): subscriptions the loop takes from itself. A *waking* input wakes
  the loop and its handler runs for every message; a *polled* one is read by the node's tick
  (:meth:`Input.latest`, :meth:`Input.take_all`), so a periodic node wakes once per period, not per message;
- publishers (:meth:`LoopNode.add_publisher`), which count what they sent (for the run summary and the
  "every message is in the bag" check);
- at most one periodic tick (:meth:`LoopNode.start_tick`): slept to absolute deadlines
  (``clock_nanosleep(TIMER_ABSTIME)``, :mod:`sava_ros.realtime.clock`), its wake-up lateness measured;
- housekeeping on the wall clock (:meth:`LoopNode.every`): diagnostics, discovery, start-up checks,
  run right after a tick or a message, never inside one.

The run ends through the runtime: a node calls :meth:`LoopNode.finish` (the plant at the end of the road),
or SIGINT / SIGTERM arrive. The runtime's own signal handler only records the signal and triggers the
stop guard condition, so no ``KeyboardInterrupt`` ever lands inside rclpy; every wait of the loop is
bounded (``MAX_SLEEP_NS``), so the handler, which Python runs in the main thread between two C calls,
ends the loop within that bound. An exception in a handler ends the loop: a
:class:`~sava_ros.errors.SavaError` becomes one ``[ERROR]`` line and exit code 2, anything else is a bug
and keeps its traceback. At the end every node's publishers wait until their reliable subscribers have
acknowledged everything, each node writes its run summary as JSON to its ``summary_path`` parameter
(what the graph runner reads: data, not log lines), releases what it owns and ROS is torn down under a
deadline.

The nodes' parameter (and type description) services are in the same wait set and served by the loop
between periods, so ``ros2 param get`` works in a real Jazzy install without a second thread competing
for the GIL. Several nodes can share one runtime in one process (:func:`run_nodes`), as a component
container does.
"""

from __future__ import annotations

import faulthandler
import itertools
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar, runtime_checkable

import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions

from sava_ros.contract import STACK_DUMP_SIGNAL, QosSpec, Topic
from sava_ros.errors import ConfigFileError, ParameterError, SavaError
from sava_ros.files import LINE_LIMIT, read_yaml, shorten
from sava_ros.models.params import PlantParams
from sava_ros.nodes.bounded_log import BoundedLogger
from sava_ros.nodes.messages import qos_profile
from sava_ros.nodes.params import declare_dataclass_parameters, error_line, read_dataclass_parameters
from sava_ros.paths import output_file
from sava_ros.realtime.clock import Schedule, monotonic_ns, sleep_until_ns
from sava_ros.realtime.hygiene import HygieneReport, apply_hygiene, collect_garbage
from sava_ros.runconfig import NodeRunConfig, unknown_parameter

#: Exit code of a node stopped by a SavaError (the same code the ``sava`` CLI uses).
EXIT_SAVA_ERROR = 2
#: Exit code of an unexpected exception (a bug: its traceback is printed).
EXIT_BUG = 1
#: Longest a sleeping loop goes without looking at its stop flag [ns] (a signal does not interrupt a sleep:
#: the runtime's handler runs between two C calls of the main thread).
MAX_SLEEP_NS = 50_000_000
#: Deadlines closer than this are slept to with clock_nanosleep, farther ones waited for on the wait set.
FINE_SLEEP_NS = 2_000_000
#: How often the loop answers service requests (parameter services), between periods [ns].
SERVICE_POLL_NS = 50_000_000
#: At the end of a run, how long each publisher waits for its subscribers to acknowledge everything [s].
ACK_TIMEOUT_S = 2.0
#: On SIGINT / SIGTERM a node that drains (the recorder) keeps taking until nothing arrived for this long [s]
#: (at most DRAIN_MAX_S), so the messages of a finished run still in flight are kept.
DRAIN_IDLE_S = 0.3
DRAIN_MAX_S = 5.0
#: The ROS/DDS teardown of a finished node gets this long before the process exits without it [s].
TEARDOWN_TIMEOUT_S = 2.0

Handler = Callable[[Any, dict[str, int]], None]
RunT = TypeVar("RunT", bound=NodeRunConfig)


class _LoopCallbackGroup(CallbackGroup):
    """The callback group of the loop's own inputs: no executor may ever take from them."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class Input:
    """A subscription whose messages the loop takes itself (raw CDR ``bytes`` unless ``raw=False``)."""

    def __init__(
        self,
        node: Node,
        topic: str,
        msg_type: Any,
        qos: QosSpec,
        handler: Handler | None,
        *,
        wake: bool,
        raw: bool,
        group: CallbackGroup,
    ) -> None:
        self.topic = topic
        self.wake = wake
        self.handler = handler
        self.raw = raw
        self.msg_type = msg_type
        self.subscription = node.create_subscription(
            msg_type, topic, _never, qos_profile(qos), raw=raw, callback_group=group
        )
        self._handle = self.subscription.handle
        self.taken = 0

    def take(self) -> tuple[Any, dict[str, int]] | None:
        """The next message and its info (``source_timestamp``, ``received_timestamp`` [ns]), or None."""
        got = self._handle.take_message(self.msg_type, self.raw)
        if got is not None:
            self.taken += 1
        return got

    def take_all(self) -> list[tuple[Any, dict[str, int]]]:
        out = []
        while (got := self.take()) is not None:
            out.append(got)
        return out

    def latest(self) -> tuple[Any, dict[str, int]] | None:
        """The newest message waiting (older ones are taken and dropped), or None."""
        last = None
        while (got := self.take()) is not None:
            last = got
        return last

    def dispatch(self) -> int:
        """Run the handler for every waiting message; returns how many."""
        n = 0
        assert self.handler is not None
        while (got := self.take()) is not None:
            self.handler(*got)
            n += 1
        return n


def _never(_msg: Any) -> None:  # the subscription's own callback: never called (the loop takes, not an executor)
    raise AssertionError("a loop input was taken by an executor")


class CountingPublisher:
    """A publisher that counts what it sent; :meth:`publish_raw` is the hot path (serialized bytes)."""

    def __init__(self, publisher: Publisher) -> None:
        self.publisher = publisher
        self._handle = publisher.handle
        self.topic = publisher.topic_name
        self.sent = 0

    def publish_raw(self, data: bytes) -> None:
        self._handle.publish_raw(data)
        self.sent += 1

    def publish(self, msg: Any) -> None:
        self.publisher.publish(msg)
        self.sent += 1

    def subscribers(self) -> int:
        return self.publisher.get_subscription_count()


@dataclass
class _Every:
    period_ns: int
    fn: Callable[[], None]
    due_ns: int


class LoopNode(Node):
    """A node run by :class:`Runtime` (see the module doc). Subclasses set up in ``__init__`` and implement
    handlers, a tick and :meth:`report`; they never spin and never end the process themselves."""

    #: Keep taking the waking inputs after SIGINT/SIGTERM until they are idle (the recorder).
    drains_on_stop = False

    def get_logger(self) -> BoundedLogger:
        """The node's logger, every line bounded (a line may quote a hostile peer's names)."""
        return getattr(self, "_bounded_logger", None) or BoundedLogger(super().get_logger().name)

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._bounded_logger = BoundedLogger(super().get_logger().name)
        self._group = _LoopCallbackGroup()
        self.inputs: list[Input] = []
        self.publishers_out: list[CountingPublisher] = []
        self._every: list[_Every] = []
        self.schedule: Schedule | None = None
        self._tick: Callable[[int], None] | None = None
        self.finished = False
        self.summary_path = ""
        self.rt_options: dict[str, Any] = {}
        self._runtime: Runtime | None = None

    # ----------------------------------------------------------------------------------- set-up

    def configure(self, run_cls: type[RunT], *, plant: bool = True) -> tuple[PlantParams, RunT]:
        """Declare and read the node's ROS parameters: the physical ones (``PlantParams``, unless ``plant``
        is False: then the defaults) and its run options ``run_cls`` (a ``NodeRunConfig``), and take the
        summary path and real-time options every node has. Returns (plant parameters, run options)."""
        if plant:
            declare_dataclass_parameters(self, PlantParams)
        declare_dataclass_parameters(self, run_cls)
        params = read_dataclass_parameters(self, PlantParams) if plant else PlantParams()
        cfg = read_dataclass_parameters(self, run_cls)
        self.summary_path, self.rt_options = cfg.summary_path, cfg.rt.options()
        if self.summary_path:  # checked before the run: a bad path must not cost it
            output_file(Path(self.summary_path), flag="summary_path")
        return params, cfg

    def add_input(
        self,
        topic: Topic | str,
        handler: Handler | None = None,
        *,
        qos: QosSpec | None = None,
        wake: bool = True,
        raw: bool = True,
        msg_type: Any = None,
    ) -> Input:
        """Subscribe ``topic`` for the loop: ``handler(data, info)`` per message when ``wake``; a polled input
        (``wake=False``) has no handler and is read by the tick."""
        name = topic.name if isinstance(topic, Topic) else topic
        if msg_type is None:
            assert isinstance(topic, Topic), "a topic given by name needs its msg_type"
            msg_type = message_class(topic.type)
        spec = qos or (topic.qos if isinstance(topic, Topic) else QosSpec())
        if wake and handler is None:
            raise ValueError("a waking input needs a handler")
        inp = Input(self, name, msg_type, spec, handler, wake=wake, raw=raw, group=self._group)
        self.inputs.append(inp)
        if self._runtime is not None:
            self._runtime.inputs_changed()
        return inp

    def add_publisher(self, topic: Topic, qos: QosSpec | None = None) -> CountingPublisher:
        pub = CountingPublisher(
            self.create_publisher(message_class(topic.type), topic.name, qos_profile(qos or topic.qos))
        )
        self.publishers_out.append(pub)
        return pub

    def every(self, period_s: float, fn: Callable[[], None], *, first_in_s: float | None = None) -> None:
        """Run ``fn`` every ``period_s`` of wall time (monotonic), between messages and ticks."""
        period = max(1, round(period_s * 1e9))
        first = period if first_in_s is None else round(first_in_s * 1e9)
        self._every.append(_Every(period, fn, monotonic_ns() + first))

    def start_tick(self, rate_hz: float, fn: Callable[[int], None]) -> None:
        """Call ``fn(deadline_ns)`` at ``rate_hz`` on absolute deadlines from now (monotonic clock)."""
        self.schedule = Schedule(round(1e9 / rate_hz))
        self._tick = fn

    def finish(self) -> None:
        """The run is complete: the runtime ends the loop after the current handler or tick."""
        self.finished = True

    # ------------------------------------------------------------------------------ end of run

    def report(self) -> dict[str, Any]:
        """What this node did, for its run summary (JSON-able); subclasses add their own figures."""
        return {}

    def flush(self, timeout_s: float = ACK_TIMEOUT_S) -> bool:
        """Wait until reliable subscribers acknowledged everything published (False if not in time):
        destroying a publisher earlier drops what is still queued in the middleware."""
        timeout = Duration(nanoseconds=round(timeout_s * 1e9))
        return all([p.publisher.wait_for_all_acked(timeout) for p in self.publishers_out])

    def release(self) -> None:
        """Free what the node owns outside ROS (a bag, a serial port); before the ROS teardown."""


@runtime_checkable
class Releasable(Protocol):
    def release(self) -> None: ...


class Runtime:
    """One loop over the inputs, ticks and housekeeping of one or more nodes (see the module doc)."""

    def __init__(self, context: Any = None) -> None:
        self.context = context or rclpy.get_default_context()
        self.nodes: list[LoopNode] = []
        self._stop_gc = GuardCondition(callback=None, callback_group=None, context=self.context)
        self.stop_signal: int | None = None
        self._waking: list[Input] = []
        self._services: list[Any] = []
        self._services_due = 0
        self._wait_set: Any = None
        self.iterations = 0
        self.waits = 0
        self.gc_s = 0.0
        self.hygiene = HygieneReport()
        self._cpu0 = 0.0
        self._wall0 = 0

    def add(self, node: LoopNode) -> None:
        node._runtime = self
        self.nodes.append(node)
        self.inputs_changed()

    def inputs_changed(self) -> None:
        self._waking = [i for n in self.nodes for i in n.inputs if i.wake]
        self._services = [srv for n in self.nodes for srv in n.services]
        self._wait_set = _rclpy.WaitSet(len(self._waking), 1, 0, 0, 0, 0, self.context.handle)
        self._service_ws = _rclpy.WaitSet(0, 0, 0, 0, len(self._services), 0, self.context.handle)

    def request_stop(self, signum: int) -> None:
        """From any thread: end the loop (the signal handler calls this on SIGINT/SIGTERM)."""
        self.stop_signal = signum
        self._stop_gc.trigger()

    # --------------------------------------------------------------------------------------- loop

    def apply_hygiene(self) -> HygieneReport:
        """The real-time options of the nodes (merged in one process: the union of CPUs, the highest
        priority, any memory lock or GC freeze); one warning line per refusal."""
        opts = [n.rt_options for n in self.nodes if n.rt_options]
        if not opts:
            return self.hygiene
        self.hygiene = apply_hygiene(
            cpus=tuple(sorted({c for o in opts for c in o.get("cpus", ())})),
            priority=max(int(o.get("priority", 0)) for o in opts),
            lock_memory=any(o.get("lock_memory") for o in opts),
            freeze_gc=any(o.get("freeze_gc") for o in opts),
            cpu_dma_latency_us=min(
                (int(o["cpu_dma_latency_us"]) for o in opts if int(o.get("cpu_dma_latency_us", -1)) >= 0), default=-1
            ),
        )
        log = self.nodes[0].get_logger()
        for line in self.hygiene.applied:
            log.info(f"real-time: {line}")
        for line in self.hygiene.refused:
            log.warn(f"real-time option refused: {line}; running without it")
        return self.hygiene

    def run(self) -> None:
        """Run until a node finishes or a stop signal arrives; exceptions of handlers propagate."""
        self._cpu0, self._wall0 = time.process_time(), monotonic_ns()
        self.apply_hygiene()
        gc_frozen = any(n.rt_options.get("freeze_gc") for n in self.nodes)
        while self.stop_signal is None and self.context.ok() and not self._finished():
            ticked = self._run_due_ticks()
            progressed = self._dispatch_waking()
            if self._finished():
                break
            self._run_housekeeping(gc_frozen)
            if not progressed and not ticked and not self._finished():
                self._wait()
            self.iterations += 1
        if any(n.drains_on_stop for n in self.nodes):  # a recorder in this process keeps what is in flight
            self._drain()

    def _finished(self) -> bool:
        return any(n.finished for n in self.nodes)

    def _run_due_ticks(self) -> bool:
        ticked = False
        for node in self.nodes:
            sched = node.schedule
            if sched is None or node._tick is None:
                continue
            deadline = sched.deadline(sched.k)
            now = monotonic_ns()
            if now >= deadline:
                sched.woke(deadline, now)
                node._tick(deadline)
                sched.next_deadline()
                ticked = True
        return ticked

    def _dispatch_waking(self) -> bool:
        progressed = False
        for inp in self._waking:
            if inp.dispatch():
                progressed = True
        return progressed

    def _run_housekeeping(self, gc_frozen: bool) -> None:
        now = monotonic_ns()
        if now >= self._services_due:
            self._serve_services()
            self._services_due = now + SERVICE_POLL_NS
        for node in self.nodes:
            for task in node._every:
                if now >= task.due_ns:
                    task.fn()
                    task.due_ns = max(task.due_ns + task.period_ns, now + 1)
                    if gc_frozen:
                        self.gc_s += collect_garbage()

    def _next_due(self) -> tuple[int | None, int | None]:
        """(next tick deadline, next housekeeping time) [ns], None when there is none."""
        ticks = [n.schedule.deadline(n.schedule.k) for n in self.nodes if n.schedule is not None and n._tick]
        chores = [t.due_ns for n in self.nodes for t in n._every]
        return (min(ticks) if ticks else None), (min(chores) if chores else None)

    def _wait(self) -> None:
        tick, chore = self._next_due()
        chore = min(chore, self._services_due) if chore is not None else self._services_due
        candidates = [t for t in (tick, chore) if t is not None]
        now = monotonic_ns()
        until = min(candidates) if candidates else now + MAX_SLEEP_NS
        until = min(until, now + MAX_SLEEP_NS)
        if tick is not None and until == tick:
            if tick - now <= FINE_SLEEP_NS and not self._waking:
                sleep_until_ns(tick)  # nothing else can need the loop before the deadline: sleep to it exactly
                return
            if tick - now > FINE_SLEEP_NS:
                until = tick - FINE_SLEEP_NS // 2  # wake a little early, then sleep to the deadline exactly
        self.waits += 1
        self._fill_wait_set().wait(max(0, until - now))

    def _fill_wait_set(self) -> Any:
        """The wait set with the waking inputs and the stop guard condition (rcl clears it at every wait)."""
        ws = self._wait_set
        ws.clear_entities()
        for inp in self._waking:
            ws.add_subscription(inp._handle)
        ws.add_guard_condition(self._stop_gc.handle)
        return ws

    def _serve_services(self) -> None:
        """Answer the parameter (and type description) service requests that are in. Polled every
        SERVICE_POLL_S between periods instead of waited on: they are rare, and each entity in the hot wait
        set is attached and checked at every wait, and a node has seven services."""
        if not self._services:
            return
        ws = self._service_ws
        ws.clear_entities()
        for srv in self._services:
            ws.add_service(srv.handle)
        ws.wait(0)
        ready = set(ws.get_ready_entities("service"))
        if not ready:
            return
        for srv in self._services:
            if srv.handle.pointer not in ready:
                continue
            got = srv.handle.service_take_request(srv.srv_type.Request)
            if got is None or got[1] is None:
                continue
            request, header = got
            srv.send_response(srv.callback(request, srv.srv_type.Response()), header)

    def _drain(self) -> None:
        t_stop = idle_since = time.monotonic()
        while time.monotonic() - idle_since < DRAIN_IDLE_S and time.monotonic() - t_stop < DRAIN_MAX_S:
            if self._dispatch_waking():
                idle_since = time.monotonic()
                continue
            self._fill_wait_set().wait(50_000_000)

    # ------------------------------------------------------------------------------ end of run

    def stats(self) -> dict[str, Any]:
        """The runtime's own figures for the run summaries: CPU and wall time, loop counts, hygiene."""
        wall_s = (monotonic_ns() - self._wall0) / 1e9 if self._wall0 else 0.0
        return {
            "cpu_s": round(time.process_time() - self._cpu0, 4),
            "wall_s": round(wall_s, 4),
            "iterations": self.iterations,
            "waits": self.waits,
            "gc_ms": round(1e3 * self.gc_s, 3),
            **self.hygiene.diagnostics(),
        }

    def write_summaries(self, ending: str) -> None:
        """Each node's ``summary_path`` (if set) gets its report, sent counts and the runtime's figures."""
        runtime = self.stats()
        for node in self.nodes:
            if not node.summary_path:
                continue
            doc = {
                "node": node.get_name(),
                "ending": ending,
                "runtime": runtime,
                "sent": {p.topic: p.sent for p in node.publishers_out},
                "taken": {i.topic: i.taken for i in node.inputs},
                "tick": node.schedule.diagnostics() if node.schedule is not None else None,
                "report": node.report(),
            }
            path = Path(node.summary_path)
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_text(json.dumps(doc, sort_keys=True, default=str))
            os.replace(tmp, path)  # a reader never sees half a file


def message_class(type_name: str) -> Any:
    """``pkg/msg/Type`` -> the generated Python class."""
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


# ---------------------------------------------------------------------------------------- signals


class SignalWatcher:
    """SIGINT and SIGTERM ask the runtime to stop (a second one exits at once). Installed before rclpy.init,
    which is told to install no handlers of its own."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.runtime: Runtime | None = None
        self.received: list[int] = []
        for sig in self.SIGNALS:
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, _frame: Any) -> None:
        self.received.append(signum)
        if len(self.received) > 1:
            print(
                f"[WARN] [sava_runtime]: second {signal.Signals(signum).name}: exiting now", file=sys.stderr, flush=True
            )
            os._exit(128 + signum)
        if self.runtime is not None:
            self.runtime.request_stop(signum)


def enable_stack_dumps() -> None:
    """Dump all threads' stacks on :data:`STACK_DUMP_SIGNAL` (faulthandler: works while a C call holds
    the GIL, which is exactly when a Python-level handler could not run)."""
    faulthandler.register(STACK_DUMP_SIGNAL, file=sys.stderr, all_threads=True)


# ------------------------------------------------------------------------------------ main()

NodeFactory = Callable[[list[str] | None], Node]


def check_params_files(argv: Sequence[str]) -> None:
    """Read every ``--params-file`` of ``argv`` through the project's bounded YAML loader first: rcl
    parses it with neither a size limit nor an alias limit (``/dev/zero``, an alias bomb)."""
    for flag, path in itertools.pairwise(argv):
        if flag == "--params-file":
            read_yaml(path, what="--params-file", error=ConfigFileError)


def run_node(factory: NodeFactory, args: list[str] | None = None, *, name: str | None = None) -> int:
    """Run one node to completion; returns the process exit code (``sys.exit(run_node(PlantNode, args))``)."""
    return run_nodes([factory], args, name=name)


def run_nodes(factories: Sequence[NodeFactory], args: list[str] | None = None, *, name: str | None = None) -> int:
    """Build the nodes, run them on one :class:`Runtime` to the end of the run, tear down; the exit code.

    A ``SavaError`` while building or running ends with one ``[ERROR]`` line and :data:`EXIT_SAVA_ERROR`, and
    so does a malformed ``--ros-args`` (bad ``-p``, unreadable ``--params-file``); a finished run, SIGINT and
    SIGTERM end with 0.
    """
    log_name = name or getattr(factories[0], "__name__", "sava_node")
    enable_stack_dumps()
    watcher = SignalWatcher()
    try:
        check_params_files(sys.argv if args is None else args)
    except ConfigFileError as err:
        print(f"[ERROR] [{log_name}]: {err}; fix the --ros-args and restart the node", file=sys.stderr)
        return EXIT_SAVA_ERROR
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as err:
        # A malformed -p, a missing or broken --params-file: the user's command line, not a bug. (rcl
        # itself logs "Failed to parse global arguments" first; that line cannot be suppressed.)
        reason = str(err).removeprefix("failed to initialize rcl: ").split(", at /")[0]
        print(f"[ERROR] [{log_name}]: {reason}; fix the --ros-args and restart the node", file=sys.stderr)
        return EXIT_SAVA_ERROR
    runtime = Runtime()
    watcher.runtime = runtime
    nodes: list[Node] = []
    code, ending = 0, "error"
    try:
        for factory in factories:
            node = _build_node(factory, args)
            if not isinstance(node, LoopNode):
                raise TypeError(f"{type(node).__name__} is not a LoopNode: every sava node runs on the runtime")
            nodes.append(node)
            runtime.add(node)
            # a typo (-p vehicle.ms:=300.0) would otherwise run silently on the default
            if (unknown := unknown_parameter(node._parameter_overrides, declared=node._parameters)) is not None:
                raise unknown
        if watcher.received:  # a signal during set-up
            runtime.request_stop(watcher.received[0])
        runtime.run()
        ending = "finished" if runtime._finished() else f"signal {signal.Signals(runtime.stop_signal or 2).name}"
        for node in runtime.nodes:
            node.flush()
    except SavaError as err:
        logger = nodes[-1].get_logger() if nodes else rclpy.logging.get_logger(log_name)
        logger.error(error_line(err))
        code = EXIT_SAVA_ERROR
    except Exception:
        import traceback

        traceback.print_exc()
        code = EXIT_BUG
    finally:
        try:
            runtime.write_summaries(ending)
        except OSError as err:
            print(f"[ERROR] [{log_name}]: cannot write the run summary: {err}", file=sys.stderr, flush=True)
            code = code or EXIT_SAVA_ERROR
        release_log = rclpy.logging.get_logger(nodes[0].get_name() if nodes else log_name)
        code = teardown(
            None,
            list(reversed(nodes)),
            code=code,
            name=log_name,
            report=lambda err: release_log.error(error_line(err)),
        )
    return code


def _build_node(factory: NodeFactory, args: list[str] | None) -> Any:
    """``factory(args)``; what rclpy itself refuses while building the node (an override of a parameter it
    declares, ``-p use_sim_time:=5``; a name rcl rejects) is the user's command line: a ParameterError."""
    try:
        return factory(args)
    except ParameterException as err:  # its text is "MESSAGE: NAME"
        message, _, name = str(err).rpartition(": ")
        raise ParameterError(shorten(name), shorten(message, LINE_LIMIT)) from err
    except _rclpy.RCLError as err:
        raise SavaError(f"rcl refused the node: {shorten(str(err), LINE_LIMIT)}; fix the --ros-args") from err


def main_for(factory: NodeFactory) -> Callable[[list[str] | None], None]:
    """A console entry point (``sava-plant = sava_ros.nodes.plant:main``) for one node class; ``-h`` /
    ``--help`` before ``--ros-args`` prints its parameters and exits 0 without starting ROS."""

    def main(args: list[str] | None = None) -> None:
        argv = sys.argv if args is None else args
        own = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
        if "-h" in own or "--help" in own:
            print(help_text(factory, os.path.basename(argv[0]) if argv else "node"))
            sys.exit(0)
        sys.exit(run_node(factory, argv))

    return main


def _summary_line(factory: NodeFactory) -> str:
    """The first line of the node module's docstring (what the node does)."""
    doc = getattr(sys.modules.get(getattr(factory, "__module__", "")), "__doc__", None) or factory.__doc__ or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def help_text(factory: NodeFactory, program: str) -> str:
    """Usage and every parameter of a node class (its ``PARAMETERS``: the dataclasses it declares from)."""
    from sava_ros.runconfig import parameter_rows

    lines = [
        f"usage: {program} [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] [-r FROM:=TO] [__ns:=NS]]",
        "",
        _summary_line(factory),
        "",
        "parameters (name, default, unit, range: meaning; doubles need a decimal point, e.g. 5.0):",
    ]
    for cls, prefix in getattr(factory, "PARAMETERS", ()):
        for r in parameter_rows(cls, prefix):
            unit = f" [{r.unit}]" if r.unit and r.unit != "-" else ""
            rng = f" ({r.range})" if r.range else ""
            lines.append(f"  {r.name} = {r.default!r}{unit}{rng}: {r.doc}")
    lines += ["", "docs/node_parameters.md lists them all; docs/ros_runtime.md describes the runtime."]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ teardown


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
    destruction can hang when peers vanish at the same moment (known in Fast DDS). Everything the node
    produced is delivered and what it owns released by then, so when the deadline passes the process logs
    one warning with the stacks and exits with the code instead of waiting for the launcher's SIGKILL. If
    the hung call holds the GIL, the Python timer cannot run; a faulthandler watchdog (no GIL needed)
    then exits with code 1 after 2 x ``timeout``.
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
