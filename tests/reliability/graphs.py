"""What the reliability tests share: realtime graph specs, an RSS sampler, and bag read-back helpers."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sava_ros.bag import open_bag
from sava_ros.graph.launcher import NodeSpec, node_argv
from sava_ros.graph.runner import NodeSummary

#: The plant's watchdog in the fault tests [s]: larger than the default 5 ms so that a loaded 2-core
#: machine running four Python nodes at 1 kHz does not trip it during normal operation.
COMMAND_TIMEOUT_S = 0.05
#: The controller's staleness limit in the fault tests [s], for the same reason.
MAX_STATE_AGE_S = 0.05
REPO = Path(__file__).resolve().parents[2]
#: Realtime warm-up before the graph is considered running [states received].
WARMUP_STATES = 500


def recorder_spec(bag: Path, **params: Any) -> NodeSpec:
    return NodeSpec("recorder", node_argv("sava_ros.nodes.recorder", params={"path": str(bag), **params}))


def road_spec(duration: float) -> NodeSpec:
    return NodeSpec(
        "road",
        node_argv(
            "sava_ros.nodes.road", params={"mode": "realtime", "road": "white-noise", "duration": duration, "seed": 3}
        ),
    )


def controller_spec(*, subscribers: int = 1) -> NodeSpec:
    return NodeSpec(
        "controller",
        node_argv(
            "sava_ros.nodes.controller",
            params={"mode": "realtime", "max_state_age": MAX_STATE_AGE_S, "min_subscribers": subscribers},
        ),
    )


def plant_spec(
    duration: float, *, subscribers: int = 1, finishes: bool = True, summary: Path | None = None
) -> NodeSpec:
    params: dict[str, Any] = {
        "mode": "realtime",
        "duration": duration,
        "command_timeout": COMMAND_TIMEOUT_S,
        "min_state_subscribers": subscribers,
        "start_timeout": 60.0,
    }
    if summary is not None:
        params["summary_path"] = str(summary)
    return NodeSpec("plant", node_argv("sava_ros.nodes.plant", params=params), finishes=finishes)


def graph_specs(bag: Path | None, duration: float, *, summary: Path | None = None) -> list[NodeSpec]:
    """Recorder (if ``bag``), road, controller, plant (its run summary to ``summary``): the realtime graph
    at 1 kHz."""
    subs = 2 if bag is not None else 1
    rec = [recorder_spec(bag)] if bag is not None else []
    return [
        *rec,
        road_spec(duration),
        controller_spec(subscribers=subs),
        plant_spec(duration, subscribers=subs, summary=summary),
    ]


def vm_rss_kib(pid: int) -> int | None:
    """Resident memory of a process [KiB] from /proc/PID/status, or None once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


@dataclass
class RssSampler:
    """Samples VmRSS of each named pid every ``period`` seconds in a thread (a context manager)."""

    pids: Mapping[str, int]
    period: float = 1.0
    samples: dict[str, list[tuple[float, int]]] = field(default_factory=dict)
    _stop: threading.Event = field(default_factory=threading.Event)
    _t0: float = field(default_factory=time.monotonic)
    _thread: threading.Thread | None = None

    def _run(self) -> None:
        while not self._stop.is_set():
            for name, pid in self.pids.items():
                rss = vm_rss_kib(pid)
                if rss is not None:
                    self.samples.setdefault(name, []).append((self.now(), rss))
            self._stop.wait(self.period)

    def now(self) -> float:
        """Sampler time [s]: seconds since the sampler was created."""
        return time.monotonic() - self._t0

    def __enter__(self) -> RssSampler:
        self._thread = threading.Thread(target=self._run, name="rss", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def growth_mib_per_min(self, name: str, t_from: float, t_to: float) -> tuple[float, float]:
        """RSS growth [MiB/min] over sampler times [t_from, t_to]: (least-squares slope, peak growth).

        The peak growth compares the highest RSS of the last third of the window with that of the first
        third: allocators and the recorder's chunk buffer make RSS a sawtooth whose peaks stay level unless
        memory leaks, so it is the robust figure on a short run; the slope is reported beside it.
        """
        pts = np.array([(t, r) for t, r in self.samples.get(name, []) if t_from <= t <= t_to], dtype=float)
        if len(pts) < 6:
            raise AssertionError(f"{name}: only {len(pts)} RSS samples in [{t_from:.1f}, {t_to:.1f}] s")
        slope_kib_s = np.polyfit(pts[:, 0], pts[:, 1], 1)[0]
        third = len(pts) // 3
        head, tail = pts[:third], pts[-third:]
        dt_min = (tail[:, 0].mean() - head[:, 0].mean()) / 60.0
        peak = (tail[:, 1].max() - head[:, 1].max()) / 1024.0 / dt_min
        return float(slope_kib_s * 60.0 / 1024.0), float(peak)


def wait_for_states(context: object, n: int, timeout: float = 60.0) -> None:
    """Block until ``n`` /sava/state messages arrived in this process: the graph is running."""
    count_states(context, timeout, stop_at=n)


def count_states(
    context: object, duration: float, *, stop_at: int | None = None, on_message: Callable[[Any], None] | None = None
) -> int:
    """Count /sava/state messages received here for ``duration`` seconds (or until ``stop_at``)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from sava_ros.contract import STATE
    from sava_ros.nodes.messages import qos_profile

    node = rclpy.create_node("state_watch", context=context)
    got = [0]

    def cb(msg: Any) -> None:
        got[0] += 1
        if on_message is not None:
            on_message(msg)

    node.create_subscription(JointState, STATE.name, cb, qos_profile(STATE.qos))
    exe = SingleThreadedExecutor(context=context)
    exe.add_node(node)
    deadline = time.monotonic() + duration
    try:
        while time.monotonic() < deadline and (stop_at is None or got[0] < stop_at):
            exe.spin_once(timeout_sec=0.05)
    finally:
        exe.shutdown()
        node.destroy_node()
    if stop_at is not None:
        assert got[0] >= stop_at, f"the graph did not start: {got[0]} of {stop_at} states in {duration:g} s"
    return got[0]


def topic_counts(bag: Path, *, strict: bool = True) -> dict[str, int]:
    """Messages per topic, counted by reading every message (not from the metadata)."""
    counts: dict[str, int] = {}
    for m in open_bag(bag).messages(strict=strict):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return counts


def diagnostics(bag: Path, name: str, *, strict: bool = True) -> list[tuple[int, str, str, dict[str, str]]]:
    """(log time [ns], level, message, values) of every recorded /diagnostics status called ``name``."""
    b = open_bag(bag)
    out = []
    for m in b.messages(["/diagnostics"], strict=strict):
        for status in b.decode(m).status:
            if status.name == name:
                level = status.level if isinstance(status.level, int) else int.from_bytes(status.level, "little")
                out.append((m.log_time_ns, str(level), status.message, {kv.key: kv.value for kv in status.values}))
    return out


def plant_summary(path: Path) -> dict[str, Any]:
    """The figures of the plant's run summary file (``summary_path``)."""
    return NodeSummary.load(path).report


def state_valves(bag: Path, *, strict: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(receive times [s], valve areas (N, 2)) of the recorded /sava/state, in receive order."""
    b = open_bag(bag)
    t, a = [], []
    for m in b.messages(["/sava/state"], strict=strict):
        d = b.decode(m)
        t.append(m.log_time_ns * 1e-9)
        a.append([d.position[d.name.index("valve_seat")], d.position[d.name.index("valve_suspension")]])
    return np.array(t), np.array(a).reshape(-1, 2)


def command_send_times(bag: Path, *, strict: bool = True) -> np.ndarray:
    """Send times [s] of the recorded /sava/valve_cmd, sorted."""
    return np.sort([m.publish_time_ns * 1e-9 for m in open_bag(bag).messages(["/sava/valve_cmd"], strict=strict)])


def command_receive_times(bag: Path, *, strict: bool = True) -> np.ndarray:
    """Receive (log) times [s] of the recorded /sava/valve_cmd at the recorder, sorted."""
    return np.sort([m.log_time_ns * 1e-9 for m in open_bag(bag).messages(["/sava/valve_cmd"], strict=strict)])


def sava(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    """The ``sava`` command line in a subprocess (exit code, stdout, stderr)."""
    return subprocess.run(
        [sys.executable, "-m", "sava_ros.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=REPO,
        check=False,
    )
