"""How long each loader takes to refuse a hostile file (issue 15): an alias bomb, ``/dev/zero`` as a
parameter file and as a CSV road, a file just past the size limit, a document past the node limit,
against loading the default parameter file in the same run (the baseline)::

    .venv/bin/python benchmarks/bench_hostile_input.py        # best of 5 per input
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from sava_ros.errors import SavaError
from sava_ros.files import CONFIG_LIMIT, YAML_EVENT_LIMIT
from sava_ros.models.params import PlantParams, load_params, save_params
from sava_ros.road.measured import read_profile_csv

BOMB = (
    "model:\n  - &a ["
    + ", ".join(['"lol"'] * 9)
    + "]\n"
    + "".join(f"  - &{n} [" + ", ".join([f"*{p}"] * 9) + "]\n" for p, n in zip("abcdefgh", "bcdefghi", strict=True))
)


def best(call: Callable[[], object], repeat: int) -> tuple[float, str]:
    """Best wall time [s] of ``repeat`` calls, and what the last one answered."""
    answer, fastest = "", float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        try:
            call()
            answer = "loaded"
        except SavaError as err:
            answer = str(err)
        fastest = min(fastest, time.perf_counter() - t0)
    return fastest, answer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        save_params(PlantParams(), d / "default.yaml")
        (d / "bomb.yaml").write_text(BOMB)
        (d / "big.yaml").write_text("#" * (CONFIG_LIMIT + 1))
        (d / "many.yaml").write_text("[" + "0, " * (YAML_EVENT_LIMIT + 10) + "0]\n")
        cases: list[tuple[str, Callable[[], object]]] = [
            ("default parameter file (baseline)", lambda: load_params(d / "default.yaml")),
            (f"alias bomb ({len(BOMB)} bytes)", lambda: load_params(d / "bomb.yaml")),
            ("--params /dev/zero", lambda: load_params("/dev/zero")),
            ("one byte past the 4 MiB limit", lambda: load_params(d / "big.yaml")),
            (f"{YAML_EVENT_LIMIT + 12} YAML nodes", lambda: load_params(d / "many.yaml")),
            ("csv:/dev/zero road", lambda: read_profile_csv("/dev/zero")),
        ]
        base = None
        print(f"{'input':<36} {'time [ms]':>10} {'x baseline':>11}  answer")
        for name, call in cases:
            t, answer = best(call, args.repeat)
            answer = answer.replace(str(d), "TMP")
            base = base or t
            print(f"{name:<36} {1e3 * t:>10.2f} {t / base:>11.1f}  {answer}")


if __name__ == "__main__":
    main()
