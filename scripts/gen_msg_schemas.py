"""Regenerate ``msg_schemas/`` from the installed ROS 2 interface packages.

Writes, for every message type in the topic contract (sava_ros/contract.py), the full ``ros2msg``
text that rosbag2 would store in a bag and the type's RIHS01 hash, plus ``msg_schemas/index.json``.
The bag writer reads these checked-in copies; tests/bag/test_bag_msg_schemas.py fails when they drift
from the installed definitions. Run after upgrading the interface wheels::

    .venv/bin/python scripts/gen_msg_schemas.py
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sava_ros.bag.msgdefs import SCHEMA_DIR, installed_schema, write_schemas
from sava_ros.contract import ALL_TOPICS


def contract_types() -> list[str]:
    """Every message type the graph publishes, once each."""
    return sorted({topic.type for topic in ALL_TOPICS})


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=SCHEMA_DIR, help="output directory (default: %(default)s)")
    args = parser.parse_args()
    for path in write_schemas([installed_schema(t) for t in contract_types()], directory=args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
