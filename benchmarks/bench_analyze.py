"""``sava analyze`` read speed against plain bag iteration, measured in the same run.

A lockstep recording of ``--seconds`` at the plant's 1 kHz control rate (TEST 1, white-noise road,
Lyapunov controller; /clock, /sava/road, /sava/state and /sava/valve_cmd each period, as the graph's
recorder writes them) is made with :class:`sava_ros.bag.BagWriter` from an offline simulation. Then,
each the best of ``--repeat`` runs:

* baseline: ``open_bag(...).messages()`` iterated without decoding;
* decode: ``open_bag(...).decoded()`` of every message (the bag's own mcap_ros2 decoder);
* load: :func:`sava_ros.analysis.recorded.load_recorded_run` (decode the loop topics, rebuild the
  SimResult, timing statistics);
* analyze: the whole ``sava analyze`` (load, metrics, report.md, results.json, figures).

Prints messages/s of each and the ratio to the baseline::

    .venv/bin/python benchmarks/bench_analyze.py            # 60 s x 1 kHz: 240 002 messages
    .venv/bin/python benchmarks/bench_analyze.py --seconds 5
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the synthetic-bag helper of the tests

from sava_ros.analysis.recorded import load_recorded_run
from sava_ros.bag import open_bag
from sava_ros.cli.main import main as sava
from tests.replay.bags import run, write_run_bag


def best_of(repeat: int, action: Callable[[], object]) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        action()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="recorded sim time [s] (default 60)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each measurement, best kept (default 3)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_analyze_") as tmp:
        start = time.perf_counter()
        bag = write_run_bag(Path(tmp) / "run", run(road="white-noise", duration=args.seconds))
        n = sum(t.message_count for t in open_bag(bag).topics())
        mib = sum(f.stat().st_size for f in bag.iterdir()) / 2**20
        print(
            f"bag: {args.seconds:g} s x 1 kHz, {n} messages, {mib:.1f} MiB, written in "
            f"{time.perf_counter() - start:.1f} s"
        )

        def iterate() -> None:
            for _ in open_bag(bag).messages():
                pass

        def decode() -> None:
            for _ in open_bag(bag).decoded():
                pass

        def analyze() -> None:
            quiet = io.StringIO()
            with contextlib.redirect_stdout(quiet), contextlib.redirect_stderr(quiet):
                if sava(["analyze", str(bag), "--out", str(Path(tmp) / "out")]) != 0:
                    raise SystemExit("sava analyze failed")

        base = best_of(args.repeat, iterate)
        rows = [
            ("baseline: messages()", base),
            ("decode every message", best_of(args.repeat, decode)),
            ("load_recorded_run", best_of(args.repeat, lambda: load_recorded_run(bag))),
            ("sava analyze (all outputs)", best_of(args.repeat, analyze)),
        ]
        print(f"{'step':28s} {'time [s]':>9s} {'msg/s':>10s} {'vs baseline':>12s} {'x real time':>12s}")
        for name, t in rows:
            print(f"{name:28s} {t:9.3f} {n / t:10.0f} {base / t:12.3f} {args.seconds / t:12.1f}")


if __name__ == "__main__":
    main()
