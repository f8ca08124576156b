"""Process faults during a realtime run: SIGKILL (and restart) of each node in turn.

- the plant killed: the controller reports the state stale and stops commanding; a new plant resumes;
- the road killed: the plant keeps stepping on the last road sample; a new road resumes the stream;
- the recorder killed: the others keep running; its bag is readable up to the last chunk and
  ``sava bag repair`` rebuilds the index and metadata.yaml (checked with the mcap reader and rosbags);
- the recorder keeps recording while another node is dead;
- ``run_graph`` raises GraphError naming the killed node.

(The controller killed -> fail-safe within the watchdog is tests/ros/test_safety_graph.py.)
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sava_ros.bag import BagTruncatedError, open_bag
from sava_ros.errors import GraphError
from sava_ros.graph.launcher import Launcher
from sava_ros.graph.runner import GraphConfig, run_graph
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams
from sava_ros.runconfig import ControllerRunConfig, PlantRunConfig, RecorderRunConfig, RoadRunConfig
from tests.reliability.graphs import (
    WARMUP_STATES,
    command_send_times,
    controller_spec,
    count_states,
    diagnostics,
    plant_spec,
    recorder_spec,
    road_spec,
    sava,
    topic_counts,
    wait_for_states,
)

pytestmark = pytest.mark.ros

#: How long a killed node stays dead [s]: several diagnostics periods (1 s) and watchdog timeouts.
DEAD_S = 4.0
#: Wall time after which a node is known to have been noticed as gone [s]: one diagnostics period plus
#: scheduling slack on a loaded 2-core machine.
NOTICE_S = 1.5
#: After the plant dies the controller may still answer the state it already holds or has queued [s]
#: (measured 27 ms when it judged staleness by receive time and had a 100-deep queue; both changed since).
BACKLOG_S = 1.0
#: A long plant run that the test ends itself [s].
LONG_RUN_S = 120.0
PASSIVE = np.array(hyd.passive_areas(PlantParams()))
#: Largest share of states at the fail-safe opening that still means "control goes on": on a loaded
#: 2-core machine the 50 ms watchdog trips now and then although the controller runs (measured up to
#: ~30 %); a stopped controller gives 100 % once the watchdog fired.
CONTROL_GOES_ON_MAX_FAILSAFE = 0.9


def kill(graph: Launcher, name: str) -> float:
    """SIGKILL node ``name``'s process group; return the wall time (time.time) of the kill."""
    t = time.time()
    os.killpg(graph.pids[name], signal.SIGKILL)
    assert graph.stop()[name] == -signal.SIGKILL  # reaps it (stop() only signals nodes still running)
    return t


def wait_log(graph: Launcher, name: str, text: str, timeout: float = 60.0) -> None:
    """Block until node ``name`` logged a line holding ``text``."""
    deadline = time.monotonic() + timeout
    while not any(text in line for line in graph.tail(name)):
        graph.check()
        assert time.monotonic() < deadline, f"{name} did not log {text!r}: {graph.tail(name)}"
        time.sleep(0.05)


def start_graph(launch: Callable[..., Launcher], bag: Path) -> dict[str, Launcher]:
    """Each node in its own launcher, so that any one can be killed and restarted."""
    return {
        "recorder": launch([recorder_spec(bag)]),
        "road": launch([road_spec(LONG_RUN_S)]),
        "controller": launch([controller_spec(subscribers=2)]),  # as `sava graph --bag` runs it
        "plant": launch([plant_spec(LONG_RUN_S, subscribers=2, finishes=False)]),
    }


def collect_valves(context: object, seconds: float) -> np.ndarray:
    """Valve areas (N, 2) of the /sava/state messages received here for ``seconds``."""
    got: list[list[float]] = []

    def keep(msg: Any) -> None:
        got.append([msg.position[msg.name.index("valve_seat")], msg.position[msg.name.index("valve_suspension")]])

    count_states(context, seconds, on_message=keep)
    return np.array(got).reshape(-1, 2)


@pytest.mark.slow
def test_killed_plant_makes_the_controller_report_stale_state_and_stop(
    tmp_path: Path, launch: Callable[..., Launcher], rclpy_context: object
) -> None:
    bag = tmp_path / "bag"
    nodes = start_graph(launch, bag)
    wait_for_states(rclpy_context, WARMUP_STATES)
    t_kill = kill(nodes["plant"], "plant")
    time.sleep(DEAD_S)
    t_restart = time.time()
    nodes["plant2"] = launch([plant_spec(LONG_RUN_S, subscribers=2, finishes=False)])
    wait_for_states(rclpy_context, WARMUP_STATES)
    time.sleep(NOTICE_S)
    for name in ("plant2", "controller", "road", "recorder"):
        nodes[name].check()  # nobody else died
    nodes["recorder"].stop()

    diag = [(t * 1e-9, level, msg, v) for t, level, msg, v in diagnostics(bag, "sava/controller")]
    dead = [d for d in diag if t_kill + NOTICE_S < d[0] < t_restart]
    assert dead, "no controller diagnostics recorded while the plant was dead (the recorder stopped?)"
    assert all(msg == "state stale: not commanding" and level == "1" for _, level, msg, _ in dead), dead
    assert len({v["commands"] for *_, v in dead}) == 1, "the controller kept commanding without a plant"
    first_stale = min(t for t, _, msg, _ in diag if t > t_kill and msg.startswith("state stale"))
    cmd = command_send_times(bag)
    last_after_kill = cmd[cmd < t_restart].max() - t_kill
    assert last_after_kill < BACKLOG_S, f"commands sent to a dead plant {last_after_kill:.2f} s after it died"
    assert np.any(cmd > t_restart), "control did not resume with the new plant"
    later = [int(v["commands"]) for t, _, _, v in diag if t > t_restart]
    assert later and max(later) > int(dead[-1][3]["commands"]), "the controller's command count did not move again"
    print(
        f"\nplant killed: controller diagnostics say 'state stale' {first_stale - t_kill:.2f} s later "
        f"({len(dead)} stale reports while dead, commands frozen at {dead[0][3]['commands']}; the last command "
        f"answered a queued state {1e3 * last_after_kill:.0f} ms after the kill); "
        f"{int(np.sum(cmd > t_restart))} commands after the restart"
    )


@pytest.mark.slow
def test_killed_road_leaves_the_plant_running_on_the_last_sample_and_a_new_road_resumes(
    tmp_path: Path, launch: Callable[..., Launcher], rclpy_context: object
) -> None:
    bag = tmp_path / "bag"
    nodes = start_graph(launch, bag)
    wait_for_states(rclpy_context, WARMUP_STATES)
    t_kill = kill(nodes["road"], "road")
    valves = collect_valves(rclpy_context, DEAD_S)
    t_restart = time.time()
    nodes["road2"] = launch([road_spec(LONG_RUN_S)])
    wait_log(nodes["road2"], "road", "km/h")
    time.sleep(2.0)
    for name in ("plant", "controller", "road2", "recorder"):
        nodes[name].check()
    nodes["recorder"].stop()

    b = open_bag(bag)
    road_t = np.array([m.log_time_ns * 1e-9 for m in b.messages(["/sava/road"])])
    state_t = np.array([m.log_time_ns * 1e-9 for m in b.messages(["/sava/state"])])
    gap = (t_kill + 0.2, t_restart)
    assert not np.any((road_t > gap[0]) & (road_t < gap[1])), "road samples while the road node was dead?"
    assert np.any(road_t > t_restart), "the new road node's samples did not arrive"
    in_gap = np.sum((state_t > gap[0]) & (state_t < gap[1]))
    at_failsafe = np.mean(np.all(valves == PASSIVE, axis=1)) if len(valves) else 1.0
    plant = [(t * 1e-9, msg, v) for t, _, msg, v in diagnostics(bag, "sava/plant")]
    stale = [t for t, msg, _ in plant if t > t_kill and msg.startswith("road stale")]
    steps = max((int(v["road_stale_steps"]) for *_, v in plant), default=0)
    first = stale[0] - t_kill if stale else float("nan")
    print(
        f"\nroad killed: the plant kept publishing {in_gap} states in {gap[1] - gap[0]:.1f} s without a road "
        f"(it holds the last sample); {steps} steps counted as road_stale_steps, first 'road stale' "
        f"diagnostics {first:.2f} s after the kill; valves at fail-safe in {at_failsafe:.1%}"
    )
    assert in_gap > 100, "the plant stopped when the road died"
    assert len(valves) > 100 and at_failsafe < CONTROL_GOES_ON_MAX_FAILSAFE, "control stopped when the road died"
    assert stale and stale[0] < t_restart, "the plant did not report the dead road in its diagnostics"
    assert steps >= 0.5 * in_gap, "the steps on the held road sample were not counted"


def test_killed_recorder_leaves_the_graph_running_and_a_repairable_bag(
    tmp_path: Path, launch: Callable[..., Launcher], rclpy_context: object
) -> None:
    bag, bag2 = tmp_path / "bag", tmp_path / "bag2"
    nodes = start_graph(launch, bag)
    wait_for_states(rclpy_context, WARMUP_STATES)
    time.sleep(1.5)  # past the writer's 1 s chunk interval: chunks are on disk
    kill(nodes["recorder"], "recorder")
    valves = collect_valves(rclpy_context, DEAD_S)
    nodes["recorder2"] = launch([recorder_spec(bag2)])
    wait_log(nodes["recorder2"], "recorder", "recording")
    time.sleep(3.0)
    for name in ("plant", "controller", "road", "recorder2"):
        nodes[name].check()
    nodes["recorder2"].stop()
    assert topic_counts(bag2)["/sava/state"] > 100, "the restarted recorder did not record"
    at_failsafe = float(np.mean(np.all(valves == PASSIVE, axis=1))) if len(valves) else 1.0
    print(
        f"\nrecorder killed: {len(valves)} states in {DEAD_S:g} s without it, valves at fail-safe in "
        f"{at_failsafe:.1%} of them"
    )
    assert len(valves) > 100, "the plant stopped when the recorder died"
    assert at_failsafe < CONTROL_GOES_ON_MAX_FAILSAFE, "control stopped when the recorder died"
    check_killed_bag(bag)


def check_killed_bag(bag: Path) -> None:
    """A SIGKILLed recorder's bag: info reads it with one clear error, repair makes it whole."""
    assert not (bag / "metadata.yaml").exists()
    readable = topic_counts(bag, strict=False)
    with pytest.raises(BagTruncatedError):
        topic_counts(bag)
    out = sava("bag", "info", str(bag))
    assert out.returncode == 2, out.stdout + out.stderr
    assert "Traceback" not in out.stderr and "sava bag repair" in out.stderr, out.stderr
    total = sum(readable.values())
    assert f"{readable['/sava/state']}" in out.stdout, out.stdout  # the per-topic count up to the last chunk

    fixed = sava("bag", "repair", str(bag))
    assert fixed.returncode == 0, fixed.stdout + fixed.stderr
    assert "rebuilt" in fixed.stdout
    assert topic_counts(bag) == readable  # strict: nothing wrong any more, nothing lost in the repair
    assert sava("bag", "info", str(bag)).returncode == 0

    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    mcaps = sorted(bag.glob("*.mcap"))
    with open(mcaps[0], "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary is not None and sum(summary.statistics.channel_message_counts.values()) == total
    with AnyReader([bag]) as reader:
        counts: dict[str, int] = {}
        for conn, _, _ in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    assert counts == readable
    print(
        f"killed recorder's bag: {total} messages readable up to the last chunk; after `sava bag repair`: "
        f"index + metadata.yaml rebuilt, mcap and rosbags read {total}"
    )


def test_run_graph_names_the_node_that_was_killed(tmp_path: Path, ros_domain: object) -> None:
    cfg = GraphConfig(
        params=PlantParams(),  # as `sava graph --mode realtime --bag` configures it
        plant=PlantRunConfig(mode="realtime", duration=60.0, min_state_subscribers=2),
        controller=ControllerRunConfig(mode="realtime", min_subscribers=2),
        road=RoadRunConfig(mode="realtime", duration=60.0, min_subscribers=2),
        recorder=RecorderRunConfig(path=str(tmp_path / "bag")),
    )
    lines: list[str] = []
    outcome: list[BaseException | dict[str, Any]] = []

    def target() -> None:
        try:
            outcome.append(run_graph(cfg, sink=lines.append))
        except BaseException as err:  # handed to the test thread
            outcome.append(err)

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60.0
    while not any("[plant]" in ln and "running" in ln for ln in lines) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert any("running" in ln for ln in lines), "the graph did not start"
    time.sleep(2.0)  # a running graph, with chunks in the bag
    victim = child_pid("sava_ros.nodes.road")
    t0 = time.monotonic()
    os.kill(victim, signal.SIGKILL)
    thread.join(timeout=60.0)
    assert not thread.is_alive(), "run_graph did not return after a node was killed"
    err = outcome[0]
    print(f"\nrun_graph raised {time.monotonic() - t0:.2f} s after the road was killed: {str(err).splitlines()[0]}")
    assert isinstance(err, GraphError), err
    assert "node 'road' exited early with code -9 (killed by SIGKILL)" in str(err)
    for name in ("sava_ros.nodes.plant", "sava_ros.nodes.controller", "sava_ros.nodes.recorder"):
        assert child_pid(name, required=False) is None, f"{name} left running"
    check_killed_bag_is_closed(tmp_path / "bag")


def check_killed_bag_is_closed(bag: Path) -> None:
    """After run_graph failed, the recorder was stopped cleanly: its bag is whole."""
    counts = topic_counts(bag)
    assert counts.get("/sava/state", 0) > 0 and (bag / "metadata.yaml").exists()


def child_pid(fragment: str, *, required: bool = True) -> int | None:
    """The pid of this process's child whose command line holds ``fragment``."""
    me = os.getpid()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
        except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
            continue
        if ppid == me and fragment in cmd:
            return int(entry)
    if required:
        raise AssertionError(f"no child process runs {fragment}")
    return None


#: Longer than FastDDS's default participant lease (20 s), after which a SIGKILLed peer is unmatched.
LEASE_S = 20.0


@pytest.mark.slow
def test_recorder_dead_past_the_dds_lease_does_not_stop_control(
    tmp_path: Path, launch: Callable[..., Launcher], rclpy_context: object
) -> None:
    """The controller holds its first command until min_subscribers (plant + recorder) are matched; that
    must not stop control when the recorder dies and DDS finally unmatches it."""
    nodes = start_graph(launch, tmp_path / "bag")
    wait_for_states(rclpy_context, WARMUP_STATES)
    kill(nodes["recorder"], "recorder")
    t0 = time.monotonic()
    shares = []
    while time.monotonic() - t0 < LEASE_S + 10.0:
        valves = collect_valves(rclpy_context, 2.0)
        shares.append(
            (
                time.monotonic() - t0,
                float(np.mean(np.all(valves == PASSIVE, axis=1))) if len(valves) else 1.0,
                len(valves),
            )
        )
    for name in ("plant", "controller", "road"):
        nodes[name].check()
    print(
        "\nrecorder dead: (s since kill, share of states at fail-safe, states) "
        + ", ".join(f"({t:.0f}, {f:.0%}, {n})" for t, f, n in shares)
    )
    # A window with no state at all is no evidence either way (seen: ~4 s without delivery here around the
    # lease expiry, then states again); control must be on in every window that has states after it.
    late = [f for t, f, n in shares if t > LEASE_S + 4.0 and n > 0]
    assert late and max(late) < CONTROL_GOES_ON_MAX_FAILSAFE, (
        "control stopped once DDS unmatched the dead recorder (the controller waits for min_subscribers)"
    )
