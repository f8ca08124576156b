"""The graph runner's params file (one document from the same dataclasses the nodes declare from) and
its run summary."""

from __future__ import annotations

from sava_ros.cli.graph import format_summary
from sava_ros.graph.runner import GraphConfig, params_document
from sava_ros.models.params import PlantParams
from sava_ros.runconfig import ControllerRunConfig, PlantRunConfig, RecorderRunConfig, RoadRunConfig


def config(recorder: bool, mode: str = "lockstep") -> GraphConfig:
    return GraphConfig(
        params=PlantParams.default("iso"),
        plant=PlantRunConfig(mode=mode, duration=2.0),
        controller=ControllerRunConfig(mode=mode),
        road=RoadRunConfig(mode=mode),
        recorder=RecorderRunConfig(path="/tmp/x") if recorder else None,
    )


def test_params_document_sections_and_sim_time() -> None:
    doc = params_document(config(False))
    assert doc["/**"]["ros__parameters"]["model"] == "iso"
    assert doc["/**"]["ros__parameters"]["vehicle"]["m_s"] == 270.0
    assert doc["/sava_plant"]["ros__parameters"]["duration"] == 2.0
    assert "use_sim_time" not in doc["/sava_plant"]["ros__parameters"]  # the plant owns /clock
    assert doc["/sava_controller"]["ros__parameters"]["use_sim_time"] is True
    assert "/sava_recorder" not in doc
    rt = params_document(config(False, "realtime"))
    assert rt["/sava_road"]["ros__parameters"]["use_sim_time"] is False


def test_a_recording_makes_every_publisher_wait_for_the_recorder() -> None:
    plain, rec = params_document(config(False)), params_document(config(True))
    assert plain["/sava_plant"]["ros__parameters"]["min_state_subscribers"] == 1
    assert rec["/sava_plant"]["ros__parameters"]["min_state_subscribers"] == 2
    assert rec["/sava_controller"]["ros__parameters"]["min_subscribers"] == 2
    assert rec["/sava_road"]["ros__parameters"]["min_subscribers"] == 2
    assert rec["/sava_recorder"]["ros__parameters"]["path"] == "/tmp/x"


def test_graph_summary_warns_about_a_run_on_a_stale_road() -> None:
    summary = {
        "mode": "realtime",
        "steps": 2000,
        "sim_time_s": 2.0,
        "wall_s": 2.01,
        "steps_per_s": 995.0,
        "latency_p50_ms": 1.2,
        "latency_p99_ms": 2.5,
        "latency_max_ms": 9.0,
        "deadline_misses": 3,
        "deadline_miss_rate": 0.0015,
        "commands_accepted": 1990,
        "watchdog_timeouts": 0,
        "domain_id": 42,
        "road_stale_steps": 0,
    }
    assert "WARNING" not in format_summary(summary)
    text = format_summary({**summary, "road_stale_steps": 412})
    assert text.splitlines()[1].startswith("WARNING: 412 steps ran on a stale road sample")
