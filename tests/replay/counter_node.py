"""Counts what arrives on the contract's topics: ``python counter_node.py OUT.json`` in a test's domain.

On SIGINT it writes {topic: [[receive time ns, payload stamp ns], ...]} to OUT.json (the stamp of a
JointState's header or a Clock's time).
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

from sava_ros.contract import CLOCK, DIAGNOSTICS, ROAD, STATE, VALVE_CMD
from sava_ros.nodes.messages import stamp_ns
from sava_ros.nodes.runtime import LoopNode, run_node

TOPICS = (STATE, ROAD, VALVE_CMD, CLOCK, DIAGNOSTICS)


class Counter(LoopNode):
    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("replay_counter")
        self.heard: dict[str, list[list[int]]] = {t.name: [] for t in TOPICS}
        for topic in TOPICS:
            self.add_input(topic, lambda msg, _info, name=topic.name: self.on_msg(name, msg), raw=False)
        print("READY", flush=True)

    def on_msg(self, name: str, msg: Any) -> None:
        stamp = msg.clock if hasattr(msg, "clock") else msg.header.stamp
        self.heard[name].append([time.monotonic_ns(), stamp_ns(stamp)])

    def destroy_node(self) -> None:
        with open(sys.argv[1], "w") as f:
            json.dump(self.heard, f)
        super().destroy_node()


if __name__ == "__main__":
    sys.exit(run_node(Counter, sys.argv))
