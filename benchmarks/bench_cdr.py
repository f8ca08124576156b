"""JointState decoding speed: the generic decoder (mcap_ros2) against the direct one, with and without its
name cache, on real /sava/state messages (rclpy-serialized), measured in the same run::

    .venv/bin/python benchmarks/bench_cdr.py            # TEST 2 state, best of 5 x 20 000 messages
    .venv/bin/python benchmarks/bench_cdr.py --model lumped
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message

from sava_ros.bag import load_schema
from sava_ros.bag.cdr import JOINT_STATE, JointStateDecoder, decode_joint_state
from sava_ros.contract import pack_state
from sava_ros.models.layout import layout_for
from sava_ros.models.params import PlantParams
from sava_ros.nodes.messages import to_msg


def rate(decode: Callable[[bytes], object], data: list[bytes], repeat: int) -> float:
    """Messages per second, the best of ``repeat`` passes over ``data``."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for d in data:
            decode(d)
        best = min(best, time.perf_counter() - t0)
    return len(data) / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", choices=("lumped", "iso"), default="iso")
    ap.add_argument("--messages", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    params = PlantParams.default(args.model)
    rng = np.random.default_rng(0)
    size = layout_for(params.model).size
    data = []
    for k in range(args.messages):
        x = rng.normal(size=size) * 1e-3  # values do not matter to the decoders, only the layout
        data.append(bytes(serialize_message(to_msg(pack_state(params, x, (0.0, 0.0), k * 1_000_000)))))
    schema = load_schema(JOINT_STATE)
    generic = DecoderFactory().decoder_for(
        "cdr", Schema(id=1, name=schema.type, encoding=schema.encoding, data=schema.text.encode())
    )
    cached = JointStateDecoder()
    entries = len(decode_joint_state(data[0]).names)
    base = rate(generic, data, args.repeat)
    print(f"{args.messages} /sava/state messages ({args.model}, {entries} entries, {len(data[0])} B)")
    print(f"{'decoder':<28}{'msg/s':>10}{'vs generic':>12}")
    for name, decode in (
        ("generic (mcap_ros2)", generic),
        ("direct", decode_joint_state),
        ("direct, name cache", cached),
    ):
        r = base if decode is generic else rate(decode, data, args.repeat)
        print(f"{name:<28}{r:>10.0f}{r / base:>12.2f}")


if __name__ == "__main__":
    main()
