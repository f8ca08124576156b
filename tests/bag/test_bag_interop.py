"""Other tools read our bags, and we read theirs: rosbags (AnyReader, rosbag2 Writer) and rclpy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from sava_ros.bag import open_bag
from sava_ros.contract import NS_PER_S
from tests.bag.bagdata import ENTRIES, SAMPLE_TOPICS, T0_NS, Sample, as_tuples, joint_state, samples, write_samples

WRITER_VARIANTS = [
    {"compression": "none"},
    {"compression": "zstd"},
    {"compression": "lz4"},
    {"compression": "zstd", "chunk_size": 4096, "split_size_bytes": 8192},
    {"compression": "lz4", "split_duration_s": 0.3},
]


@pytest.mark.parametrize("options", WRITER_VARIANTS, ids=lambda o: "-".join(f"{k}={v}" for k, v in o.items()))
def test_rosbags_anyreader_decodes_every_message(tmp_path: Path, sample_messages: list[Sample], options: dict) -> None:
    bag = write_samples(tmp_path / "b", sample_messages, **options)
    # An empty typestore: every type must come from the definitions stored in the bag itself.
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        assert reader.message_count == len(sample_messages)
        assert reader.start_time == T0_NS
        assert {c.topic: c.msgcount for c in reader.connections} == {t.name: 300 for t in SAMPLE_TOPICS}
        assert {c.topic: c.msgtype for c in reader.connections} == {t.name: t.type for t in SAMPLE_TOPICS}
        got = []
        for connection, log_time, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            got.append((connection.topic, bytes(raw), log_time, msg))
    assert [(t, raw, lt) for t, raw, lt, _ in got] == [(s.topic, s.data, s.log_time_ns) for s in sample_messages]
    states = [m for t, _, _, m in got if t == "/sava/state"]
    for i, msg in zip(range(0, 1200, 4), states, strict=True):
        want = joint_state(i)
        assert msg.name == list(ENTRIES)
        assert np.array_equal(msg.position, want.position) and np.array_equal(msg.effort, want.effort)
        assert msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec == T0_NS + i * 1_000_000


def test_rosbags_reads_offered_qos_and_type_hash(sample_bag: Path) -> None:
    with AnyReader([sample_bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        by_topic = {c.topic: c for c in reader.connections}
    estop = by_topic["/sava/estop"].ext.offered_qos_profiles[0]
    assert estop.durability == QosDurability.TRANSIENT_LOCAL and estop.depth == 1
    assert estop.reliability == QosReliability.RELIABLE and estop.history == QosHistory.KEEP_LAST
    state = get_typestore(Stores.ROS2_JAZZY)
    # The hash we store is the one rosidl generated; rosbags computes the same from the definition.
    assert by_topic["/sava/state"].digest == state.hash_rihs01("sensor_msgs/msg/JointState")


def test_payloads_deserialize_with_rclpy(sample_bag: Path) -> None:
    msgs = [m for m in open_bag(sample_bag).messages(["/sava/state"])]
    assert len(msgs) == 300
    assert deserialize_message(msgs[3].data, JointState) == joint_state(12)


def test_project_decoder_matches_rclpy(sample_bag: Path) -> None:
    bag = open_bag(sample_bag)
    for message, msg in bag.decoded(["/sava/state", "/diagnostics"]):
        if message.topic == "/sava/state":
            want = deserialize_message(message.data, JointState)
            assert list(msg.name) == list(want.name) and list(msg.velocity) == list(want.velocity)
        else:
            assert msg.status[0].name == "plant" and msg.status[0].values[0].value == "1000"


@pytest.mark.parametrize("version", [8, 9])
def test_reads_a_bag_written_by_rosbags(tmp_path: Path, version: int) -> None:
    typestore = get_typestore(Stores.ROS2_JAZZY)
    path = tmp_path / "theirs"
    qos = Qos(
        QosHistory.KEEP_LAST,
        10,
        QosReliability.RELIABLE,
        QosDurability.VOLATILE,
        QosTime(0, 0),
        QosTime(0, 0),
        QosLiveliness.AUTOMATIC,
        QosTime(0, 0),
        False,
    )
    items = samples(60, topics=SAMPLE_TOPICS[:2])
    with Writer(path, version=version, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {
            t.name: writer.add_connection(t.name, t.type, typestore=typestore, offered_qos_profiles=[qos])
            for t in SAMPLE_TOPICS[:2]
        }
        for s in items:
            writer.write(conns[s.topic], s.log_time_ns, s.data)
    bag = open_bag(path)
    got = list(bag.messages())
    # rosbags stores no publish time: it writes the log time in both fields
    assert [(m.topic, m.type, m.data, m.log_time_ns) for m in got] == [
        (s.topic, s.type, s.data, s.log_time_ns) for s in items
    ]
    assert all(m.publish_time_ns == m.log_time_ns for m in got)
    assert {t.name: t.message_count for t in bag.topics()} == {"/sava/state": 30, "/clock": 30}
    decoded = [bag.decode(m) for m in got if m.topic == "/clock"]
    assert decoded[1].clock.nanosec == (T0_NS + 3_000_000) % NS_PER_S
    # the single .mcap inside opens too
    (mcap,) = path.glob("*.mcap")
    assert as_tuples(open_bag(mcap).messages()) == as_tuples(got)


def test_decoding_follows_type_not_schema_id_across_files(tmp_path: Path) -> None:
    # Two files with one type each, so schema id 1 means JointState in one and Clock in the other;
    # decoding must still pick each message's own definition.
    state, clock = SAMPLE_TOPICS[:1], SAMPLE_TOPICS[1:2]
    write_samples(tmp_path / "a", samples(4, topics=state), topics=state)
    write_samples(tmp_path / "b", samples(4, topics=clock), topics=clock)
    merged = tmp_path / "merged"
    merged.mkdir()
    (tmp_path / "a" / "a_0.mcap").rename(merged / "merged_0.mcap")
    (tmp_path / "b" / "b_0.mcap").rename(merged / "merged_1.mcap")
    bag = open_bag(merged)
    decoded = list(bag.decoded(strict=False))
    assert [p.detail for p in bag.problems] == ["missing (the recording was not closed)"]
    assert [m.type for m, _ in decoded] == [state[0].type] * 4 + [clock[0].type] * 4
    assert [msg.clock.nanosec for _, msg in decoded[4:]] == [(T0_NS + i * 1_000_000) % NS_PER_S for i in range(4)]
    assert list(decoded[0][1].name) == list(ENTRIES)
