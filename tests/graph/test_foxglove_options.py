"""``sava graph --foxglove``: the option, the live view's place in the params file and the start order, and
the one-line errors for a bad address or a port in use (no ROS needed)."""

from __future__ import annotations

import argparse
import dataclasses
import socket

import pytest

from sava_ros.cli.graph import DEFAULT_FOXGLOVE, foxglove_from_arg, register
from sava_ros.cli.main import main as sava
from sava_ros.contract import ALL_TOPICS
from sava_ros.errors import GraphError, ParameterError, SavaError
from sava_ros.graph.runner import (
    GraphConfig,
    check_port_free,
    node_order,
    params_document,
    run_graph,
    with_rt_preset,
)
from sava_ros.models.params import PlantParams
from sava_ros.runconfig import (
    ControllerRunConfig,
    FoxgloveRunConfig,
    PlantRunConfig,
    RecorderRunConfig,
    RoadRunConfig,
    unknown_parameter,
)


def config(*, recorder: bool, foxglove: FoxgloveRunConfig | None) -> GraphConfig:
    return GraphConfig(
        params=PlantParams(),
        plant=PlantRunConfig(),
        controller=ControllerRunConfig(),
        road=RoadRunConfig(),
        recorder=RecorderRunConfig(path="/tmp/x") if recorder else None,
        foxglove=foxglove,
    )


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    return parser.parse_args(["graph", *argv])


def test_the_option_takes_host_and_port_with_the_foxglove_default() -> None:
    assert parse().foxglove is None
    assert parse("--foxglove").foxglove == DEFAULT_FOXGLOVE == "127.0.0.1:8765"
    assert foxglove_from_arg(DEFAULT_FOXGLOVE) == FoxgloveRunConfig()
    assert foxglove_from_arg("0.0.0.0:9000") == FoxgloveRunConfig(host="0.0.0.0", port=9000)
    assert foxglove_from_arg("9001") == FoxgloveRunConfig(port=9001)
    assert foxglove_from_arg("[::1]:9002") == FoxgloveRunConfig(host="::1", port=9002)
    assert FoxgloveRunConfig(host="::1", port=9002).url() == "ws://[::1]:9002"
    for bad in ("host:http", "host:70000", "x"):
        with pytest.raises(SavaError, match="HOST:PORT"):
            foxglove_from_arg(bad)


def test_the_node_serves_every_contract_topic_unless_told_and_refuses_others() -> None:
    assert FoxgloveRunConfig().served_topics == tuple(t.name for t in ALL_TOPICS)
    assert FoxgloveRunConfig(topics=("/sava/state",)).served_topics == ("/sava/state",)
    with pytest.raises(ParameterError, match="not a topic of the contract"):
        FoxgloveRunConfig(topics=("/sava/stat",))
    with pytest.raises(ParameterError, match="port"):
        FoxgloveRunConfig(port=70000)
    err = unknown_parameter(["prot"], declared=["port"])
    assert err is not None and "did you mean 'port'" in str(err)


def test_the_live_view_starts_first_and_the_publishers_wait_for_it_at_the_start() -> None:
    cfg = config(recorder=True, foxglove=FoxgloveRunConfig(port=9100))
    assert node_order(cfg) == ["foxglove", "recorder", "road", "controller", "plant"]
    doc = params_document(cfg)
    assert doc["/sava_foxglove"]["ros__parameters"]["port"] == 9100
    # state: controller, recorder, view; command: plant, recorder, view; road: plant, recorder, view
    assert doc["/sava_plant"]["ros__parameters"]["min_state_subscribers"] == 3
    assert doc["/sava_controller"]["ros__parameters"]["min_subscribers"] == 3
    assert doc["/sava_road"]["ros__parameters"]["min_subscribers"] == 3
    alone = params_document(config(recorder=False, foxglove=FoxgloveRunConfig()))
    assert alone["/sava_plant"]["ros__parameters"]["min_state_subscribers"] == 2
    assert "/sava_foxglove" not in params_document(config(recorder=True, foxglove=None))
    rt = with_rt_preset(dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, mode="realtime")))
    assert rt.foxglove is not None and rt.foxglove.rt.priority == 0 and rt.foxglove.rt.cpus == rt.road.rt.cpus


def test_a_port_in_use_is_one_clear_error_before_any_node_starts(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(GraphError, match="port is in use"):
            check_port_free("127.0.0.1", port)
        with pytest.raises(GraphError, match="in use"):  # the runner checks before it starts anything
            run_graph(config(recorder=False, foxglove=FoxgloveRunConfig(port=port)))
        code = sava(["graph", "--duration", "0.1", "--foxglove", f"127.0.0.1:{port}", "--quiet"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len([ln for ln in err if "in use" in ln]) == 1 and "Traceback" not in "\n".join(err)
    with pytest.raises(GraphError, match="address of this machine"):
        check_port_free("192.0.2.1", 8765)  # TEST-NET-1: never an address of this machine
    check_port_free("127.0.0.1", 0)  # any free port: nothing to check
