"""The pure parts of the node runtime: absolute deadlines, their statistics, and real-time hygiene."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from sava_ros.realtime.clock import Schedule, monotonic_ns, sleep_until_ns
from sava_ros.realtime.hygiene import apply_hygiene

#: An absolute-deadline sleep must not return early, and on an idle core wakes within this much [ns]
#: (generous: a loaded 2-core CI machine).
WAKE_SLACK_NS = 20_000_000


def test_sleep_until_an_absolute_deadline_never_returns_early() -> None:
    for delay_ns in (0, 200_000, 2_000_000):
        deadline = monotonic_ns() + delay_ns
        sleep_until_ns(deadline)
        now = monotonic_ns()
        assert deadline <= now < deadline + WAKE_SLACK_NS
    past = monotonic_ns() - 1_000_000_000
    t0 = time.perf_counter()
    sleep_until_ns(past)  # a past deadline returns at once
    assert time.perf_counter() - t0 < 0.01


def test_schedule_keeps_the_grid_and_counts_skipped_deadlines() -> None:
    s = Schedule(1_000_000, t0_ns=0)
    assert s.deadline(0) == 0 and s.next_deadline(now_ns=100) == 1_000_000  # on time: the next one
    assert s.next_deadline(now_ns=1_500_000) == 2_000_000 and s.missed == 0  # late within a period: no skip
    # the last deadline returned was 2 ms; at 5.4 ms the deadlines of 3, 4 and 5 ms have passed: skipped
    assert s.next_deadline(now_ns=5_400_000) == 6_000_000
    assert s.missed == 3
    assert s.woke(6_000_000, now_ns=6_250_000) == 250_000
    diag = s.diagnostics()
    assert diag["ticks"] == 1 and diag["missed_deadlines"] == 3
    assert diag["tick_late_p50_ms"] == pytest.approx(0.25)


def test_schedule_refuses_a_non_positive_period() -> None:
    with pytest.raises(ValueError, match="period"):
        Schedule(0)


def test_nothing_asked_means_nothing_applied() -> None:
    report = apply_hygiene()
    assert report.applied == [] and report.refused == []
    assert report.diagnostics() == {"rt_applied": "none", "rt_refused": "none"}


def test_unavailable_cpus_are_refused_in_one_line_and_the_rest_applies() -> None:
    # in a child process: affinity, the scheduler and the collector are process state
    code = """
import gc, os, json
from sava_ros.realtime.hygiene import apply_hygiene
cpu = min(os.sched_getaffinity(0))
ok = apply_hygiene(cpus=(cpu,), freeze_gc=True)
assert os.sched_getaffinity(0) == {cpu}, os.sched_getaffinity(0)
assert not gc.isenabled() and gc.get_freeze_count() > 0
bad = apply_hygiene(cpus=(4096,))
print(json.dumps({"ok": ok.applied, "ok_refused": ok.refused, "bad": bad.refused}))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    import json

    out = json.loads(proc.stdout)
    assert out["ok_refused"] == []
    assert any(line.startswith("cpu affinity [") for line in out["ok"])
    assert any(line.startswith("gc frozen") for line in out["ok"])
    assert len(out["bad"]) == 1 and "CPUs [4096] are not available" in out["bad"][0]


def test_fifo_priority_and_memory_lock_are_applied_or_refused_with_a_reason() -> None:
    code = """
import json, os
from sava_ros.realtime.hygiene import apply_hygiene
r = apply_hygiene(priority=10, lock_memory=True)
policy = os.sched_getscheduler(0)
print(json.dumps({"applied": r.applied, "refused": r.refused, "fifo": policy == os.SCHED_FIFO}))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    import json

    out = json.loads(proc.stdout)
    fifo_lines = [x for x in out["applied"] + out["refused"] if x.startswith("SCHED_FIFO priority 10")]
    assert len(fifo_lines) == 1  # said once, either way
    assert out["fifo"] == (fifo_lines[0] in out["applied"])  # applied means the scheduler really changed
    if fifo_lines[0] in out["refused"]:
        assert "CAP_SYS_NICE" in fifo_lines[0]
    mlock = [x for x in out["applied"] + out["refused"] if x.startswith("mlockall")]
    assert len(mlock) == 1
    if os.geteuid() == 0:
        assert mlock[0] in out["applied"]


def test_the_cpu_wake_latency_request_is_held_or_refused_with_a_reason() -> None:
    code = """
import json
from sava_ros.realtime import hygiene
r = hygiene.apply_hygiene(cpu_dma_latency_us=0)
print(json.dumps({"applied": r.applied, "refused": r.refused, "held": len(hygiene._PM_QOS_FDS)}))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    import json

    out = json.loads(proc.stdout)
    lines = [x for x in out["applied"] + out["refused"] if x.startswith("cpu_dma_latency 0 us")]
    assert len(lines) == 1
    assert out["held"] == (1 if lines[0] in out["applied"] else 0)  # the request lives as long as its fd
