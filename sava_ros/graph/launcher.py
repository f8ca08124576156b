"""Start a graph of node processes, watch them, and stop them all, without ros2 launch.

Each node runs in its own process group (``start_new_session``), so a stop signal reaches the node and
anything it spawned, and a Ctrl-C in the terminal reaches only the launcher, which then stops the nodes
in order: SIGINT (rclpy's clean shutdown) -> SIGTERM -> SIGKILL, each after a timeout; a node still
running before SIGKILL is first sent ``STACK_DUMP_SIGNAL``, so its log tail shows where it hung. A node
that exits while the run is still going is an error naming the node, its exit code and its last log lines.

Use as a context manager so the nodes are stopped however the block ends::

    with Launcher(specs, env=lease.env()) as graph:
        graph.wait(timeout=60.0)
    codes = graph.returncodes
"""

from __future__ import annotations

import collections
import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any, TextIO

from sava_ros.contract import STACK_DUMP_SIGNAL
from sava_ros.errors import GraphError
from sava_ros.files import LINE_LIMIT, YamlRefusedError, load_yaml, shorten

#: How often wait() looks at the children [s]: short enough that an early death is reported at once.
POLL_INTERVAL_S = 0.05

#: Time a hung node gets to write its stacks (on STACK_DUMP_SIGNAL) before SIGKILL [s].
STACK_DUMP_WAIT_S = 0.5


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph.

    ``finishes``: the node ends by itself when the run is complete (e.g. the plant at the end of the road)
    and its exit with code 0 is the run's end; any other node exiting is an early death.
    """

    name: str
    argv: tuple[str, ...]
    finishes: bool = False
    env: Mapping[str, str] | None = None  # extra variables on top of the launcher's environment


def _param_text(value: Any) -> str:
    """A value as ``-p name:=TEXT`` needs it: ROS parses TEXT as YAML, so 300.0 stays a double."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_param_text(v) for v in value) + "]"
    text = str(getattr(value, "value", value))  # enums by value
    if isinstance(value, str) and not _reads_as_string(text):
        return "'" + text.replace("'", "''") + "'"  # "1" or "true" (or "[", "*a") meant as a string
    return text


def _reads_as_string(text: str) -> bool:
    """Whether ``-p name:=TEXT`` reaches the node as the string TEXT (not a number, a list, an error)."""
    try:
        return isinstance(load_yaml(text or "''"), str)
    except YamlRefusedError:
        return False


def node_argv(
    module: str,
    *,
    params: Mapping[str, Any] | None = None,
    params_files: Sequence[str | os.PathLike[str]] = (),
    ros_args: Sequence[str] = (),
    python: str = sys.executable,
) -> tuple[str, ...]:
    """``python -m module --ros-args ...`` with parameter overrides, parameter files and extra ROS args."""
    argv = [python, "-m", module, "--ros-args"]
    for path in params_files:
        argv += ["--params-file", os.fspath(path)]
    for name, value in (params or {}).items():
        argv += ["-p", f"{name}:={_param_text(value)}"]
    argv += list(ros_args)
    return tuple(argv)


class _Child:
    """A started node: its process, its log tail and the thread streaming its output."""

    def __init__(self, spec: NodeSpec, proc: subprocess.Popen[str], sink: Callable[[str], None], tail: int):
        self.spec = spec
        self.proc = proc
        self.lines: collections.deque[str] = collections.deque(maxlen=tail)
        self.swept = False
        self.reader = threading.Thread(target=self._read, args=(sink,), name=f"log:{spec.name}", daemon=True)
        self.reader.start()

    def _read(self, sink: Callable[[str], None]) -> None:
        assert self.proc.stdout is not None
        for raw in self.proc.stdout:
            line = shorten(raw.rstrip("\n"), LINE_LIMIT)  # a node's line may quote a hostile peer's names
            self.lines.append(line)
            sink(f"[{self.spec.name}] {line}")

    def signal_group(self, sig: signal.Signals) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, sig)

    def sweep(self) -> None:
        """Kill what is left of the node's group once the node itself has exited (its own spawn).

        Done as soon as the exit is seen, while the group id cannot yet belong to anyone else.
        """
        if not self.swept and self.proc.poll() is not None:
            self.signal_group(signal.SIGKILL)
            self.swept = True


def _stderr_sink(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class Launcher:
    """Supervise the processes of ``nodes`` with environment ``env`` (e.g. ``DomainLease.env()``)."""

    def __init__(
        self,
        nodes: Sequence[NodeSpec],
        *,
        env: Mapping[str, str],
        sink: Callable[[str], None] | TextIO | None = None,
        tail: int = 60,
        cwd: str | os.PathLike[str] | None = None,
        sigint_timeout: float = 5.0,
        sigterm_timeout: float = 3.0,
    ) -> None:
        names = [n.name for n in nodes]
        if len(set(names)) != len(names):
            raise GraphError(f"node names must be unique, got {names}")
        self.nodes = tuple(nodes)
        self.env = dict(env)
        if sink is None:
            self._sink: Callable[[str], None] = _stderr_sink
        elif callable(sink):
            self._sink = sink
        else:
            stream = sink
            self._sink = lambda line: print(line, file=stream, flush=True)
        self.tail_len = tail
        self.cwd = Path(cwd) if cwd is not None else None
        self.timeouts = (sigint_timeout, sigterm_timeout)
        self._children: dict[str, _Child] = {}
        #: Nodes that ignored SIGINT and SIGTERM and were killed by stop(); their tail holds their stacks.
        self.killed: set[str] = set()
        self._old_sigterm: Any = None

    # -- lifecycle -------------------------------------------------------------------------------
    def start(self) -> None:
        """Start every node (in the given order); on a failure to exec, stop the ones already started."""
        try:
            for spec in self.nodes:
                env = {**self.env, "PYTHONUNBUFFERED": "1", **(spec.env or {})}
                try:
                    proc = subprocess.Popen(
                        spec.argv,
                        env=env,
                        cwd=self.cwd,
                        stdin=subprocess.DEVNULL,
                        stdout=subprocess.PIPE,
                        stderr=subprocess.STDOUT,
                        text=True,
                        bufsize=1,
                        start_new_session=True,
                    )
                except OSError as err:
                    raise GraphError(f"cannot start node '{spec.name}' ({spec.argv[0]}): {err}") from err
                self._children[spec.name] = _Child(spec, proc, self._sink, self.tail_len)
        except BaseException:
            self.stop()
            raise

    def check(self) -> None:
        """Raise ``GraphError`` if a node died early: any exit of a non-finishing node, or a non-zero one."""
        for child in self._children.values():
            rc = child.proc.poll()
            if rc is None:
                continue
            child.sweep()
            if rc != 0 or not child.spec.finishes:
                child.reader.join(timeout=1.0)  # the last lines are the useful ones
                last = "\n    ".join(child.lines) or "(no output)"
                raise GraphError(
                    f"node '{child.spec.name}' exited early with code {rc} ({_describe(rc)}); last lines:\n    {last}"
                )

    def finished(self) -> bool:
        """Whether the run is complete: there are finishing nodes and all of them exited."""
        finishers = [c for c in self._children.values() if c.spec.finishes]
        return bool(finishers) and all(c.proc.poll() is not None for c in finishers)

    def wait(self, timeout: float | None = None) -> None:
        """Block until the finishing nodes are done, watching for early deaths.

        Without finishing nodes, return after ``timeout`` (or run until Ctrl-C). With them, raise
        ``GraphError`` if they are not done within ``timeout``.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            self.check()
            if self.finished():
                return
            if deadline is not None and time.monotonic() >= deadline:
                if any(c.spec.finishes for c in self._children.values()):
                    running = [c.spec.name for c in self._children.values() if c.proc.poll() is None]
                    raise GraphError(f"graph did not finish within {timeout:g} s; still running: {running}")
                return
            time.sleep(POLL_INTERVAL_S)

    def stop(self) -> dict[str, int]:
        """Stop every node still running (SIGINT, then SIGTERM, then SIGKILL) and return all exit codes."""
        alive = [c for c in self._children.values() if c.proc.poll() is None]
        for sig, timeout in (
            (signal.SIGINT, self.timeouts[0]),
            (signal.SIGTERM, self.timeouts[1]),
            (signal.SIGKILL, None),
        ):
            if not alive:
                break
            if sig is signal.SIGKILL:
                self._dump_stacks(alive)
            for child in alive:
                child.signal_group(sig)
            deadline = None if timeout is None else time.monotonic() + timeout
            for child in alive:
                remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
                with contextlib.suppress(subprocess.TimeoutExpired):
                    child.proc.wait(remaining)
            alive = [c for c in alive if c.proc.poll() is None]
        for child in self._children.values():
            child.sweep()
            child.reader.join(timeout=1.0)
            if child.proc.stdout is not None:
                child.proc.stdout.close()
        return self.returncodes

    def _dump_stacks(self, hung: Sequence[_Child]) -> None:
        """Ask nodes that ignored SIGINT and SIGTERM for their stacks, so their log tail says where they hung."""
        for child in hung:
            self.killed.add(child.spec.name)
            if _catches(child.proc.pid, STACK_DUMP_SIGNAL):  # to anything else the signal would be fatal
                with contextlib.suppress(ProcessLookupError):
                    os.kill(child.proc.pid, STACK_DUMP_SIGNAL)  # the node itself, not its group
        deadline = time.monotonic() + STACK_DUMP_WAIT_S
        for child in hung:
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.proc.wait(max(0.0, deadline - time.monotonic()))

    # -- inspection ------------------------------------------------------------------------------
    @property
    def returncodes(self) -> dict[str, int]:
        """Exit code of each node that has exited (negative: killed by that signal)."""
        return {n: c.proc.returncode for n, c in self._children.items() if c.proc.returncode is not None}

    @property
    def pids(self) -> dict[str, int]:
        return {n: c.proc.pid for n, c in self._children.items()}

    def tail(self, name: str) -> list[str]:
        """The last log lines of node ``name``."""
        return list(self._children[name].lines)

    # -- context manager: start on entry, stop on any exit; SIGTERM to the launcher stops the graph too --
    def __enter__(self) -> Launcher:
        if threading.current_thread() is threading.main_thread():
            self._old_sigterm = signal.signal(signal.SIGTERM, _raise_interrupt)
        self.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        try:
            self.stop()
        finally:
            if self._old_sigterm is not None:
                signal.signal(signal.SIGTERM, self._old_sigterm)
                self._old_sigterm = None


def _catches(pid: int, sig: signal.Signals) -> bool:
    """Whether process ``pid`` has a handler for ``sig`` (Linux: the SigCgt mask in /proc/PID/status)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    for line in status.splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    return False


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    # Turn a SIGTERM to the launcher into the same clean path as Ctrl-C, so the nodes are not orphaned.
    raise KeyboardInterrupt(f"signal {signum}")


def _describe(rc: int) -> str:
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return "error" if rc else "clean exit"
