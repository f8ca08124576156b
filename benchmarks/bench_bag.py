"""Bag writer/reader throughput against the bare ``mcap`` library, measured in the same run.

A recording of ``--seconds`` at ``--rate`` Hz on the three control-loop topics (/sava/road, /sava/state,
/sava/valve_cmd; state-layout JointState CDR from rclpy, ~300 bytes each, values from a smooth random walk so
compression sees realistic mantissas) is written once per codec with :class:`sava_ros.bag.BagWriter`
and with a bare ``mcap.writer.Writer`` (same chunk size and codec, no rosbag2 layer), then read back
with :func:`sava_ros.bag.open_bag` and with ``mcap.reader.make_reader``. Prints messages/s, the ratio to
the baseline, the headroom over the real-time rate, loss (messages written but not read back) and
bytes on disk per message against the raw CDR size::

    .venv/bin/python benchmarks/bench_bag.py            # 60 s x 1 kHz x 3 topics = 180 000 messages
    .venv/bin/python benchmarks/bench_bag.py --seconds 5
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from sava_ros.bag import BagWriter, load_schema, open_bag
from sava_ros.bag.writer import DEFAULT_CHUNK_SIZE
from sava_ros.contract import NS_PER_S, ROAD, STATE, VALVE_CMD

#: Entry names of the full /sava/state layout; every topic carries it so payloads are state-sized (~300 B).
ENTRIES = ["seat", "occupant", "frame", "sava_seat", "sava_suspension", "valve_seat", "valve_suspension"]
TOPICS = (ROAD, STATE, VALVE_CMD)
CODECS = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
DISTINCT = 2000  # distinct payloads per topic, cycled (more than one chunk's worth, so no chunk repeats)


def payloads(rng: np.random.Generator) -> dict[str, list[bytes]]:
    """DISTINCT serialized JointState messages per topic with random-walk values."""
    out: dict[str, list[bytes]] = {}
    for topic in TOPICS:
        names = ENTRIES
        walk = np.cumsum(rng.normal(0.0, 1e-3, size=(DISTINCT, 3, len(names))), axis=0)
        msgs = []
        for i in range(DISTINCT):
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = 1_767_225_600 + i // 1000, (i % 1000) * 1_000_000
            m.name = names
            m.position, m.velocity = walk[i, 0].tolist(), walk[i, 1].tolist()
            m.effort = walk[i, 2].tolist()
            msgs.append(serialize_message(m))
        out[topic.name] = msgs
    return out


def schedule(seconds: float, rate: float) -> list[tuple[str, int, int]]:
    """(topic, payload index, log time ns) for every message, all topics once per period."""
    period = round(NS_PER_S / rate)
    t0 = 1_767_225_600 * NS_PER_S
    return [
        (t.name, k % DISTINCT, t0 + k * period + j) for k in range(int(seconds * rate)) for j, t in enumerate(TOPICS)
    ]


def write_ours(path: Path, plan: list, data: dict[str, list[bytes]], codec: str) -> float:
    start = time.perf_counter()
    with BagWriter(path, compression=codec) as w:  # type: ignore[arg-type]
        for t in TOPICS:
            w.add_topic(t.name, t.type, t.qos)
        for topic, k, log in plan:
            w.write(topic, data[topic][k], log_time_ns=log, publish_time_ns=log - 20_000)
    return time.perf_counter() - start


def write_baseline(path: Path, plan: list, data: dict[str, list[bytes]], codec: str) -> float:
    start = time.perf_counter()
    with open(path, "wb") as f:
        w = McapWriter(f, chunk_size=DEFAULT_CHUNK_SIZE, compression=CODECS[codec])
        w.start(profile="ros2")
        schema = load_schema(STATE.type)
        sid = w.register_schema(schema.type, schema.encoding, schema.text.encode())
        channels = {t.name: w.register_channel(t.name, "cdr", sid) for t in TOPICS}
        for topic, k, log in plan:
            w.add_message(channels[topic], log, data[topic][k], log - 20_000)
        w.finish()
    return time.perf_counter() - start


def read_ours(path: Path) -> tuple[float, int]:
    start = time.perf_counter()
    n = sum(1 for _ in open_bag(path).messages())
    return time.perf_counter() - start, n


def read_baseline(path: Path) -> tuple[float, int]:
    start = time.perf_counter()
    with open(path, "rb") as f:
        n = sum(1 for _ in make_reader(f).iter_messages(log_time_order=False))
    return time.perf_counter() - start, n


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="recorded duration [s] (default 60)")
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz] (default 1000)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    data = payloads(np.random.default_rng(args.seed))
    plan = schedule(args.seconds, args.rate)
    n = len(plan)
    raw = sum(len(data[topic][k]) for topic, k, _ in plan) / n
    realtime = args.rate * len(TOPICS)
    print(f"{n} messages ({args.seconds:g} s x {args.rate:g} Hz x {len(TOPICS)} topics), mean raw CDR {raw:.1f} B")
    print(f"real-time need: {realtime:.0f} msg/s; chunk size {DEFAULT_CHUNK_SIZE} B\n")
    header = (
        f"{'codec':6} {'write msg/s':>12} {'baseline':>10} {'ratio':>6} {'x real-time':>11} {'lost':>5} "
        f"{'B/msg':>7} {'vs raw':>7} {'base B/msg':>10} {'read msg/s':>11} {'baseline':>10} {'ratio':>6}"
    )
    print(header)
    with tempfile.TemporaryDirectory() as tmp:
        for codec in CODECS:
            bag = Path(tmp) / f"ours_{codec}"
            base = Path(tmp) / f"base_{codec}.mcap"
            t_w = write_ours(bag, plan, data, codec)
            t_bw = write_baseline(base, plan, data, codec)
            t_r, n_read = read_ours(bag)
            t_br, n_base = read_baseline(base)
            assert n_base == n
            size = sum(p.stat().st_size for p in bag.glob("*.mcap"))
            print(
                f"{codec:6} {n / t_w:12.0f} {n / t_bw:10.0f} {t_bw / t_w:6.2f} {n / t_w / realtime:11.1f} "
                f"{n - n_read:5d} {size / n:7.1f} {size / n / raw:7.2f} {base.stat().st_size / n:10.1f} "
                f"{n / t_r:11.0f} {n / t_br:10.0f} {t_br / t_r:6.2f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
