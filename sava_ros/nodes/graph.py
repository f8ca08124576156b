"""The whole graph in one process (``sava graph --single-process``): the same node classes, one executor.

Usage: ``python -m sava_ros.nodes.graph PARAMS_FILE road controller plant [recorder]``. The plant ends
the run; every node is then destroyed, which closes the recorder's bag.
"""

from __future__ import annotations

import json
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from sava_ros.errors import SavaError
from sava_ros.nodes.controller import ControllerNode
from sava_ros.nodes.plant import PlantNode
from sava_ros.nodes.recorder import RecorderNode
from sava_ros.nodes.road import RoadNode
from sava_ros.nodes.runtime import enable_stack_dumps, teardown

CLASSES: dict[str, type[Node]] = {
    "road": RoadNode,
    "controller": ControllerNode,
    "plant": PlantNode,
    "recorder": RecorderNode,
}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    params_file, names = args[0], args[1:]
    enable_stack_dumps()
    rclpy.init(args=["--ros-args", "--params-file", params_file])
    nodes: list[Node] = []
    code = 0
    exe = SingleThreadedExecutor()
    try:
        for name in sorted(names, key=lambda n: n != "recorder"):
            nodes.append(CLASSES[name]())
            exe.add_node(nodes[-1])
        exe.spin()
    except SystemExit:  # the plant finished
        pass
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SavaError as err:
        print(f"[ERROR] [sava_graph]: {err}", file=sys.stderr, flush=True)
        code = 2
    finally:
        plant = next((n for n in nodes if isinstance(n, PlantNode)), None)
        if plant is not None and plant.loop.done:
            print("summary " + json.dumps(plant.report()[2], sort_keys=True), flush=True)
        code = teardown(exe, list(reversed(nodes)), code=code, name="sava_graph")
    return code


if __name__ == "__main__":
    sys.exit(main())
