"""The launcher without ROS: early deaths are named, stops escalate, Ctrl-C stops all, nothing is orphaned."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from sava_ros.errors import GraphError
from sava_ros.graph.launcher import Launcher, NodeSpec, node_argv

#: Bound on how long a test waits for a child to do what it was told; a failure, never a measurement.
WAIT_S = 20.0


def py(code: str) -> tuple[str, ...]:
    return (sys.executable, "-c", textwrap.dedent(code))


def alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie waiting for a reaper counts as dead)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def wait_until(predicate, timeout: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not predicate():
        time.sleep(0.02)
    return predicate()


SLEEPER = py("import time\nprint('up', flush=True)\nwhile True: time.sleep(0.1)")
#: Prints its own pid and a grandchild's pid, then sleeps; the grandchild sleeps too.
SPAWNER = py(
    """
    import subprocess, sys, time
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    print("pids", child.pid, flush=True)
    while True: time.sleep(0.1)
    """
)
STUBBORN = py(
    """
    import signal, time
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    print('up', flush=True)
    while True: time.sleep(0.1)
    """
)


def test_early_death_is_reported_by_name_code_and_last_lines() -> None:
    specs = [
        NodeSpec("steady", SLEEPER),
        NodeSpec("plant", py("import sys\nprint('loading'); print('bad valve area', flush=True)\nsys.exit(3)")),
    ]
    with Launcher(specs, env=dict(os.environ), sink=lambda line: None) as graph:
        with pytest.raises(GraphError) as info:
            graph.wait(timeout=WAIT_S)
        steady = graph.pids["steady"]
    text = str(info.value)
    assert "node 'plant' exited early with code 3" in text and "bad valve area" in text
    assert "steady" not in text
    assert not alive(steady)


def test_finishing_node_ends_the_run_and_logs_are_prefixed() -> None:
    seen: list[str] = []
    specs = [NodeSpec("steady", SLEEPER), NodeSpec("plant", py("print('done')"), finishes=True)]
    with Launcher(specs, env=dict(os.environ), sink=seen.append) as graph:
        graph.wait(timeout=WAIT_S)
    assert graph.returncodes["plant"] == 0
    assert graph.returncodes["steady"] == -signal.SIGINT  # stopped by the first, polite signal
    assert "[plant] done" in seen


def test_finishing_node_that_does_not_finish_is_a_timeout() -> None:
    graph = Launcher([NodeSpec("plant", SLEEPER, finishes=True)], env=dict(os.environ), sink=lambda s: None)
    with graph, pytest.raises(GraphError, match="did not finish"):
        graph.wait(timeout=0.3)
    assert not alive(graph.pids["plant"])


def test_stop_escalates_to_sigkill_and_leaves_no_grandchild() -> None:
    specs = [NodeSpec("stubborn", STUBBORN), NodeSpec("spawner", SPAWNER)]
    graph = Launcher(specs, env=dict(os.environ), sink=lambda s: None, sigint_timeout=0.3, sigterm_timeout=0.3)
    try:
        graph.start()
        assert wait_until(lambda: graph.tail("stubborn") == ["up"] and bool(graph.tail("spawner")))
        grandchild = int(graph.tail("spawner")[0].split()[1])
        assert alive(grandchild)
    finally:
        codes = graph.stop()
    assert codes["stubborn"] == -signal.SIGKILL
    assert wait_until(lambda: not alive(grandchild))
    assert not any(alive(pid) for pid in graph.pids.values())


HUNG = py(
    """
    import faulthandler, signal, time
    from sava_ros.contract import STACK_DUMP_SIGNAL
    faulthandler.register(STACK_DUMP_SIGNAL, all_threads=True)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    def stuck_in_teardown():
        while True: time.sleep(0.1)
    print('up', flush=True)
    stuck_in_teardown()
    """
)


def test_a_node_that_ignores_sigint_and_sigterm_leaves_its_stack_before_sigkill() -> None:
    specs = [NodeSpec("hung", HUNG), NodeSpec("steady", SLEEPER)]
    graph = Launcher(specs, env=dict(os.environ), sink=lambda s: None, sigint_timeout=0.3, sigterm_timeout=0.3)
    try:
        graph.start()
        assert wait_until(lambda: graph.tail("hung") == ["up"] and graph.tail("steady") == ["up"])
    finally:
        codes = graph.stop()
    assert codes == {"hung": -signal.SIGKILL, "steady": -signal.SIGINT}
    assert graph.killed == {"hung"}  # the one that needed SIGKILL, not the one SIGINT stopped
    tail = "\n".join(graph.tail("hung"))
    assert "Current thread" in tail and "stuck_in_teardown" in tail  # where it hung, from faulthandler


CTRL_C_SCRIPT = """
import os, sys
from sava_ros.graph.launcher import Launcher, NodeSpec
sleeper = (sys.executable, "-c", "import time\\nprint('up', flush=True)\\nwhile True: time.sleep(0.1)")
with Launcher([NodeSpec("a", sleeper), NodeSpec("b", sleeper)], env=dict(os.environ)) as graph:
    print("PIDS", *graph.pids.values(), flush=True)
    graph.wait()
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_or_sigterm_to_the_launcher_stops_every_node(sig: signal.Signals) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-c", CTRL_C_SCRIPT], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        pids = [int(p) for p in proc.stdout.readline().split()[1:]]
        assert len(pids) == 2
        proc.send_signal(sig)
        proc.wait(timeout=WAIT_S)
        assert "KeyboardInterrupt" in proc.stderr.read()
        assert wait_until(lambda: not any(alive(pid) for pid in pids))
    finally:
        proc.kill()
        proc.wait()


def test_exec_failure_names_the_node() -> None:
    with pytest.raises(GraphError, match="cannot start node 'ghost'"):
        Launcher([NodeSpec("ghost", ("/nonexistent/binary",))], env=dict(os.environ)).start()


def test_names_must_be_unique() -> None:
    with pytest.raises(GraphError, match="unique"):
        Launcher([NodeSpec("a", SLEEPER), NodeSpec("a", SLEEPER)], env={})


def test_node_argv_keeps_ros_types() -> None:
    argv = node_argv(
        "sava_ros.nodes.plant",
        params={"m": 300.0, "n": 3, "on": True, "kind": "iso", "label": "1", "gains": (1.0, 2.5)},
        params_files=["p.yaml"],
        python="python",
    )
    assert argv == (
        "python",
        "-m",
        "sava_ros.nodes.plant",
        "--ros-args",
        "--params-file",
        "p.yaml",
        "-p",
        "m:=300.0",
        "-p",
        "n:=3",
        "-p",
        "on:=true",
        "-p",
        "kind:=iso",
        "-p",
        "label:='1'",
        "-p",
        "gains:=[1.0, 2.5]",
    )
