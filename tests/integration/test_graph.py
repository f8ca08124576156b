"""The real node graph in its own DDS domain: lockstep determinism, lockstep = offline, realtime rate,
clean failures. Every run allocates a private domain (sava_ros.graph.domain) with localhost discovery."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sava_ros.bag import open_bag
from sava_ros.cli.main import main as sava
from sava_ros.contract import JointArrays, unpack_command, unpack_state
from sava_ros.control import make_controller
from sava_ros.graph.domain import allocate_domain
from sava_ros.graph.runner import GraphConfig, run_graph
from sava_ros.models.layout import layout_for
from sava_ros.models.params import PlantParams
from sava_ros.road import make_road
from sava_ros.runconfig import ControllerRunConfig, PlantRunConfig, RecorderRunConfig, RoadRunConfig
from sava_ros.sim.simulate import simulate

pytestmark = pytest.mark.ros

#: Issue requirement: the lockstep graph equals the offline simulation within 1e-9 relative.
OFFLINE_REL = 1e-9


def config(
    bag: Path | None,
    *,
    model: str = "lumped",
    road: str = "white-noise",
    duration: float = 0.5,
    mode: str = "lockstep",
    controller: str = "lyapunov",
    case: str = "both",
) -> GraphConfig:
    params = PlantParams.default(model)
    subs = 2 if bag else 1
    return GraphConfig(
        params=params,
        plant=PlantRunConfig(mode=mode, duration=duration, min_state_subscribers=subs),
        controller=ControllerRunConfig(mode=mode, controller=controller, case=case, min_subscribers=subs),
        road=RoadRunConfig(mode=mode, road=road, duration=duration, seed=4, min_subscribers=subs),
        recorder=RecorderRunConfig(path=str(bag)) if bag else None,
    )


def recorded(bag: Path, topic: str) -> list[JointArrays]:
    b = open_bag(bag)
    out = []
    for m in b.messages([topic]):
        d = b.decode(m)
        stamp = d.header.stamp.sec * 1_000_000_000 + d.header.stamp.nanosec
        out.append(JointArrays(tuple(d.name), np.array(d.position), np.array(d.velocity), np.array(d.effort), stamp))
    return sorted(out, key=lambda a: a.stamp_ns)


def test_lockstep_is_deterministic_and_equals_offline(tmp_path: Path) -> None:
    runs = []
    for name in ("a", "b"):
        run = run_graph(config(tmp_path / name))
        assert run.plant.steps == 500 and run.plant.stale_commands == 0
        assert run.unrecorded() == {}  # every message a node sent is in the bag
        runs.append(recorded(tmp_path / name, "/sava/state"))
    a, b = runs
    assert len(a) == len(b) == 500
    for sa, sb in zip(a, b, strict=True):  # bit-identical state streams
        assert sa.stamp_ns == sb.stamp_ns
        assert np.array_equal(sa.position, sb.position) and np.array_equal(sa.velocity, sb.velocity)
        assert np.array_equal(sa.effort, sb.effort, equal_nan=True)
    p = PlantParams()
    offline = simulate(
        p, make_road("white-noise", duration=0.5, seed=4), make_controller("lyapunov", p, "both"), duration=0.5
    )
    x = np.array([unpack_state(layout_for("lumped"), s) for s in a])
    np.testing.assert_array_equal(x, offline.x)
    seat = np.array([s.effort[s.names.index("seat")] for s in a])
    np.testing.assert_allclose(seat, offline.seat_acceleration, rtol=OFFLINE_REL, atol=0)
    cmds = recorded(tmp_path / "a", "/sava/valve_cmd")
    assert [c.stamp_ns for c in cmds] == [s.stamp_ns for s in a]  # each command answers one state
    np.testing.assert_array_equal(np.array([unpack_command(c) for c in cmds]), offline.cmd)


def test_single_process_graph_equals_offline_iso(tmp_path: Path) -> None:
    run = run_graph(config(tmp_path / "s", model="iso", road="swell"), single_process=True)
    assert run.plant.steps == 500 and run.unrecorded() == {}
    p = PlantParams.default("iso")
    offline = simulate(p, make_road("swell", duration=0.5), make_controller("lyapunov", p, "both"), duration=0.5)
    x = np.array([unpack_state(layout_for("iso"), s) for s in recorded(tmp_path / "s", "/sava/state")])
    np.testing.assert_array_equal(x, offline.x)


def test_realtime_1khz_keeps_sim_time_on_the_wall_clock(tmp_path: Path) -> None:
    run = run_graph(config(tmp_path / "rt", mode="realtime", duration=2.0))
    s = run.plant
    assert s.steps == 2000 and s.sim_time_s == pytest.approx(2.0)
    assert s.wall_s >= 1.99  # never runs ahead of real time
    assert 0.0 <= s.deadline_miss_rate < 1.0
    assert s.commands_accepted > 0 and np.isfinite(s.latency_p50_ms)
    ticks = run.nodes["plant"].sent["/sava/state"]  # one state per tick; a late tick catches up several steps
    assert s.steps - s.deadline_misses <= ticks <= s.steps
    assert s.periods_with_command + s.periods_without_command == ticks - 1  # every tick after the first checks
    assert run.unrecorded() == {}
    states = recorded(tmp_path / "rt", "/sava/state")
    assert len(states) > 100


def test_bad_parameter_ends_the_node_with_one_clear_line() -> None:
    with allocate_domain() as lease:
        for args in (["-p", "duration:=-1.0"], ["-p", "model:=car"], ["-p", "sava_seat.A_vmin_ratio:=1.5"]):
            proc = subprocess.run(
                [sys.executable, "-m", "sava_ros.nodes.plant", "--ros-args", *args],
                capture_output=True,
                text=True,
                timeout=60,
                env=lease.env(),
            )
            out = proc.stdout + proc.stderr
            assert proc.returncode == 2, out
            assert "Traceback" not in out
            errors = [ln for ln in out.splitlines() if "[ERROR]" in ln]
            assert len(errors) == 1 and args[1].split(":=")[0] in errors[0], out


def test_cli_refuses_bad_input_before_starting_nodes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert sava(["graph", "--controller", "pid", "--duration", "0.1"]) == 2
    assert "unknown controller 'pid'" in capsys.readouterr().err
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    assert sava(["graph", "--duration", "0.1", "--bag", str(tmp_path / "full"), "--quiet"]) == 2
    assert "not empty" in capsys.readouterr().err
