"""Start-up of the ``sava`` command against bare Python and ``import numpy``, measured in the same run.

Each command is a fresh process (what a user's shell runs), timed wall clock from start to exit, the median
of ``--repeat`` runs taken in turn (A B C A B C ..., so a machine's drift hits every command alike); peak
memory is the child's maximum resident set size. Prints each median and its ratio to ``python -c pass``::

    .venv/bin/python benchmarks/bench_cli.py               # 15 runs of each
    .venv/bin/python benchmarks/bench_cli.py --repeat 5
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

PY = sys.executable
#: (label, argv): the two baselines first, then the commands users type.
COMMANDS: tuple[tuple[str, list[str]], ...] = (
    ("python -c pass", [PY, "-c", "pass"]),
    ('python -c "import numpy"', [PY, "-c", "import numpy"]),
    ("sava --help", [PY, "-m", "sava_ros.cli.main", "--help"]),
    ("sava simulate --help", [PY, "-m", "sava_ros.cli.main", "simulate", "--help"]),
    ("sava graph --help", [PY, "-m", "sava_ros.cli.main", "graph", "--help"]),
    ("sava bag play --help", [PY, "-m", "sava_ros.cli.main", "bag", "play", "--help"]),
)


def run_once(argv: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS in MiB) of one process running ``argv``."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} exited with {proc.returncode}")
    return wall, usage.ru_maxrss / 1024.0  # Linux: KiB


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15, help="runs of each command (default 15)")
    args = ap.parse_args()
    for _, argv in COMMANDS:  # warm-up: the file cache, .pyc files
        run_once(argv)
    walls: dict[str, list[float]] = {label: [] for label, _ in COMMANDS}
    peaks: dict[str, float] = {label: 0.0 for label, _ in COMMANDS}
    for _ in range(args.repeat):
        for label, argv in COMMANDS:
            wall, peak = run_once(argv)
            walls[label].append(wall)
            peaks[label] = max(peaks[label], peak)
    base = statistics.median(walls[COMMANDS[0][0]])
    load = os.getloadavg()[0]
    print(f"{args.repeat} runs of each, in turn; load average {load:.1f} on {os.cpu_count()} CPUs")
    print(f"{'command':28s} {'wall median [s]':>15s} {'x python -c pass':>17s} {'peak RSS [MiB]':>15s}")
    for label, _ in COMMANDS:
        med = statistics.median(walls[label])
        print(f"{label:28s} {med:15.3f} {med / base:17.1f} {peaks[label]:15.1f}")


if __name__ == "__main__":
    main()
