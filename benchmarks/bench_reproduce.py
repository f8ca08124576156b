"""Benchmark of ``sava reproduce``: total wall time and the cost per simulation against a bare ``simulate``.

The full reproduction (grid, controller comparison, sensitivity variants, tables, figures) runs into a
temporary directory. In the same process one bare ``simulate`` call of each road (the Lyapunov
controller, case 4, lumped model; the median of REPEATS after a warm-up) is timed, and the reproduction's
time per simulation is printed as a ratio against the bare call of the same mix of swell and white-noise
runs: the overhead of everything that is not integration (metrics, H1, ISO weighting, figures, JSON).

Run: .venv/bin/python benchmarks/bench_reproduce.py [--quick]
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from sava_ros.analysis.experiments import PAPER_CONTROLLER, ExperimentConfig, plan
from sava_ros.analysis.paper import Road
from sava_ros.analysis.pipeline import reproduce
from sava_ros.analysis.sensitivity import VARIANTS, variant_keys
from sava_ros.control.base import Case
from sava_ros.control.registry import make_controller
from sava_ros.models.params import PlantParams
from sava_ros.sim.simulate import simulate

REPEATS = 5
#: The brief's limit on the 2-core machine [s].
LIMIT_S = 120.0


def bare_simulate(config: ExperimentConfig, road: Road) -> float:
    """Median wall time [s] of one bare simulate call on ``road`` (road built outside the timing)."""
    params = PlantParams()
    profile = config.road(road)
    times = []
    for _ in range(REPEATS + 1):
        controller = make_controller(PAPER_CONTROLLER, params, Case.BOTH)
        t0 = time.perf_counter()
        simulate(params, profile, controller, duration=config.duration(road))
        times.append(time.perf_counter() - t0)
    return statistics.median(times[1:])


def main() -> int:
    config = ExperimentConfig.quick() if "--quick" in sys.argv[1:] else ExperimentConfig()
    keys = plan(config.controllers) + [k for v in VARIANTS for k in variant_keys(v)]
    n_swell = sum(k.road is Road.SWELL for k in keys)
    n_noise = len(keys) - n_swell
    with tempfile.TemporaryDirectory() as tmp:
        outcome = reproduce(Path(tmp), config)
    swell, noise = bare_simulate(config, Road.SWELL), bare_simulate(config, Road.WHITE_NOISE)
    per_sim = outcome.elapsed / outcome.n_runs
    bare_mix = (n_swell * swell + n_noise * noise) / (n_swell + n_noise)
    print(
        f"sava reproduce ({'quick' if '--quick' in sys.argv else 'full'}): {outcome.elapsed:.1f} s for "
        f"{outcome.n_runs} simulations ({n_swell} swell {config.swell_duration:g} s, {n_noise} white noise "
        f"{config.noise_duration:g} s); limit {LIMIT_S:g} s: {'OK' if outcome.elapsed < LIMIT_S else 'EXCEEDED'}"
    )
    print(
        f"bare simulate: swell {1e3 * swell:.1f} ms, white noise {1e3 * noise:.1f} ms; "
        f"same mix {1e3 * bare_mix:.1f} ms per run"
    )
    print(
        f"time per simulation in reproduce: {1e3 * per_sim:.1f} ms = {per_sim / bare_mix:.2f} x a bare "
        f"simulate call of the same mix ({per_sim / noise:.2f} x one bare white-noise call)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
