"""Run the recorded lockstep graph again and again to catch rare start/stop failures (e.g. a node that
hangs on its way out). Each run is tests/replay/test_graph_bag.py's: road, controller, plant and recorder
as processes in a private DDS domain, 1 s of the swell, recorded to a temporary bag.

    .venv/bin/python scripts/repeat_graph_runs.py --runs 40

Prints one line per run (ok and its wall time, or the GraphError with the nodes' last lines, stacks
included when a node had to be killed) and a count at the end; exit code 1 if any run failed. Several of
these at once (each takes its own domain) load the machine the way CI's slow moments do.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from sava_ros.errors import GraphError
from sava_ros.graph.runner import GraphConfig, run_graph
from sava_ros.models.params import PlantParams
from sava_ros.runconfig import ControllerRunConfig, PlantRunConfig, RecorderRunConfig, RoadRunConfig


def one_run(duration: float) -> float:
    """One recorded lockstep run; its wall time [s]. Raises GraphError as run_graph does."""
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="sava_repeat_") as tmp:
        cfg = GraphConfig(
            params=PlantParams(),
            plant=PlantRunConfig(duration=duration, min_state_subscribers=2),
            controller=ControllerRunConfig(),
            road=RoadRunConfig(duration=duration),
            recorder=RecorderRunConfig(path=str(Path(tmp) / "run")),
        )
        run_graph(cfg, sink=lambda _line: None)
    return time.monotonic() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=20, help="number of runs (default 20)")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time per run [s] (default 1)")
    args = parser.parse_args()
    failed = 0
    for k in range(1, args.runs + 1):
        try:
            print(f"run {k}: ok in {one_run(args.duration):.1f} s", flush=True)
        except GraphError as err:
            failed += 1
            print(f"run {k}: FAILED: {err}", flush=True)
    print(f"{args.runs - failed} of {args.runs} runs ok")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
