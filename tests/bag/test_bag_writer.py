"""BagWriter output: exact round trips, the rosbag2 layout, MCAP validity, splitting, compression."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from sava_ros.bag import BagWriteError, BagWriter, load_schema, open_bag
from sava_ros.bag.metadata import REQUIRED_KEYS, qos_profile
from sava_ros.contract import CONTROL_QOS, ESTOP_QOS, STATE
from sava_ros.errors import ParameterError
from tests.bag.bagdata import DELAY_NS, PERIOD_NS, SAMPLE_TOPICS, T0_NS, Sample, as_tuples, samples, write_samples


def mcap_files(bag: Path) -> list[Path]:
    return sorted(bag.glob("*.mcap"))


def load_metadata(bag: Path) -> dict:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_round_trip_is_exact(tmp_path: Path, sample_messages: list[Sample], compression: str) -> None:
    bag = write_samples(tmp_path / "b", sample_messages, compression=compression, chunk_size=8192)
    assert as_tuples(open_bag(bag).messages()) == as_tuples(sample_messages)


def test_metadata_yaml_has_every_key_rosbag2_decodes(sample_bag: Path, sample_messages: list[Sample]) -> None:
    meta = load_metadata(sample_bag)
    assert list(meta) == list(REQUIRED_KEYS)
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["ros_distro"] == "jazzy"
    assert meta["compression_format"] == "" and meta["compression_mode"] == ""
    assert meta["message_count"] == len(sample_messages) == 1200
    assert meta["starting_time"] == {"nanoseconds_since_epoch": T0_NS}
    assert meta["duration"] == {"nanoseconds": 1199 * PERIOD_NS}
    assert meta["relative_file_paths"] == ["sample_0.mcap"]
    assert meta["files"] == [
        {
            "path": "sample_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": T0_NS},
            "duration": {"nanoseconds": 1199 * PERIOD_NS},
            "message_count": 1200,
        }
    ]
    assert meta["custom_data"] == {}
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(topics) == {t.name for t in SAMPLE_TOPICS}
    for topic in SAMPLE_TOPICS:
        entry = topics[topic.name]
        assert entry["message_count"] == 300
        md = entry["topic_metadata"]
        assert md["type"] == topic.type
        assert md["serialization_format"] == "cdr"
        assert md["type_description_hash"] == load_schema(topic.type).type_hash
        assert md["type_description_hash"].startswith("RIHS01_") and len(md["type_description_hash"]) == 71
        # version 9: a YAML list of profiles with string enums, not the older string of ints
        assert md["offered_qos_profiles"] == [qos_profile(topic.qos)]
    estop_qos = topics["/sava/estop"]["topic_metadata"]["offered_qos_profiles"][0]
    assert estop_qos["durability"] == "transient_local" and estop_qos["depth"] == ESTOP_QOS.depth


def test_mcap_library_validates_crcs_summary_and_indexes(sample_bag: Path) -> None:
    (path,) = mcap_files(sample_bag)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 1200
        assert summary.statistics.message_start_time == T0_NS
        assert summary.statistics.message_end_time == T0_NS + 1199 * PERIOD_NS
        assert sorted(summary.statistics.channel_message_counts.values()) == [300] * 4
        assert summary.chunk_indexes and all(ci.message_index_offsets for ci in summary.chunk_indexes)
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {t.type for t in SAMPLE_TOPICS}
        for name, schema in schemas.items():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == load_schema(name).text
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert (
                channel.metadata["topic_type_hash"] == load_schema(schemas_by_id(summary)[channel.schema_id]).type_hash
            )
            assert isinstance(yaml.safe_load(channel.metadata["offered_qos_profiles"]), list)
        (record,) = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert yaml.safe_load(record.metadata["serialized_metadata"]) == load_metadata(sample_bag)
        times = [(m.log_time, m.publish_time) for _, _, m in reader.iter_messages(log_time_order=False)]
    assert times == [(T0_NS + i * PERIOD_NS, T0_NS + i * PERIOD_NS - DELAY_NS) for i in range(1200)]


def schemas_by_id(summary) -> dict[int, str]:  # type: ignore[no-untyped-def]
    return {sid: s.name for sid, s in summary.schemas.items()}


def test_split_by_size_lists_every_file(tmp_path: Path, sample_messages: list[Sample]) -> None:
    bag = write_samples(tmp_path / "s", sample_messages, compression="none", chunk_size=4096, split_size_bytes=16384)
    files = mcap_files(bag)
    assert len(files) >= 5
    meta = load_metadata(bag)
    names = [f"s_{i}.mcap" for i in range(len(files))]
    assert meta["relative_file_paths"] == names == [f.name for f in sorted(files, key=lambda p: int(p.stem[2:]))]
    assert [f["path"] for f in meta["files"]] == names
    assert sum(f["message_count"] for f in meta["files"]) == 1200
    assert meta["files"][0]["starting_time"]["nanoseconds_since_epoch"] == T0_NS
    for i, f in enumerate(files):
        with open(f, "rb") as fh:
            summary = make_reader(fh, validate_crcs=True).get_summary()
            assert summary is not None and len(summary.channels) == 4  # topics re-declared in each file
        if i < len(files) - 1:  # a file is closed once it reached the limit, one chunk late at most
            assert f.stat().st_size >= 16384
    assert as_tuples(open_bag(bag).messages()) == as_tuples(sample_messages)


def test_split_by_duration_starts_a_file_per_interval(tmp_path: Path, sample_messages: list[Sample]) -> None:
    bag = write_samples(tmp_path / "d", sample_messages, split_duration_s=0.25)
    meta = load_metadata(bag)
    # 1200 ms of messages, a new file when a message is more than 250 ms past the file's first
    assert [f["message_count"] for f in meta["files"]] == [251, 251, 251, 251, 196]
    assert [f["duration"]["nanoseconds"] for f in meta["files"]] == [250 * PERIOD_NS] * 4 + [195 * PERIOD_NS]
    assert as_tuples(open_bag(bag).messages()) == as_tuples(sample_messages)


def test_chunk_interval_bounds_the_span_of_each_chunk(tmp_path: Path, sample_messages: list[Sample]) -> None:
    bag = write_samples(tmp_path / "c", sample_messages, chunk_interval_s=0.1)
    with open(mcap_files(bag)[0], "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    spans = [c.message_end_time - c.message_start_time for c in chunks]
    assert len(chunks) == 12
    assert max(spans) == 100 * PERIOD_NS


def test_compression_shrinks_and_none_stores_raw(tmp_path: Path, sample_messages: list[Sample]) -> None:
    sizes = {
        c: mcap_files(write_samples(tmp_path / c, sample_messages, compression=c))[0].stat().st_size
        for c in ("none", "zstd", "lz4")
    }
    raw = sum(len(s.data) for s in sample_messages)
    assert sizes["none"] > raw
    assert sizes["zstd"] < sizes["none"] / 2
    assert sizes["lz4"] < sizes["none"]
    for c, codec in (("none", ""), ("lz4", "lz4")):
        with open(mcap_files(tmp_path / c)[0], "rb") as f:
            assert {ci.compression for ci in make_reader(f).get_summary().chunk_indexes} == {codec}


def test_writer_accepts_bytearray_and_memoryview(tmp_path: Path, sample_messages: list[Sample]) -> None:
    first = sample_messages[0]
    with BagWriter(tmp_path / "v") as w:
        w.add_topic(STATE.name, STATE.type, STATE.qos)
        buf = bytearray(first.data)
        w.write(STATE.name, buf, log_time_ns=1, publish_time_ns=0)
        buf[:] = bytes(len(buf))  # the writer must have copied it
        w.write(STATE.name, memoryview(first.data), log_time_ns=2, publish_time_ns=1)
    assert [m.data for m in open_bag(tmp_path / "v").messages()] == [first.data, first.data]


def test_concurrent_writers_lose_nothing(tmp_path: Path) -> None:
    items = samples(400)
    with BagWriter(tmp_path / "t", chunk_size=2048) as w:
        for topic in SAMPLE_TOPICS:
            w.add_topic(topic.name, topic.type, topic.qos)

        def run(part: list[Sample]) -> None:
            for s in part:
                w.write(s.topic, s.data, log_time_ns=s.log_time_ns, publish_time_ns=s.publish_time_ns)

        threads = [threading.Thread(target=run, args=(items[k::4],)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    got = sorted(as_tuples(open_bag(tmp_path / "t").messages()), key=lambda m: m[3])
    assert got == as_tuples(items)


def test_empty_bag_is_valid(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "e") as w:
        w.add_topic(STATE.name, STATE.type, CONTROL_QOS)
    meta = load_metadata(tmp_path / "e")
    assert meta["message_count"] == 0 and meta["topics_with_message_count"][0]["message_count"] == 0
    assert list(open_bag(tmp_path / "e").messages()) == []


def test_writer_refuses_misuse(tmp_path: Path, sample_messages: list[Sample]) -> None:
    data = sample_messages[0].data
    w = BagWriter(tmp_path / "m")
    w.add_topic(STATE.name, STATE.type, STATE.qos)
    w.add_topic(STATE.name, STATE.type, STATE.qos)  # repeating is harmless
    with pytest.raises(BagWriteError, match="was not added"):
        w.write("/nope", data, log_time_ns=1, publish_time_ns=1)
    with pytest.raises(BagWriteError, match="already recorded"):
        w.add_topic(STATE.name, "std_msgs/msg/Bool", STATE.qos)
    with pytest.raises(BagWriteError, match="non-negative"):
        w.write(STATE.name, data, log_time_ns=-1, publish_time_ns=1)
    with pytest.raises(BagWriteError, match="non-negative integer"):
        w.write(STATE.name, data, log_time_ns=1.5, publish_time_ns=1)  # type: ignore[arg-type]
    w.write(STATE.name, data, log_time_ns=np.int64(7), publish_time_ns=np.uint64(6))  # numpy ints are fine
    with pytest.raises(LookupError, match="no checked-in schema"):
        w.add_topic("/img", "sensor_msgs/msg/Image", STATE.qos)
    w.close()
    w.close()  # idempotent
    assert [(m.log_time_ns, m.publish_time_ns) for m in open_bag(tmp_path / "m").messages()] == [(7, 6)]
    with pytest.raises(BagWriteError, match="closed"):
        w.write(STATE.name, data, log_time_ns=1, publish_time_ns=1)
    with pytest.raises(BagWriteError, match="already exists"):
        BagWriter(tmp_path / "m")


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("compression", "gzip"),
        ("chunk_size", 0),
        ("split_size_bytes", 100),
        ("split_duration_s", 0.0),
        ("chunk_interval_s", -1.0),
    ],
)
def test_writer_rejects_bad_options(tmp_path: Path, option: str, value: object) -> None:
    with pytest.raises(ParameterError, match=option):
        BagWriter(tmp_path / "o", **{option: value})
    assert not (tmp_path / "o").exists()


def test_bytes_on_disk_follows_the_files_as_they_grow(tmp_path: Path, sample_messages: list[Sample]) -> None:
    """What the recorder reports as its bag's size (``bag_mb`` on /diagnostics)."""
    with BagWriter(tmp_path / "b", compression="none", chunk_size=4096, split_size_bytes=16384) as w:
        for topic in SAMPLE_TOPICS:
            w.add_topic(topic.name, topic.type, topic.qos)
        sizes = []
        for m in sample_messages:
            w.write(m.topic, m.data, log_time_ns=m.log_time_ns, publish_time_ns=m.publish_time_ns)
            sizes.append(w.bytes_on_disk)
        assert sizes == sorted(sizes) and sizes[-1] == sum(p.stat().st_size for p in w.files) > 16384
