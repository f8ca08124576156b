"""The graph runner's params file (one document from the same dataclasses the nodes declare from) and
its run summary."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest

from sava_ros.cli.graph import format_summary
from sava_ros.contract import Mode, RunInfo
from sava_ros.graph.runner import (
    RIG_OWN_CPUS,
    GraphConfig,
    GraphRun,
    NodeSummary,
    params_document,
    with_rt_preset,
)
from sava_ros.models.params import PlantParams
from sava_ros.runconfig import ControllerRunConfig, PlantRunConfig, RecorderRunConfig, RoadRunConfig
from sava_ros.sim.loops import PlantSummary


def config(recorder: bool, mode: str = "lockstep") -> GraphConfig:
    return GraphConfig(
        params=PlantParams.default("iso"),
        plant=PlantRunConfig(mode=mode, duration=2.0),
        controller=ControllerRunConfig(mode=mode),
        road=RoadRunConfig(mode=mode),
        recorder=RecorderRunConfig(path="/tmp/x") if recorder else None,
    )


def test_params_document_sections_and_summary_paths(tmp_path: Path) -> None:
    doc = params_document(config(False), tmp_path)
    assert doc["/**"]["ros__parameters"]["model"] == "iso"
    assert doc["/**"]["ros__parameters"]["vehicle"]["m_s"] == 270.0
    assert doc["/sava_plant"]["ros__parameters"]["duration"] == 2.0
    # the nodes run on the messages' stamps, not on /clock: nobody is told to use sim time
    assert all("use_sim_time" not in sec["ros__parameters"] for sec in doc.values())
    assert doc["/sava_plant"]["ros__parameters"]["summary_path"] == str(tmp_path / "plant.json")
    assert doc["/sava_road"]["ros__parameters"]["summary_path"] == str(tmp_path / "road.json")
    assert "/sava_recorder" not in doc
    assert params_document(config(False))["/sava_plant"]["ros__parameters"]["summary_path"] == ""


def test_a_recording_makes_every_publisher_wait_for_the_recorder() -> None:
    plain, rec = params_document(config(False)), params_document(config(True))
    assert plain["/sava_plant"]["ros__parameters"]["min_state_subscribers"] == 1
    assert rec["/sava_plant"]["ros__parameters"]["min_state_subscribers"] == 2
    assert rec["/sava_controller"]["ros__parameters"]["min_subscribers"] == 2
    assert rec["/sava_road"]["ros__parameters"]["min_subscribers"] == 2
    assert rec["/sava_recorder"]["ros__parameters"]["path"] == "/tmp/x"


def test_watchers_are_waited_for_on_top_of_the_graphs_own_subscribers() -> None:
    """``sava graph --monitor``: the run starts once the monitor listens too, recording or not."""
    for recorder, own in ((True, 2), (False, 1)):
        doc = params_document(dataclasses.replace(config(recorder), watchers=1))
        assert doc["/sava_plant"]["ros__parameters"]["min_state_subscribers"] == own + 1
        assert doc["/sava_controller"]["ros__parameters"]["min_subscribers"] == own + 1
        assert doc["/sava_road"]["ros__parameters"]["min_subscribers"] == own + 1


def test_nodes_up_fires_once_every_node_has_logged() -> None:
    from sava_ros.graph.runner import NodesUp

    fired: list[int] = []
    seen: list[str] = []
    sink = NodesUp(config(True), lambda: fired.append(1), seen.append)
    for name in ("sava_recorder", "sava_road", "sava_controller"):
        sink(f"[{name.removeprefix('sava_')}] [INFO] [1.0] [{name}]: started")
    assert fired == []
    sink("[plant] [INFO] [1.0] [sava_plant]: parameters ...")
    sink("[plant] [INFO] [1.1] [sava_plant]: peers connected: running")
    assert fired == [1] and len(seen) == 5  # once, and every line passed on


def test_every_recording_of_the_runner_carries_the_run_description() -> None:
    cfg = config(True)
    text = params_document(cfg)["/sava_recorder"]["ros__parameters"]["run_info"]
    info = RunInfo.from_json(text)
    assert info == cfg.run_info() and info.params == PlantParams.default("iso") and info.mode is Mode.LOCKSTEP


def test_the_rt_preset_splits_the_loop_from_the_rest() -> None:
    cfg = with_rt_preset(config(True, "realtime"))
    assert cfg.plant.rt.priority > cfg.controller.rt.priority > cfg.road.rt.priority > 0
    assert cfg.recorder is not None and cfg.recorder.rt.priority == 0  # its bursts must not starve the loop
    assert cfg.plant.rt.cpus == cfg.controller.rt.cpus
    if len(os.sched_getaffinity(0)) > 1:
        assert set(cfg.road.rt.cpus).isdisjoint(cfg.plant.rt.cpus)
    doc = params_document(cfg)
    assert doc["/sava_plant"]["ros__parameters"]["rt"]["priority"] == 80
    assert doc["/sava_plant"]["ros__parameters"]["rt"]["lock_memory"] is True


def run_of(**plant: object) -> GraphRun:
    base = PlantSummary.from_dict(
        {
            "mode": "realtime",
            "steps": 2000,
            "sim_time_s": 2.0,
            "wall_s": 2.01,
            "steps_per_s": 995.0,
            "deadline_misses": 3,
            "deadline_miss_rate": 0.0015,
            "stale_commands": 0,
            "road_stale_steps": 0,
            "periods_with_command": 1990,
            "periods_without_command": 9,
            "period_without_command_rate": 0.0045,
            "latency_p50_ms": 1.2,
            "latency_p99_ms": 2.5,
            "latency_max_ms": 9.0,
            "commands_accepted": 1990,
            "commands_clamped": 0,
            "watchdog_timeouts": 0,
            "guard_state": "ok",
            "rejected_non-finite": 2,
        }
    )
    node = NodeSummary(
        node="sava_plant",
        ending="finished",
        cpu_s=0.5,
        wall_s=2.0,
        sent={"/sava/state": 2000},
        taken={},
        tick=None,
        runtime={},
        report={},
    )
    return GraphRun(plant=dataclasses.replace(base, **plant), nodes={"plant": node}, domain_id=42)


def test_graph_summary_warns_about_a_run_on_a_stale_road() -> None:
    text = format_summary(run_of())
    assert "WARNING" not in text and "CPU per period [us]: plant 250" in text
    assert "periods without their command by the next tick: 9 (0.450 %)" in text
    text = format_summary(run_of(road_stale_steps=412))
    assert any(line.startswith("WARNING: 412 steps ran on a stale road sample") for line in text.splitlines())


def test_plant_summary_round_trips_through_its_diagnostics_values() -> None:
    s = run_of().plant
    assert PlantSummary.from_dict(s.diagnostics()) == s and s.rejected == {"non-finite": 2}


def test_unrecorded_counts_what_the_bag_lacks() -> None:
    run = run_of()
    rec = NodeSummary(
        node="sava_recorder",
        ending="signal SIGINT",
        cpu_s=0.1,
        wall_s=2.0,
        sent={},
        taken={},
        tick=None,
        runtime={},
        report={"recorded": {"/sava/state": 1998}},
    )
    assert dataclasses.replace(run, nodes={**run.nodes, "recorder": rec}).unrecorded() == {"/sava/state": 2}


def test_a_run_without_control_is_degraded_and_says_why() -> None:
    from sava_ros.cli.graph import degraded

    assert degraded(run_of()) == ""  # 1990 of 2000 commands: controlled
    assert degraded(run_of(commands_accepted=8)).startswith("only 8 of 2000 steps had an accepted valve command")
    assert "stale road" in degraded(run_of(road_stale_steps=5))


def test_rig_sim_graph_runs_driver_and_estimator_instead_of_the_plant(tmp_path: Path) -> None:
    import pytest

    from sava_ros.errors import GraphError
    from sava_ros.graph.runner import RigConfig, node_order
    from sava_ros.hardware.options import SimOptions
    from sava_ros.runconfig import DriverRunConfig, EstimatorRunConfig

    rig = RigConfig(
        DriverRunConfig(duration=2.0), EstimatorRunConfig(mode="realtime"), sim=SimOptions(sensor_model="rig")
    )
    cfg = dataclasses.replace(config(True, "realtime"), rig=rig)
    assert node_order(cfg) == ["recorder", "controller", "estimator", "valve_driver"]
    doc = params_document(cfg, tmp_path)
    assert "/sava_plant" not in doc and "/sava_road" not in doc
    assert doc["/sava_controller"]["ros__parameters"]["state_topic"] == "/sava/state_estimate"
    driver = doc["/sava_valve_driver"]["ros__parameters"]
    assert driver["sim"]["sensor_model"] == "rig" and driver["duration"] == 2.0
    assert driver["min_state_subscribers"] == 2  # estimator and recorder
    assert doc["/sava_estimator"]["ros__parameters"]["min_subscribers"] == 2  # controller and recorder
    watched = params_document(dataclasses.replace(cfg, watchers=1))
    assert watched["/sava_valve_driver"]["ros__parameters"]["min_state_subscribers"] == 3
    assert watched["/sava_estimator"]["ros__parameters"]["min_subscribers"] == 3
    assert doc["/sava_estimator"]["ros__parameters"]["summary_path"] == str(tmp_path / "estimator.json")
    with pytest.raises(GraphError, match="realtime only"):
        dataclasses.replace(config(True, "lockstep"), rig=rig)


def rig_config(backend: str = "sim") -> GraphConfig:
    from sava_ros.graph.runner import RigConfig
    from sava_ros.hardware.options import SerialOptions, SimOptions
    from sava_ros.runconfig import DriverRunConfig, EstimatorRunConfig

    rig = RigConfig(
        DriverRunConfig(backend=backend, duration=2.5),
        EstimatorRunConfig(mode="realtime"),
        sim=SimOptions(sensor_model="rig") if backend == "sim" else None,
        serial=SerialOptions(port="/dev/pts/9") if backend == "serial" else None,
    )
    return dataclasses.replace(config(True, "realtime"), rig=rig)


def test_a_serial_rig_gets_its_port_and_the_bag_says_which_rig_ran() -> None:
    import pytest

    from sava_ros.errors import GraphError
    from sava_ros.graph.runner import RigConfig
    from sava_ros.runconfig import DriverRunConfig, EstimatorRunConfig

    cfg = rig_config("serial")
    driver = params_document(cfg)["/sava_valve_driver"]["ros__parameters"]
    assert driver["backend"] == "serial" and driver["serial"]["port"] == "/dev/pts/9" and "sim" not in driver
    info = RunInfo.from_json(params_document(cfg)["/sava_recorder"]["ros__parameters"]["run_info"])
    assert info.rig == "serial" and info.duration == 2.5  # the driver's duration: there is no plant
    assert RunInfo.from_json(params_document(config(True))["/sava_recorder"]["ros__parameters"]["run_info"]).rig == ""
    with pytest.raises(GraphError, match="sim or serial backend"):
        RigConfig(DriverRunConfig(backend="serial"), EstimatorRunConfig(mode="realtime"))


@pytest.mark.parametrize("n_cpus", [1, 2, 4, 8])
def test_the_rt_preset_covers_the_rig_nodes(n_cpus: int, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("sava_ros.graph.runner.os.sched_getaffinity", lambda _pid: set(range(n_cpus)))
    cfg = with_rt_preset(rig_config())
    assert cfg.rig is not None and cfg.recorder is not None
    driver, estimator, controller, recorder = (
        cfg.rig.driver.rt,
        cfg.rig.estimator.rt,
        cfg.controller.rt,
        cfg.recorder.rt,
    )
    # the driver is the loop's clock as the plant is: the last CPU, top priority, the CPU latency request
    assert driver.cpus == (n_cpus - 1,) and driver.priority == 80 and driver.cpu_dma_latency_us == 0
    assert driver.priority > estimator.priority >= controller.priority > 0
    assert estimator.cpu_dma_latency_us == -1 and estimator.lock_memory and estimator.freeze_gc
    assert 0 < recorder.priority < estimator.priority  # keeps every sample, preempts no node of the loop
    if n_cpus >= RIG_OWN_CPUS:  # each node of the chain on a CPU of its own, the recorder on none of them
        chain = {*driver.cpus, *controller.cpus, *estimator.cpus}
        assert len(chain) == 3 and recorder.cpus == (0,) and 0 not in chain
    else:  # driver + controller and the estimator do not fit one CPU together (on 1 CPU all share it)
        assert driver.cpus == controller.cpus and estimator.cpus == recorder.cpus == (0,)
    doc = params_document(cfg)
    assert doc["/sava_valve_driver"]["ros__parameters"]["rt"]["priority"] == 80
    assert doc["/sava_estimator"]["ros__parameters"]["rt"]["priority"] == 79
    assert doc["/sava_estimator"]["ros__parameters"]["rt"]["lock_memory"] is True
