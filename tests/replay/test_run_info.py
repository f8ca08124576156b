"""The run description the graph stores in a bag's metadata gives analysis the recorded parameters."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from sava_ros.analysis.recorded import recorded_params
from sava_ros.bag import BagWriter
from sava_ros.contract import RUN_INFO_KEY, STATE
from sava_ros.models.params import PlantParams, SeatParams, to_dict


def test_recorded_params_round_trip(tmp_path: Path) -> None:
    params = PlantParams.default("iso").replace(seat=dataclasses.replace(SeatParams(), c_a=410.0))
    info = json.dumps({"params": to_dict(params), "controller": "lyapunov"})
    with BagWriter(tmp_path / "a", custom_data={RUN_INFO_KEY: info}) as w:
        w.add_topic(STATE.name, STATE.type, STATE.qos)
    assert recorded_params(tmp_path / "a") == params
    with BagWriter(tmp_path / "b") as w:  # no description: the caller falls back to the defaults
        w.add_topic(STATE.name, STATE.type, STATE.qos)
    assert recorded_params(tmp_path / "b") is None
    with BagWriter(tmp_path / "c", custom_data={RUN_INFO_KEY: "{not json"}) as w:
        w.add_topic(STATE.name, STATE.type, STATE.qos)
    assert recorded_params(tmp_path / "c") is None
