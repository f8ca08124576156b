"""config/foxglove_layout.json reads real topics and fields of the contract: every message path of its panels
is evaluated, with Foxglove's message path syntax, on real messages (encoded as the nodes encode them, decoded
with the checked-in ``ros2msg`` schema as Foxglove decodes them), and each plotted JointState index holds the
entry its label names, in the default (lumped) model's layout."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from sava_ros.bag.cdr import JointStateCodec
from sava_ros.bag.msgdefs import load_schema
from sava_ros.contract import (
    DIAGNOSTICS,
    JOINT_STATE,
    PLANT_STATUS,
    STATE,
    TOPICS_BY_NAME,
    VALVE_CMD,
    JointArrays,
    pack_command,
    pack_state,
)
from sava_ros.models.params import PlantParams
from sava_ros.sim.loops import PlantLoop

LAYOUT = Path(__file__).resolve().parent.parent / "config" / "foxglove_layout.json"
#: One step of Foxglove's message path syntax: ``.field``, ``[index]``, ``[:]``, ``{field=="text"}``.
_STEP = re.compile(r'\.(\w+)|\[(\d+)\]|\[:\]|\{(\w+)=="([^"]*)"\}')
#: Panels whose ``paths`` are message paths, and the one that shows a topic.
PATH_PANELS = ("Plot", "StateTransitions")


def decode(type_name: str, data: bytes) -> Any:
    schema = load_schema(type_name)
    return generate_dynamic(schema.type, schema.text)[schema.type](data)


def joint_state(m: JointArrays) -> bytes:
    codec = JointStateCodec(m.names, len(m.position), len(m.velocity), len(m.effort))
    codec.position[:], codec.velocity[:], codec.effort[:] = m.position, m.velocity, m.effort
    return codec.encode(m.stamp_ns)


def example_messages() -> dict[str, Any]:
    """One decoded message per topic the layout reads, with the values the nodes publish."""
    p = PlantParams()
    x = np.linspace(0.01, 0.1, 10)  # any state: the layout reads entry positions, not values
    state = pack_state(p, x, (0.0, 0.0), 1)
    command = pack_command(np.array([5e-6, 8e-6]), 1)
    loop = PlantLoop(p, mode="lockstep", duration=1.0, command_timeout=0.005)
    _level, message, values = loop.report(0.0, 0.0, started=True)
    diag = load_schema(DIAGNOSTICS.type)
    status = {
        "level": 0,
        "name": PLANT_STATUS,
        "message": message,
        "hardware_id": "sava_ros",
        "values": [{"key": k, "value": str(v)} for k, v in values.items()],
    }
    array = {"header": {"stamp": {"sec": 0, "nanosec": 1}, "frame_id": ""}, "status": [status]}
    diag_bytes = serialize_dynamic(diag.type, diag.text)[diag.type](array)
    return {
        STATE.name: decode(JOINT_STATE, joint_state(state)),
        VALVE_CMD.name: decode(JOINT_STATE, joint_state(command)),
        DIAGNOSTICS.name: decode(DIAGNOSTICS.type, diag_bytes),
    }


def split_path(path: str) -> tuple[str, str]:
    """``/sava/state.effort[0]`` -> (``/sava/state``, ``.effort[0]``): the longest contract topic it starts with."""
    topic = max((t for t in TOPICS_BY_NAME if path == t or path.startswith((f"{t}.", f"{t}["))), key=len, default="")
    assert topic, f"{path}: names no topic of the contract"
    return topic, path[len(topic) :]


def evaluate(message: Any, rest: str) -> list[tuple[Any, Any]]:
    """Foxglove's message path ``rest`` on ``message``: every (value, the JointState index it came from)."""
    items: list[tuple[Any, Any]] = [(message, None)]
    pos = 0
    while pos < len(rest):
        step = _STEP.match(rest, pos)
        assert step is not None, f"{rest!r}: not a message path step at {rest[pos:]!r}"
        field, index, key, text = step.groups()
        out = []
        for value, idx in items:
            if field is not None:
                assert hasattr(value, field), f"{rest}: no field {field!r} in {type(value).__name__}"
                out.append((getattr(value, field), idx))
            elif index is not None:
                k = int(index)
                assert k < len(value), f"{rest}: index {k} past the {len(value)} entries"
                out.append((value[k], k))
            elif key is not None:
                out += [(v, idx) for v in [value] if str(getattr(v, key)) == text]
            else:  # [:]
                out += [(v, idx) for v in value]
        items = out
        pos = step.end()
    return items


def layout_paths() -> list[tuple[str, str, str]]:
    """(panel, message path, label) of every panel of the layout."""
    doc = json.loads(LAYOUT.read_text())
    out = []
    for panel_id, config in doc["configById"].items():
        kind = panel_id.split("!")[0]
        if kind in PATH_PANELS:
            out += [(panel_id, p["value"], p.get("label", "")) for p in config["paths"]]
        elif kind == "RawMessages":
            out.append((panel_id, config["topicPath"], ""))
    return out


def panel_ids(tree: Any) -> list[str]:
    return [tree] if isinstance(tree, str) else panel_ids(tree["first"]) + panel_ids(tree["second"])


def test_the_layout_shows_every_panel_it_configures() -> None:
    doc = json.loads(LAYOUT.read_text())
    assert sorted(panel_ids(doc["layout"])) == sorted(doc["configById"])
    kinds = {p.split("!")[0] for p in doc["configById"]}
    assert {"Plot", "StateTransitions", "RawMessages"} <= kinds


@pytest.mark.parametrize(("panel", "path", "label"), layout_paths(), ids=lambda v: str(v))
def test_every_message_path_reads_a_real_field_of_the_contract(panel: str, path: str, label: str) -> None:
    topic, rest = split_path(path)
    messages = example_messages()
    if not rest:  # a panel that shows the whole message of a topic
        assert topic in messages
        return
    assert topic in messages, f"{panel}: {topic} is not a topic the layout test has an example of"
    found = evaluate(messages[topic], rest)
    assert len(found) == 1, f"{panel} {path}: {len(found)} values (expected exactly one)"
    value, index = found[0]
    if TOPICS_BY_NAME[topic].type == JOINT_STATE:
        assert isinstance(value, float)
        entry = messages[topic].name[index]
        assert label.split()[0] == entry, f"{panel} {path}: index {index} is {entry!r}, the label says {label!r}"
    elif panel.startswith("Plot"):
        float(value)  # Foxglove plots a numeric string (diagnostic values are strings) as its number


def test_the_path_evaluator_rejects_what_foxglove_would_not_show() -> None:
    messages = example_messages()
    with pytest.raises(AssertionError):
        evaluate(messages[STATE.name], ".effrt[0]")
    with pytest.raises(AssertionError):
        evaluate(messages[STATE.name], ".position[40]")
    missing = '.status[:]{name=="sava/plant"}.values[:]{key=="no_such_value"}.value'
    assert evaluate(messages[DIAGNOSTICS.name], missing) == []
    with pytest.raises(AssertionError):
        split_path("/sava/stat.effort[0]")
