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
    assert "sava_ros.plant.step" in mods and "sava_ros.models.params" in mods
    code = (
        BLOCKER
        + "\n".join(f"import {m}" for m in mods)
        + """
from sava_ros.models.params import PlantParams
from sava_ros.plant.step import Plant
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


# ------------------------------------------------------------------------------------ layer order

#: Which package may import which: a module may import its own package and any package of a lower rank,
#: never one of its own rank or above. Top-level modules (``contract.py``, ...) are packages of their own.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "timebase", "progress", "files"),  # progress: "bar when interactive"; files: bounded reads
    # parameters and layouts; loop statistics and hygiene (no sava_ros below); paths read from files
    # confined, output paths checked, quoted text bounded (errors only)
    ("models", "realtime", "paths"),
    ("road", "plant", "bag"),  # road profiles; the one stepping function; the generic rosbag2 package
    ("contract",),  # topics, QoS and message layouts of the graph
    ("control", "estimation"),  # controllers; state estimation for rigs
    ("safety",),
    ("sim", "hardware"),  # the loops over the plant; the rig backends
    ("runconfig", "analysis", "introspect"),  # introspect: what sava topic/monitor compute, without ROS
    ("studies",),  # tuning and sweeps over many runs (above analysis: they use its metrics)
    ("graph",),  # launching the graph (no rclpy)
    ("nodes",),  # the only rclpy code
    ("cli",),
)
RANK: dict[str, int] = {pkg: rank for rank, layer in enumerate(LAYERS) for pkg in layer}


def package_of(module: str) -> str:
    """``sava_ros.plant.step`` -> ``plant``; ``sava_ros.contract`` -> ``contract``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def imported_modules(source: str, module: str) -> list[tuple[int, str]]:
    """(line, module) of every ``sava_ros`` import in ``source``, in functions too (relative ones resolved)."""
    import ast

    out: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("sava_ros.")]
        elif isinstance(node, ast.ImportFrom):
            name = node.module or ""
            if node.level:
                base = module.split(".")[: -node.level]
                name = ".".join([*base, name] if name else base)
            if name.startswith("sava_ros."):
                out.append((node.lineno, name))
            elif name == "sava_ros":
                out += [(node.lineno, f"sava_ros.{a.name}") for a in node.names]
    return out


def layer_violations(module: str, source: str) -> list[str]:
    """Imports of ``module`` against the layer table, one line each."""
    own = package_of(module)
    if own not in RANK:
        return [f"{module}: package '{own}' is not in the layer table of tests/test_architecture.py"]
    bad = []
    for line, target in imported_modules(source, module):
        pkg = package_of(target)
        if pkg == own or pkg == "":
            continue
        if pkg not in RANK:
            bad.append(f"{module}:{line} imports {target}, a package not in the layer table")
        elif RANK[pkg] >= RANK[own]:
            bad.append(
                f"{module}:{line} imports {target}: '{own}' (layer {RANK[own]}) may not import "
                f"'{pkg}' (layer {RANK[pkg]})"
            )
    return bad


def all_modules() -> list[tuple[str, str]]:
    import importlib.util

    out = []
    for info in pkgutil.walk_packages(sava_ros.__path__, "sava_ros."):
        spec = importlib.util.find_spec(info.name)
        assert spec is not None and spec.origin is not None
        with open(spec.origin, encoding="utf-8") as fh:
            out.append((info.name, fh.read()))
    return out


def test_every_import_follows_the_layer_order() -> None:
    modules = all_modules()
    assert len(modules) > 80
    bad = [v for name, source in modules for v in layer_violations(name, source)]
    assert bad == [], "\n".join(bad)


def test_the_layer_check_fails_on_a_violation() -> None:
    # a deliberate violation of each kind: upward, sideways within a layer, and a lazy import in a function
    assert layer_violations("sava_ros.plant.step", "from sava_ros.sim.loops import PlantLoop\n") == [
        "sava_ros.plant.step:1 imports sava_ros.sim.loops: 'plant' (layer 2) may not import 'sim' (layer 6)"
    ]
    assert len(layer_violations("sava_ros.road.base", "import sava_ros.plant.step\n")) == 1
    assert len(layer_violations("sava_ros.contract", "def f():\n    from sava_ros.sim import loops\n")) == 1
    assert len(layer_violations("sava_ros.bag.reader", "from ..contract import STATE\n")) == 1
    assert layer_violations("sava_ros.sim.loops", "from sava_ros.plant.step import Plant\n") == []
    assert layer_violations("sava_ros.newpkg.x", "") != []  # a new package must be placed in the table


def test_only_the_nodes_import_rclpy() -> None:
    import ast

    for name, source in all_modules():
        if package_of(name) == "nodes":
            continue
        for node in ast.walk(ast.parse(source)):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            assert not any(n.split(".")[0] in ("rclpy", "sensor_msgs", "std_msgs") for n in names), name
