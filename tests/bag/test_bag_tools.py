"""info, export_csv, repair and the ``sava bag`` commands."""

from __future__ import annotations

import csv
import time
from pathlib import Path

import pytest

from sava_ros.bag import format_info, info, repair
from sava_ros.bag.export import csv_name, export_csv
from sava_ros.cli.main import main
from sava_ros.contract import NS_PER_S
from tests.bag.bagdata import DELAY_NS, ENTRIES, PERIOD_NS, SAMPLE_TOPICS, T0_NS, Sample, joint_state, write_samples


def test_info_reports_the_bag(sample_bag: Path) -> None:
    result = info(sample_bag)
    assert result.files == ("sample_0.mcap",)
    assert result.size_bytes == sum(p.stat().st_size for p in sample_bag.iterdir())
    assert (result.storage_id, result.ros_distro, result.compression) == ("mcap", "jazzy", "zstd")
    assert (result.start_ns, result.duration_ns, result.message_count) == (T0_NS, 1199 * PERIOD_NS, 1200)
    assert [(t.name, t.type, t.message_count, t.serialization_format) for t in result.topics] == [
        (t.name, t.type, 300, "cdr") for t in SAMPLE_TOPICS
    ]
    assert result.problems == () and result.error() is None


def test_info_of_a_single_file_and_of_a_split_bag(tmp_path: Path, sample_messages: list[Sample]) -> None:
    bag = write_samples(tmp_path / "s", sample_messages, compression="lz4", split_duration_s=0.5)
    whole = info(bag)
    assert whole.files == ("s_0.mcap", "s_1.mcap", "s_2.mcap") and whole.message_count == 1200
    part = info(bag / "s_1.mcap")  # no metadata.yaml involved: the file's summary answers
    assert part.files == ("s_1.mcap",) and part.message_count == 501 and part.compression == "lz4"
    assert part.start_ns == T0_NS + 501 * PERIOD_NS and part.duration_ns == 500 * PERIOD_NS


def test_format_info_prints_like_ros2_bag_info(sample_bag: Path) -> None:
    text = format_info(info(sample_bag))
    lines = text.splitlines()
    assert lines[0] == ""
    assert lines[1] == "Files:             sample_0.mcap"
    assert lines[2].startswith("Bag size:          ") and lines[2].endswith(" KiB")
    assert lines[3:5] == ["Storage id:        mcap", "ROS Distro:        jazzy"]
    assert lines[5] == "Duration:          1.199000000s"
    start = time.localtime(T0_NS // NS_PER_S)
    assert lines[6] == f"Start:             {time.strftime('%b', start)} {start.tm_mday:2d} {start.tm_year} " + (
        f"{time.strftime('%H:%M:%S', start)}.000000000 ({T0_NS // NS_PER_S}.000000000)"
    )
    assert lines[7].startswith("End:               ") and lines[7].endswith(f"({T0_NS // NS_PER_S + 1}.199000000)")
    assert lines[8] == "Messages:          1200"
    assert lines[9] == (
        "Topic information: Topic: /sava/state | Type: sensor_msgs/msg/JointState | Count: 300 | "
        "Serialization Format: cdr"
    )
    assert lines[10].startswith(" " * 19 + "Topic: /clock | Type: rosgraph_msgs/msg/Clock | Count: 300")
    assert "Compression:       zstd (MCAP chunks)" in lines


def test_export_joint_state_columns_and_values(sample_bag: Path, tmp_path: Path) -> None:
    files = export_csv(sample_bag, tmp_path / "csv")
    assert sorted(p.name for p in files) == sorted(csv_name(t.name) for t in SAMPLE_TOPICS)
    with open(tmp_path / "csv" / "sava_state.csv", newline="") as f:
        rows = list(csv.reader(f))
    header = ["t", "log_time_ns", "publish_time_ns"] + [
        f"{e}.{k}" for e in ENTRIES for k in ("position", "velocity", "effort")
    ]
    assert rows[0] == header
    assert len(rows) == 301
    i = 8  # third /sava/state message is sample 8
    want = joint_state(i)
    log = T0_NS + i * PERIOD_NS
    row = dict(zip(header, rows[3], strict=True))
    assert int(row["log_time_ns"]) == log and int(row["publish_time_ns"]) == log - DELAY_NS
    assert float(row["t"]) == log / NS_PER_S
    for k, entry in enumerate(ENTRIES):
        assert float(row[f"{entry}.position"]) == want.position[k]  # repr round-trips exactly
        assert float(row[f"{entry}.velocity"]) == want.velocity[k]
        assert float(row[f"{entry}.effort"]) == want.effort[k]


def test_export_flattens_other_types(sample_bag: Path, tmp_path: Path) -> None:
    export_csv(sample_bag, tmp_path / "csv")
    with open(tmp_path / "csv" / "diagnostics.csv", newline="") as f:
        diag = list(csv.DictReader(f))
    assert diag[0]["status[0].name"] == "plant" and diag[0]["status[0].values[0].key"] == "rate"
    assert diag[1]["status[0].message"] == "tick 6" and diag[1]["header.stamp.nanosec"] == str(6 * PERIOD_NS)
    with open(tmp_path / "csv" / "clock.csv", newline="") as f:
        clock = list(csv.DictReader(f))
    assert list(clock[0]) == ["t", "log_time_ns", "publish_time_ns", "clock.sec", "clock.nanosec"]
    assert float(clock[2]["t"]) == (T0_NS + 9 * PERIOD_NS) / NS_PER_S  # samples 1, 5, 9 are clocks
    with open(tmp_path / "csv" / "sava_estop.csv", newline="") as f:
        assert [r["data"] for r in csv.DictReader(f)][:3] == ["1", "0", "1"]


def test_repair_of_a_sound_bag_changes_nothing(sample_bag: Path) -> None:
    before = {p.name: p.read_bytes() for p in sample_bag.iterdir()}
    report = repair(sample_bag)
    assert not report.changed and report.message_count == 1200
    assert {p.name: p.read_bytes() for p in sample_bag.iterdir()} == before


def test_repair_rebuilds_missing_metadata_without_rewriting(tmp_path: Path, sample_messages: list[Sample]) -> None:
    bag = write_samples(tmp_path / "r", sample_messages, split_duration_s=0.5)
    expected = (bag / "metadata.yaml").read_text()
    (bag / "metadata.yaml").unlink()
    report = repair(bag)
    assert report.metadata_written and not any(f.rewritten for f in report.files)
    assert (bag / "metadata.yaml").read_text() == expected


def test_cli_info_export_repair(sample_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bag", "info", str(sample_bag)]) == 0
    out = capsys.readouterr().out
    assert "Messages:          1200" in out and "Storage id:        mcap" in out
    assert main(["bag", "export", str(sample_bag), "--csv", str(tmp_path / "out")]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 4 and (tmp_path / "out" / "sava_state.csv").is_file()
    assert main(["bag", "repair", str(sample_bag)]) == 0
    assert "nothing to repair" in capsys.readouterr().out


def test_cli_reports_damage_in_one_line_with_exit_2(
    sample_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = (sample_bag / "sample_0.mcap").read_bytes()
    (sample_bag / "sample_0.mcap").write_bytes(data[: len(data) // 2])
    (sample_bag / "metadata.yaml").unlink()
    assert main(["bag", "info", str(sample_bag)]) == 2
    captured = capsys.readouterr()
    assert "Problems:" in captured.out
    (line,) = captured.err.splitlines()
    assert line.startswith("sava bag: error: bag ") and "sava bag repair" in line

    assert main(["bag", "export", str(sample_bag), "--csv", str(tmp_path / "half")]) == 2
    assert "sava bag repair" in capsys.readouterr().err
    with open(tmp_path / "half" / "sava_state.csv") as f:
        exported = sum(1 for _ in f) - 1
    assert 0 < exported < 300  # the readable half was exported before the error

    assert main(["bag", "repair", str(sample_bag)]) == 0
    assert "rewritten" in capsys.readouterr().out
    assert main(["bag", "info", str(sample_bag)]) == 0
    assert f"Count: {exported}" in capsys.readouterr().out

    assert main(["bag", "info", str(tmp_path / "nothing")]) == 2
    assert "does not exist" in capsys.readouterr().err
