"""The whole graph in one process (``sava graph --single-process``): the same node classes on one runtime.

What a ROS component container does: every node keeps its own name, parameters and topics, and one
:class:`~sava_ros.nodes.runtime.Runtime` loop serves them all (one wait set over every node's inputs), so a
lockstep message goes from one node to the next without leaving the process. For batch lockstep runs;
separate processes stay the default for hardware in the loop.

Usage: ``python -m sava_ros.nodes.graph PARAMS_FILE road controller plant [recorder]``. The plant ends the
run; every node writes its summary (``summary_path``) and the recorder closes its bag.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from rclpy.node import Node

from sava_ros.nodes.controller import ControllerNode
from sava_ros.nodes.plant import PlantNode
from sava_ros.nodes.recorder import RecorderNode
from sava_ros.nodes.road import RoadNode
from sava_ros.nodes.runtime import run_nodes

CLASSES: dict[str, Callable[[list[str] | None], Node]] = {
    "road": RoadNode,
    "controller": ControllerNode,
    "plant": PlantNode,
    "recorder": RecorderNode,
}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    params_file, names = args[0], args[1:]
    unknown = [n for n in names if n not in CLASSES]
    if not names or unknown:
        print(f"[ERROR] [sava_graph]: unknown node(s) {unknown or names}; use {', '.join(CLASSES)}", file=sys.stderr)
        return 2
    # the recorder first, so that it subscribes before anyone publishes
    order = sorted(names, key=lambda n: n != "recorder")
    return run_nodes([CLASSES[n] for n in order], ["--ros-args", "--params-file", params_file], name="sava_graph")


if __name__ == "__main__":
    sys.exit(main())
