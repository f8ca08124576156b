"""Damaged input: truncated, bit-flipped, random, killed mid-write. One clear error, the rest readable."""

from __future__ import annotations

import io
import os
import signal
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from sava_ros.bag import (
    BagCorruptError,
    BagNotFoundError,
    BagTruncatedError,
    BagWriteError,
    BagWriter,
    NotABagError,
    info,
    open_bag,
    repair,
)
from sava_ros.bag._mcap import read_summary
from sava_ros.errors import BagError
from tests.bag.bagdata import SAMPLE_TOPICS, Sample, as_tuples, samples, write_samples

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def chunked(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, list[Sample], list[tuple[int, int, int]]]:
    """A small-chunk zstd bag file's bytes, its messages, and (chunk start, chunk end, messages) per chunk."""
    items = samples(600)
    bag = write_samples(tmp_path_factory.mktemp("chunked") / "c", items, chunk_size=2048)
    data = (bag / "c_0.mcap").read_bytes()
    with open(bag / "c_0.mcap", "rb") as f:
        indexes = make_reader(f).get_summary().chunk_indexes
    chunks = []
    for ci in indexes:
        body = data[ci.chunk_start_offset + 9 : ci.chunk_start_offset + ci.chunk_length]
        records = breakup_chunk(Chunk.read(ReadDataStream(io.BytesIO(body))))
        chunks.append(
            (
                ci.chunk_start_offset,
                ci.chunk_start_offset + ci.chunk_length,
                sum(isinstance(r, Message) for r in records),
            )
        )
    assert len(chunks) > 10
    return data, items, chunks


def read_all(path: Path) -> tuple[list[tuple], BagError | None]:
    """Every message read (as tuples) and the error raised after them, if any."""
    got: list = []
    try:
        for m in open_bag(path).messages():
            got.append(m)
    except BagError as err:
        return as_tuples(got), err
    return as_tuples(got), None


def test_truncated_file_yields_whole_chunks_then_a_clear_error(tmp_path: Path, chunked) -> None:  # type: ignore[no-untyped-def]
    data, items, chunks = chunked
    footer_start = len(data) - 8 - 29
    cuts = [9, 40, chunks[0][1], chunks[0][1] + 1, *(chunks[k][0] + 17 for k in range(1, len(chunks), 3))]
    cuts += [chunks[-1][1] + 3, footer_start, len(data) - 1]
    for cut in cuts:
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(data[:cut])
        got, err = read_all(path)
        complete = sum(n for _, end, n in chunks if end <= cut)
        assert got == as_tuples(items[:complete]), cut
        assert isinstance(err, BagTruncatedError), (cut, err)
        assert "sava bag repair" in str(err) and path.name in str(err)


def test_bag_directory_without_metadata_is_read_and_reported(tmp_path: Path, sample_messages) -> None:  # type: ignore[no-untyped-def]
    bag = write_samples(tmp_path / "b", sample_messages)
    (bag / "metadata.yaml").unlink()
    got, err = read_all(bag)
    assert got == as_tuples(sample_messages)
    assert isinstance(err, BagTruncatedError) and "metadata.yaml" in str(err)


@pytest.mark.parametrize("where", ["compressed_data", "crc"])
def test_bit_flip_skips_only_the_damaged_chunk(tmp_path: Path, chunked, where: str) -> None:  # type: ignore[no-untyped-def]
    data, items, chunks = chunked
    k = len(chunks) // 2
    start, end, n = chunks[k]
    pos = end - 5 if where == "compressed_data" else start + 9 + 24  # last bytes of data, or the stored CRC
    damaged = bytearray(data)
    damaged[pos] ^= 0x10
    path = tmp_path / "flip.mcap"
    path.write_bytes(bytes(damaged))
    got, err = read_all(path)
    before = sum(c[2] for c in chunks[:k])
    assert got == as_tuples(items[:before] + items[before + n :])
    assert isinstance(err, BagCorruptError) and "sava bag repair" in str(err)

    report = repair(path, keep_original=False)
    assert [(f.rewritten, f.message_count) for f in report.files] == [(True, len(got))]
    assert not report.metadata_written  # a single file has no metadata.yaml
    assert as_tuples(open_bag(path).messages()) == got
    with open(path, "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert len(summary.channels) == len(SAMPLE_TOPICS) and len(summary.schemas) == len(SAMPLE_TOPICS)
    assert list(tmp_path.iterdir()) == [path]


def test_uncompressed_bit_flip_is_caught_by_the_chunk_crc(tmp_path: Path, sample_messages) -> None:  # type: ignore[no-untyped-def]
    bag = write_samples(tmp_path / "n", sample_messages[:100], compression="none")
    path = bag / "n_0.mcap"
    data = bytearray(path.read_bytes())
    data[data.index(sample_messages[50].data) + 40] ^= 0x01  # inside one message's payload
    path.write_bytes(bytes(data))
    got, err = read_all(path)
    assert got == []  # one chunk holds all 100 messages; none of them can be trusted
    assert isinstance(err, BagCorruptError) and "CRC" in str(err)


def test_broken_framing_resumes_at_the_next_indexed_chunk(tmp_path: Path, chunked) -> None:  # type: ignore[no-untyped-def]
    data, items, chunks = chunked
    damaged = bytearray(data)
    damaged[chunks[0][0]] = 0x42  # not an opcode: where the next record starts is unknown from here
    path = tmp_path / "frame.mcap"
    path.write_bytes(bytes(damaged))
    got, err = read_all(path)
    # the first chunk (which also declared the schemas and channels) is lost; the chunk index and the
    # summary's channels carry the reader to every later chunk
    assert got == as_tuples(items[chunks[0][2] :])
    assert isinstance(err, BagCorruptError) and "opcode 0x42" in str(err) and "resumed" in str(err)


def test_broken_framing_without_summary_stops_at_the_break(tmp_path: Path, chunked) -> None:  # type: ignore[no-untyped-def]
    data, items, chunks = chunked
    damaged = bytearray(data[: chunks[6][1]])  # an unfinished file: no summary to resume from
    damaged[chunks[3][0] + 1 : chunks[3][0] + 9] = struct.pack("<Q", 2**40)  # absurd record length
    path = tmp_path / "frame.mcap"
    path.write_bytes(bytes(damaged))
    got, err = read_all(path)
    assert got == as_tuples(items[: sum(c[2] for c in chunks[:3])])
    assert isinstance(err, BagCorruptError) and "exceeds" in str(err)


def test_damaged_summary_falls_back_to_scanning(tmp_path: Path, chunked) -> None:  # type: ignore[no-untyped-def]
    data, items, _ = chunked
    assert read_summary_of(data, tmp_path / "ok.mcap") is not None
    damaged = bytearray(data)
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 20)  # footer: summary_start field
    damaged[summary_start + 20] ^= 0xFF
    path = tmp_path / "summary.mcap"
    assert read_summary_of(bytes(damaged), path) is None  # summary CRC mismatch: not trusted
    result = info(path)
    assert result.message_count == len(items)
    assert [(p.kind, p.offset, p.detail) for p in result.problems] == [
        ("corrupt", summary_start, "summary section fails its CRC")
    ]
    assert repair(path).files[0].rewritten
    assert read_summary(path) is not None and info(path).problems == ()


def read_summary_of(data: bytes, path: Path):  # type: ignore[no-untyped-def]
    path.write_bytes(data)
    return read_summary(path)


def test_huge_lengths_are_refused_without_allocating(tmp_path: Path) -> None:
    magic = b"\x89MCAP0\r\n"
    header = bytes([0x01]) + struct.pack("<Q", 8) + struct.pack("<I", 0) * 2
    huge_record = bytes([0x06]) + struct.pack("<Q", 2**62)
    (tmp_path / "a.mcap").write_bytes(magic + header + huge_record + bytes(64))
    _, err = read_all(tmp_path / "a.mcap")
    assert isinstance(err, BagCorruptError) and "exceeds" in str(err)
    # a small chunk record that claims 1 TiB of uncompressed content
    body = (
        struct.pack("<QQQI", 0, 0, 2**40, 0)
        + struct.pack("<I", 4)
        + b"zstd"
        + struct.pack("<Q", 4)
        + b"\x28\xb5\x2f\xfd"
    )
    chunk = bytes([0x06]) + struct.pack("<Q", len(body)) + body
    (tmp_path / "b.mcap").write_bytes(magic + header + chunk)
    _, err = read_all(tmp_path / "b.mcap")
    assert isinstance(err, BagCorruptError) and "limit" in str(err)


def test_paths_that_are_not_bags(tmp_path: Path) -> None:
    with pytest.raises(BagNotFoundError, match="does not exist") as excinfo:
        open_bag(tmp_path / "missing")
    assert isinstance(excinfo.value, FileNotFoundError)
    (tmp_path / "empty").mkdir()
    with pytest.raises(NotABagError, match=r"neither metadata\.yaml nor \.mcap"):
        open_bag(tmp_path / "empty")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(NotABagError, match="not an MCAP file"):
        open_bag(tmp_path / "notes.txt")


def test_bad_metadata_and_missing_files_are_reported_after_reading(tmp_path: Path, sample_messages) -> None:  # type: ignore[no-untyped-def]
    bag = write_samples(tmp_path / "m", sample_messages[:40])
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    del meta["rosbag2_bagfile_information"]["files"]
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    got, err = read_all(bag)
    assert got == as_tuples(sample_messages[:40])
    assert isinstance(err, BagCorruptError) and "lacks files" in str(err)

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["files"] = []
    meta["rosbag2_bagfile_information"]["message_count"] = "forty"
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    got, err = read_all(bag)
    assert got == as_tuples(sample_messages[:40])
    assert isinstance(err, BagCorruptError) and "malformed field" in str(err)

    split = write_samples(tmp_path / "s", sample_messages, split_duration_s=0.5)
    (split / "s_1.mcap").unlink()
    got, err = read_all(split)
    assert got == as_tuples(sample_messages[:501] + sample_messages[1002:])
    assert isinstance(err, BagNotFoundError) and "s_1.mcap" in str(err)


def test_non_strict_reading_collects_problems(tmp_path: Path, chunked) -> None:  # type: ignore[no-untyped-def]
    data, items, chunks = chunked
    path = tmp_path / "t.mcap"
    path.write_bytes(data[: chunks[2][1]])
    bag = open_bag(path)
    got = list(bag.messages(strict=False))
    assert as_tuples(got) == as_tuples(items[: sum(c[2] for c in chunks[:3])])
    assert [p.kind for p in bag.problems] == ["truncated"]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(blob=st.binary(max_size=3000), with_magic=st.booleans())
def test_random_bytes_give_only_bag_errors(tmp_path: Path, blob: bytes, with_magic: bool) -> None:
    path = tmp_path / "random.mcap"
    path.write_bytes((b"\x89MCAP0\r\n" if with_magic else b"") + blob)
    _, err = read_all(path)  # anything but a BagError escaping fails the test
    magic = with_magic or blob.startswith(b"\x89MCAP0\r\n")
    assert isinstance(err, NotABagError) != magic
    assert err is not None or blob.endswith(b"\x89MCAP0\r\n")  # only a footer + magic can end cleanly


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    edits=st.lists(st.tuples(st.integers(min_value=0), st.integers(min_value=0, max_value=255)), max_size=6),
    keep=st.floats(min_value=0.0, max_value=1.0),
)
def test_mutated_bags_yield_only_original_messages(tmp_path: Path, chunked, edits, keep: float) -> None:  # type: ignore[no-untyped-def]
    data, items, _ = chunked
    damaged = bytearray(data[: max(8, int(len(data) * keep))])
    for pos, value in edits:
        if len(damaged) > 8:
            damaged[8 + pos % (len(damaged) - 8)] = value
    path = tmp_path / "mutated.mcap"
    path.write_bytes(bytes(damaged))
    got, err = read_all(path)
    originals = set(as_tuples(items))
    assert set(got) <= originals  # chunk CRCs: a damaged chunk is dropped, never half-trusted
    assert err is not None or (len(got) == len(items) and keep == 1.0)


MESSAGE_CLASSES = {
    "sensor_msgs/msg/JointState": JointState,
    "rosgraph_msgs/msg/Clock": Clock,
    "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray,
    "std_msgs/msg/Bool": Bool,
}


def decoded(m: tuple) -> tuple:
    topic, type_name, data, log_time, publish_time = m
    return topic, log_time, publish_time, deserialize_message(data, MESSAGE_CLASSES[type_name])


CHILD = """
import sys, time
from pathlib import Path
from sava_ros.bag import BagWriter
from tests.bag.bagdata import SAMPLE_TOPICS, samples
items = samples(int(sys.argv[2]))
flushed = int(sys.argv[3])
w = BagWriter(Path(sys.argv[1]), chunk_size=4096, chunk_interval_s=None)
for t in SAMPLE_TOPICS:
    w.add_topic(t.name, t.type, t.qos)
for i, s in enumerate(items):
    if i == flushed:
        w.flush()
    w.write(s.topic, s.data, log_time_ns=s.log_time_ns, publish_time_ns=s.publish_time_ns)
print("written", flush=True)
time.sleep(120)
"""


def test_sigkill_while_writing_keeps_finished_chunks_and_repair_rebuilds(tmp_path: Path) -> None:
    total, flushed = 1000, 700
    bag = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(bag), str(total), str(flushed)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        assert line.strip() == "written", proc.stderr.read() if proc.stderr else ""
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert sorted(p.name for p in bag.iterdir()) == ["killed_0.mcap"]

    items = samples(total)
    got, err = read_all(bag)
    assert flushed <= len(got) < total
    # rclpy leaves CDR padding bytes uninitialised, so another process's bytes differ there: compare
    # the deserialized messages and every time stamp instead.
    assert [decoded(m) for m in got] == [decoded(m) for m in as_tuples(items[: len(got)])]
    assert isinstance(err, BagTruncatedError) and "repair" in str(err)
    assert info(bag).message_count == len(got) and info(bag).problems

    report = repair(bag)
    assert report.metadata_written and [f.rewritten for f in report.files] == [True]
    assert report.message_count == len(got)
    assert (bag / "killed_0.mcap.orig").is_file()
    assert as_tuples(open_bag(bag).messages()) == got  # strict read: no problem left
    with open(bag / "killed_0.mcap", "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_summary().statistics.message_count == len(got)
        assert sum(1 for _ in reader.iter_messages()) == len(got)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == len(got) and meta["relative_file_paths"] == ["killed_0.mcap"]
    assert {t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]} == {t.name for t in SAMPLE_TOPICS}
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        assert reader.message_count == len(got)
        assert sum(1 for c, _, raw in reader.messages() if reader.deserialize(raw, c.msgtype)) == len(got)
    assert not repair(bag).changed  # a repaired bag is sound


def test_abort_leaves_the_flushed_chunks_readable_and_repairable(tmp_path: Path) -> None:
    items = samples(300)
    bag = tmp_path / "aborted"
    writer = BagWriter(bag, chunk_interval_s=None)
    for topic in SAMPLE_TOPICS:
        writer.add_topic(topic.name, topic.type, topic.qos)
    for k, s in enumerate(items):
        writer.write(s.topic, s.data, log_time_ns=s.log_time_ns, publish_time_ns=s.publish_time_ns)
        if k == 199:
            writer.flush()  # the first 200 are in a finished chunk; the last 100 in the one being filled
    writer.abort()
    writer.abort()  # idempotent
    with pytest.raises(BagWriteError, match="closed"):
        writer.write(items[0].topic, items[0].data, log_time_ns=1, publish_time_ns=1)
    assert sorted(p.name for p in bag.iterdir()) == ["aborted_0.mcap"]  # no summary, no metadata.yaml
    got, err = read_all(bag)
    assert got == as_tuples(items[:200]) and isinstance(err, BagTruncatedError)
    assert repair(bag).message_count == 200
    assert as_tuples(open_bag(bag).messages()) == as_tuples(items[:200])


def test_a_refused_write_inside_with_aborts_and_keeps_the_first_error(tmp_path: Path) -> None:
    items = samples(50)
    bag = tmp_path / "refused"
    with pytest.raises(BagWriteError, match="disk full"), BagWriter(bag, chunk_interval_s=None) as writer:
        for topic in SAMPLE_TOPICS:
            writer.add_topic(topic.name, topic.type, topic.qos)
        for s in items:
            writer.write(s.topic, s.data, log_time_ns=s.log_time_ns, publish_time_ns=s.publish_time_ns)
        writer.flush()
        raise BagWriteError("writing bag refused: disk full")  # as _guarded raises it for ENOSPC
    assert not (bag / "metadata.yaml").exists()  # aborted, not finished behind the failure
    assert read_all(bag)[0] == as_tuples(items)
