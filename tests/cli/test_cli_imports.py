"""``sava --help`` and every subcommand's parser are built without the heavy libraries (the import graph,
not a timing: benchmarks/bench_cli.py times it)."""

from __future__ import annotations

import subprocess
import sys

import pytest

#: Libraries that cost a CLI start-up 0.1-2 s each; none may be imported to build a parser.
HEAVY = ("numpy", "scipy", "numba", "dask", "distributed", "matplotlib", "rclpy", "pandas", "tqdm")

PROBE = """
import sys
import sava_ros.cli.main as m
{action}
heavy = {heavy!r}
print(sorted(k for k in sys.modules if k.split('.')[0] in heavy))
"""


def heavy_modules(action: str) -> list[str]:
    code = PROBE.format(action=action, heavy=set(HEAVY))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    result: list[str] = eval(proc.stdout.strip().splitlines()[-1])  # a printed list of str
    return result


def test_building_the_parser_imports_no_heavy_library() -> None:
    assert heavy_modules("m.build_parser()") == []


def subcommands() -> list[list[str]]:
    """Every command and sub-subcommand path (``['bag', 'play']``), read from the parser itself."""
    import argparse

    from sava_ros.cli.main import build_parser

    def walk(parser: argparse.ArgumentParser, prefix: list[str]) -> list[list[str]]:
        found = []
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, child in action.choices.items():
                    found.append([*prefix, name])
                    found += walk(child, [*prefix, name])
        return found

    return walk(build_parser(), [])


def test_every_subcommand_is_probed() -> None:
    paths = subcommands()
    assert ["simulate"] in paths and ["bag", "play"] in paths and len(paths) >= 12


@pytest.mark.parametrize("path", subcommands(), ids=lambda p: " ".join(p))
def test_subcommand_help_imports_no_heavy_library(path: list[str]) -> None:
    action = f"""
try:
    m.main({[*path, "--help"]!r})
except SystemExit as e:
    assert e.code == 0, e.code
"""
    assert heavy_modules(action) == []


def test_the_probe_sees_a_heavy_import() -> None:
    """The check can fail: running a command that simulates does import numpy."""
    assert "numpy" in heavy_modules("import sava_ros.road; sava_ros.road.make_road('swell', duration=1.0)")
