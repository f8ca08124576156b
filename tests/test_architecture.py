"""The pure core imports and runs with rclpy (and every ROS message package) unavailable."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import sava_ros

BLOCKER = """
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        root = name.split('.')[0]
        if root in {'rclpy', 'std_msgs', 'sensor_msgs', 'rosgraph_msgs', 'diagnostic_msgs', 'std_srvs',
                    'builtin_interfaces', 'rosidl_runtime_py', 'rpyutils'}:
            raise ImportError(f'{name} is blocked: the pure core must not import ROS')
sys.meta_path.insert(0, Block())
"""


def pure_modules() -> list[str]:
    mods = []
    for info in pkgutil.walk_packages(sava_ros.__path__, "sava_ros."):
        if info.name.startswith(("sava_ros.nodes", "sava_ros.cli")):
            continue
        mods.append(info.name)
    return mods


def test_core_imports_without_ros() -> None:
    mods = pure_modules()
    assert "sava_ros.sim.step" in mods and "sava_ros.models.params" in mods
    code = (
        BLOCKER
        + "\n".join(f"import {m}" for m in mods)
        + """
from sava_ros.models.params import PlantParams
from sava_ros.sim.step import Plant
pl = Plant(PlantParams())
pl.advance([5e-6, 8e-6], (0.01, 0.0))
assert 'rclpy' not in sys.modules
print('ok')
"""
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().endswith("ok")


def test_blocker_really_blocks() -> None:
    proc = subprocess.run([sys.executable, "-c", BLOCKER + "import rclpy"], capture_output=True, text=True)
    assert proc.returncode != 0 and "blocked" in proc.stderr
