"""Helpers the ROS tests share: how to start the helper node and wait for what it prints."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from sava_ros.graph.launcher import node_argv

HELPER = Path(__file__).with_name("helper_node.py")
#: Upper bound for a child process that should end by itself; generous for a loaded CI machine.
PROCESS_TIMEOUT_S = 30.0
#: How long to wait for discovery + first message before declaring a test failed.
DISCOVERY_TIMEOUT_S = 20.0


def helper_argv(
    mode: str, *, params: dict[str, object] | None = None, params_files: Sequence[Path] = ()
) -> tuple[str, ...]:
    argv = node_argv("helper_node", params=params, params_files=params_files)
    # helper_node.py is a file next to the tests, not a package module: run it by path.
    return (sys.executable, str(HELPER), mode, *argv[3:])


def run_helper(mode: str, **kwargs: object) -> subprocess.CompletedProcess[str]:
    """Run a helper node that ends by itself; the timeout kills it if it does not."""
    return subprocess.run(
        helper_argv(mode, **kwargs),  # type: ignore[arg-type]
        capture_output=True,
        text=True,
        timeout=PROCESS_TIMEOUT_S,
        env=dict(os.environ),
        check=False,
    )


def wait_for(predicate: Callable[[], bool], timeout: float = DISCOVERY_TIMEOUT_S) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()
