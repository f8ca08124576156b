"""Soak: the realtime graph at 1 kHz with recording, left running. Nothing is lost in the bag, no node's
resident memory grows, and the deadline-miss rate is reported.

1 minute in the default suite, 10 minutes under ``-m slow``. Run with ``-s`` to see the figures.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from sava_ros.graph.launcher import Launcher
from tests.reliability.graphs import RssSampler, diagnostics, graph_specs, plant_summary, topic_counts

pytestmark = pytest.mark.ros

#: RSS is only judged after this much running time [s]: imports, DDS discovery, numba caches and the
#: first allocations of the message pools settle in the first seconds.
WARMUP_S = 10.0
#: Generous leak bound on the peak growth [MiB/min]: a leak of one message per period (~200 B at 1 kHz) is ~11 MiB/min.
RSS_GROWTH_LIMIT_MIB_MIN = 5.0
#: The recorder's bound on a run of at most SHORT_RUN_S [MiB/min]: its DDS reader histories
#: (RECORDER_DEPTH samples per topic, ~300 B each) most likely grow to the largest backlog
#: seen so far, which a loaded machine still raises in the first half minute (measured 2.5-5.5 MiB/min
#: over the 20 s run's 10 s window); the 10-minute soak holds it to RSS_GROWTH_LIMIT_MIB_MIN (measured
#: 0.1-0.4 MiB/min).
RECORDER_SHORT_RUN_LIMIT_MIB_MIN = 15.0
SHORT_RUN_S = 60.0
#: The recorder is stopped this long after the plant ended [s], so that the controller's last
#: /diagnostics (1 s period), which holds its final command count, is in the bag.
TAIL_S = 2.5
#: Start-up allowance on top of the run's duration [s] (discovery on a loaded 2-core machine).
START_ALLOWANCE_S = 60.0


def soak(tmp_path: Path, launch: Callable[..., Launcher], duration: float) -> None:
    bag = tmp_path / "soak"
    summary_file = tmp_path / "plant.json"
    graph = launch(graph_specs(bag, duration, summary=summary_file))
    with RssSampler(graph.pids) as rss:
        deadline = time.monotonic() + START_ALLOWANCE_S
        while not any("running" in line for line in graph.tail("plant")) and time.monotonic() < deadline:
            graph.check()
            time.sleep(0.05)
        t_running = rss.now()
        graph.wait(timeout=duration + START_ALLOWANCE_S)
        t_end = rss.now()
        time.sleep(TAIL_S)
    summary = plant_summary(summary_file)
    codes = graph.stop()
    assert codes["recorder"] == 0, graph.tail("recorder")

    counts = topic_counts(bag)  # strict: a clean, closed bag
    ctrl = diagnostics(bag, "sava/controller")
    commands = int(ctrl[-1][3]["commands"])
    steps, misses = int(summary["steps"]), int(summary["deadline_misses"])
    states = counts["/sava/state"]
    print(
        f"\nsoak {duration:g} s at 1 kHz: plant steps {steps}, deadline misses {misses} "
        f"(rate {summary['deadline_miss_rate']:.4%}), latency p50 {summary['latency_p50_ms']} ms "
        f"p99 {summary['latency_p99_ms']} ms, watchdog timeouts {summary['watchdog_timeouts']}"
    )
    print(
        f"  bag: /sava/state {states} (plant ticks between {steps - misses} and {steps}), "
        f"/sava/valve_cmd {counts['/sava/valve_cmd']} (controller commands {commands}), "
        f"/sava/road {counts.get('/sava/road', 0)}"
    )
    received = sum(int(ctrl[-1][3][k]) for k in ("commands", "stale_skips", "rejected_states"))
    plant_got = int(summary["commands_accepted"]) + sum(v for k, v in summary.items() if k.startswith("rejected_"))
    print(f"  plant received {plant_got} commands of the controller's {commands}")
    print(f"  controller received {received} states; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    growth = {}
    for name in graph.pids:
        slope, peak = rss.growth_mib_per_min(name, t_running + WARMUP_S, t_end)
        first, last = rss.samples[name][0][1], rss.samples[name][-1][1]
        growth[name] = peak
        print(
            f"  RSS {name}: {first / 1024:.1f} -> {last / 1024:.1f} MiB; after warm-up: peak growth "
            f"{peak:+.3f} MiB/min, slope {slope:+.3f} MiB/min"
        )

    assert steps == round(duration * 1000)
    # One state per plant tick; a tick that catches up on missed periods takes several steps.
    assert steps - misses <= states <= steps, "the bag lost /sava/state messages"
    assert states >= received, "the bag holds fewer /sava/state messages than the controller received"
    assert counts["/sava/valve_cmd"] == commands, "the bag lost /sava/valve_cmd messages"
    assert 0.0 <= float(summary["deadline_miss_rate"]) < 1.0
    for name, slope in growth.items():
        short = name == "recorder" and duration <= SHORT_RUN_S
        limit = RECORDER_SHORT_RUN_LIMIT_MIB_MIN if short else RSS_GROWTH_LIMIT_MIB_MIN
        assert slope < limit, f"{name}: RSS grows {slope:.2f} MiB/min after warm-up (limit {limit:g})"


def test_soak_1min(tmp_path: Path, launch: Callable[..., Launcher]) -> None:
    soak(tmp_path, launch, 60.0)


@pytest.mark.slow
def test_soak_10min(tmp_path: Path, launch: Callable[..., Launcher]) -> None:
    soak(tmp_path, launch, 600.0)
