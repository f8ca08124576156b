"""The pure side of ``sava topic`` and ``sava monitor``: decoding, echo text, CSV rows, rates, the table.

Payloads are real CDR from rclpy's serializer (tests may import rclpy; sava_ros.introspect may not).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from sava_ros.bag import BagWriter, export_csv
from sava_ros.contract import DIAGNOSTICS, STATE
from sava_ros.errors import GraphError
from sava_ros.introspect.decode import MessageDecoder, supported_types
from sava_ros.introspect.echo import CsvRows, reference_yaml, to_plain, to_yaml
from sava_ros.introspect.monitor import MonitorModel, parse_text, render_rich, render_text
from sava_ros.introspect.rate import RateWindow

JS = "sensor_msgs/msg/JointState"
DA = "diagnostic_msgs/msg/DiagnosticArray"


def joint_state(stamp_ns: int = 1_500_000_123, *, effort: bool = True) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.name = ["seat", "sava_seat"]
    msg.position = [1e-5, -0.25]
    msg.velocity = [float("nan"), 3.0]
    msg.effort = [1e300, -2.5e-7] if effort else []
    return msg


def diag(stamp_ns: int, name: str, level: bytes, message: str, values: dict[str, str]) -> DiagnosticArray:
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id="sava_ros")
    status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    arr.status = [status]
    return arr


def decoded(type_name: str, msg: object) -> object:
    return MessageDecoder()(type_name, serialize_message(msg))


# ------------------------------------------------------------------------------------------- echo


def test_echo_prints_what_ros2_topic_echo_prints() -> None:
    # ros2 topic echo's text for this message (rosidl_runtime_py.message_to_yaml: PyYAML block style)
    assert to_yaml(decoded(JS, joint_state())) == (
        "header:\n  stamp:\n    sec: 1\n    nanosec: 500000123\n  frame_id: ''\n"
        "name:\n- seat\n- sava_seat\n"
        "position:\n- 1.0e-05\n- -0.25\n"
        "velocity:\n- .nan\n- 3.0\n"
        "effort:\n- 1.0e+300\n- -2.5e-07\n---"
    )


@pytest.mark.parametrize(
    ("type_name", "msg"),
    [
        (JS, joint_state()),
        (JS, joint_state(effort=False)),
        (DA, diag(7, "sava/plant", b"\x01", "road stale: 3 s", {"yes": "true", "n": "12", "": "a: b", "x": ""})),
        (DA, DiagnosticArray()),
        ("rosgraph_msgs/msg/Clock", Clock()),
        ("std_msgs/msg/Bool", Bool(data=True)),
    ],
)
def test_echo_text_is_pyyamls_dump_and_reads_back(type_name: str, msg: object) -> None:
    m = decoded(type_name, msg)
    text = to_yaml(m)
    assert text == reference_yaml(to_plain(m)) + "---"
    assert yaml.safe_load(text.removesuffix("---")) == to_plain(m) or type_name == JS  # NaN != NaN


def test_csv_rows_have_the_bag_exports_columns_and_cells(tmp_path: Path) -> None:
    msgs = [joint_state(1_000_000 * (k + 1)) for k in range(3)]
    with BagWriter(tmp_path / "bag") as w:
        w.add_topic(STATE.name, JS, STATE.qos)
        for k, msg in enumerate(msgs):
            w.write(STATE.name, serialize_message(msg), log_time_ns=100 + k, publish_time_ns=50 + k)
    (path,) = export_csv(tmp_path / "bag", tmp_path / "csv")
    exported = path.read_text()
    rows = CsvRows(JS)
    echoed = [rows.text(decoded(JS, m), log_time_ns=100 + k, publish_time_ns=50 + k) for k, m in enumerate(msgs)]
    assert "\n".join(echoed) + "\n" == exported  # one header, then the rows, cell for cell
    header = exported.splitlines()[0].split(",")
    assert header[:5] == ["t", "log_time_ns", "publish_time_ns", "seat.position", "seat.velocity"]


def test_csv_starts_a_new_header_when_the_columns_change() -> None:
    rows = CsvRows(JS)
    first = rows.text(decoded(JS, joint_state()), log_time_ns=1, publish_time_ns=1).splitlines()
    again = rows.text(decoded(JS, joint_state()), log_time_ns=2, publish_time_ns=2).splitlines()
    other = rows.text(decoded(JS, joint_state(effort=False)), log_time_ns=3, publish_time_ns=3).splitlines()
    assert len(first) == 2 and len(again) == 1 and len(other) == 2
    assert "seat.effort" in first[0] and "seat.effort" not in other[0]
    assert next(csv.reader([again[0]]))[3] == repr(1e-5)  # exact doubles


def test_csv_of_other_types_flattens_the_fields() -> None:
    text = CsvRows(DA).text(
        decoded(DA, diag(5, "sava/plant", b"\x02", "x, y", {"steps": "10"})), log_time_ns=9, publish_time_ns=8
    )
    header, row = csv.reader(text.splitlines())
    assert header[:3] == ["t", "log_time_ns", "publish_time_ns"]
    cells = dict(zip(header, row, strict=True))
    assert cells["status[0].message"] == "x, y" and cells["status[0].values[0].value"] == "10"
    assert cells["t"] == repr(5e-9)


def test_an_unsupported_type_is_one_clear_error() -> None:
    assert {JS, DA} <= set(supported_types())
    with pytest.raises(GraphError, match="cannot decode geometry_msgs/msg/Twist: it ships schemas for"):
        MessageDecoder()("geometry_msgs/msg/Twist", b"")
    with pytest.raises(GraphError, match="sensor_msgs/msg/JointState"):  # the message lists what it can
        MessageDecoder().require("geometry_msgs/msg/Twist")
    MessageDecoder().require(JS)


# ------------------------------------------------------------------------------------------- rates


def test_rate_statistics_are_ros2_topic_hzs() -> None:
    w = RateWindow(10)
    times = [0, 1_000_000, 3_000_000, 4_000_000]  # intervals 1, 2, 1 ms
    for t in times:
        w.add(t)
    s = w.stats()
    assert s is not None
    mean = 4e-3 / 3
    assert s.rate_hz == pytest.approx(1 / mean)
    assert (s.min_s, s.max_s, s.window) == (pytest.approx(1e-3), pytest.approx(2e-3), 4)
    assert s.std_s == pytest.approx(math.sqrt(((1e-3 - mean) ** 2 * 2 + (2e-3 - mean) ** 2) / 3))
    assert s.format() == "average rate: 750.000\n\tmin: 0.001s max: 0.002s std dev: 0.00047s window: 4"


def test_rate_window_keeps_the_last_intervals_only() -> None:
    w = RateWindow(3)
    assert w.stats() is None
    for k in range(100):  # 10 ms intervals, then 1 ms ones
        w.add(k * 10_000_000 if k < 90 else 890_000_000 + (k - 89) * 1_000_000)
    s = w.stats()
    assert s is not None and s.window == 4 and s.rate_hz == pytest.approx(1000.0)
    with pytest.raises(ValueError):
        RateWindow(0)


def test_rate_over_a_span_forgets_old_messages() -> None:
    w = RateWindow(10_000, span_s=2.0)
    for t in np.arange(0, 5_000_000_000, 2_000_000):  # 500 Hz for 5 s
        w.add(int(t))
    s = w.stats(now_ns=5_000_000_000)
    assert s is not None and s.rate_hz == pytest.approx(500.0) and s.window == 1000
    assert w.stats(now_ns=10_000_000_000) is None  # a stalled topic has no rate
    assert w.count == 2500


# ------------------------------------------------------------------------------------------ monitor


def model_with_a_run() -> MonitorModel:
    m = MonitorModel(domain_id=42, started_ns=0)
    for k in range(3001):  # /sava/state at 1 kHz for 3 s
        m.on_message(STATE.name, k * 1_000_000)
    values = {"steps": "3000", "latency_p50_ms": "0.41", "latency_p99_ms": "0.93", "deadline_misses": "2",
              "watchdog_timeouts": "0", "guard_state": "ok", "mode": "realtime"}  # fmt: skip
    m.on_diagnostics(decoded(DA, diag(0, "sava/plant", b"\x00", "running", values)), 2_500_000_000)
    m.on_diagnostics(decoded(DA, diag(0, "sava/controller", b"\x01", "state stale", {"commands": "7"})), 1)
    return m


def test_monitor_rows_come_from_the_diagnostics_and_the_rates() -> None:
    m = model_with_a_run()
    snap = m.snapshot(3_000_000_000, nodes=["/sava_plant", "/sava_road"], topics=[(STATE.name, JS), ("/x", JS)])
    plant = snap.node("/sava_plant")
    assert (plant.level, plant.message, plant.cells) == ("OK", "running", ("0.41", "0.93", "2", "0", "ok"))
    assert plant.extra == "steps=3000"
    road = snap.node("/sava_road")
    assert (road.level, road.message, road.cells) == ("-", "(no /diagnostics heard)", ("",) * 5)
    controller = snap.node("/sava_controller")  # its status was heard, the node is not in the graph now
    assert controller.level == "GONE" and "last: WARN state stale" in controller.message
    state = next(t for t in snap.topics if t.topic == STATE.name)
    assert state.rate_hz == pytest.approx(1000.0) and state.received == 3001
    assert next(t for t in snap.topics if t.topic == "/x").rate_hz is None


def test_monitor_marks_stale_statuses_and_nodes_that_left() -> None:
    m = model_with_a_run()
    m.snapshot(3_000_000_000, nodes=["/sava_plant", "/sava_road"], topics=[])
    snap = m.snapshot(10_000_000_000, nodes=["/sava_plant"], topics=[])
    assert snap.node("/sava_plant").level == "STALE" and "no /diagnostics for 8 s" in snap.node("/sava_plant").message
    assert (snap.node("/sava_road").level, snap.node("/sava_road").message) == ("GONE", "left the graph")


def test_plain_text_snapshot_reads_back() -> None:
    snap = model_with_a_run().snapshot(3_000_000_000, nodes=["/sava_plant", "/sava_road"], topics=[(STATE.name, JS)])
    text = render_text(snap)
    assert text.startswith("sava monitor: DDS domain 42, 3.0 s after start (wall clock 3.000 s)")
    topics, nodes = parse_text(text)
    assert topics[STATE.name] == [STATE.name, JS, "1000.0", "3001"]
    assert nodes["/sava_plant"] == ["/sava_plant", "OK", "running", "0.41", "0.93", "2", "0", "ok", "steps=3000"]
    assert nodes["/sava_road"][1:] == ["-", "(no /diagnostics heard)", "-", "-", "-", "-", "-", "-"]
    assert DIAGNOSTICS.name not in topics


def test_rich_table_has_every_row() -> None:
    from rich.console import Console

    snap = model_with_a_run().snapshot(3_000_000_000, nodes=["/sava_plant"], topics=[(STATE.name, JS)])
    console = Console(record=True, width=200)
    console.print(render_rich(snap))
    out = console.export_text()
    assert "/sava/state" in out and "1000.0" in out and "/sava_plant" in out and "0.93" in out


def test_cli_refuses_bad_options_before_joining_any_domain(capsys: pytest.CaptureFixture[str]) -> None:
    from sava_ros.cli.main import main as sava

    with pytest.raises(SystemExit) as exit_info:
        sava(["topic", "list", "--domain", "300"])
    assert exit_info.value.code == 2 and "DDS domain id 300 is outside 0-232" in capsys.readouterr().err
    assert sava(["topic", "hz", "/sava/state", "--window", "0"]) == 2
    assert capsys.readouterr().err.strip() == (
        "sava topic: error: --window: must be at least 1 message interval, got 0"
    )


def test_default_domain_is_the_shells(monkeypatch: pytest.MonkeyPatch) -> None:
    from sava_ros.cli.topic import default_domain

    monkeypatch.setenv("ROS_DOMAIN_ID", "42")
    assert default_domain() == 42
    monkeypatch.delenv("ROS_DOMAIN_ID")
    assert default_domain() == 0
