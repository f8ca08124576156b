"""A bag recorded from the real node graph (road, controller, plant, recorder as processes in a private
lockstep domain) is the offline simulation, bit for bit, and the real controller node replays it."""

from __future__ import annotations

from pathlib import Path

import pytest

from sava_ros.analysis.recorded import load_recorded_run
from sava_ros.cli.main import main
from sava_ros.graph.runner import GraphConfig, run_graph
from sava_ros.models.params import PlantParams
from sava_ros.runconfig import ControllerRunConfig, PlantRunConfig, RecorderRunConfig, RoadRunConfig
from tests.replay.bags import run

#: Simulated time of the recorded run [s].
DURATION = 1.0


@pytest.fixture(scope="module")
def graph_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("graph") / "run"
    cfg = GraphConfig(
        params=PlantParams(),
        plant=PlantRunConfig(duration=DURATION, min_state_subscribers=2),
        controller=ControllerRunConfig(),
        road=RoadRunConfig(duration=DURATION),
        recorder=RecorderRunConfig(path=str(bag)),
    )
    run_graph(cfg, sink=lambda _line: None)
    return bag


@pytest.mark.ros
def test_graph_bag_is_the_offline_run(graph_bag: Path) -> None:
    rec = load_recorded_run(graph_bag)
    sim = run(duration=DURATION)
    assert rec.result.x.tobytes() == sim.x.tobytes()
    assert rec.result.cmd.tobytes() == sim.cmd.tobytes()
    assert rec.result.road.tobytes() == sim.road.tobytes()
    tm = rec.timing
    assert tm.mode == "lockstep" and tm.unanswered_states == 0 and tm.missing_periods == 0
    assert tm.latency["log"].count == len(sim.t) and tm.latency["log"].p50_ms > 0
    # the plant reports at its end; the controller's 1 s sim-time diagnostics timer may not fire in 1 s
    assert rec.diagnostics["sava/plant"].values["steps"] == str(len(sim.t))


@pytest.mark.ros
def test_real_controller_node_reproduces_the_bag(graph_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # (a mismatch is found by the same comparison as in-process: test_verify_controller.py)
    assert main(["bag", "verify-controller", str(graph_bag), "--ros"]) == 0
    assert f"all {round(DURATION * 1000)} recorded commands reproduced" in capsys.readouterr().out
