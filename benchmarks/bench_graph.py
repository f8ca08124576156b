"""Benchmark of the node graph on the node runtime, recorder on, beside a bare rclpy round trip of the same run.

Baseline (measured first, in the same run): two processes, one publishes a 13-entry JointState as
serialized bytes, the other echoes it back, both on a bare wait-set loop (``_rclpy.WaitSet`` +
``take_message``, rclpy's own ``wait_for_message`` pattern): the floor of one cross-process round trip
here. Every graph figure is printed with its ratio to it.

Cases (all with the recorder, as a user runs the graph):
- lockstep across processes and composed in one process: steps/s (a lockstep step is one state ->
  command round trip plus the plant's step), ratio = steps/s / baseline round trips/s;
- realtime at 500 Hz, 1 kHz and 2 kHz for ``--rt-duration`` s with the ``--rt`` hygiene preset (and 1 kHz
  without it): state-to-command latency p50/p99 (the command's receive time minus the answered state's
  stamp), the share of periods whose command had not arrived by the next tick, deadline misses, the
  plant's tick lateness p99, messages sent but missing from the bag, and each node's CPU per period;
- the live view's cost: the lockstep (separate processes) and the realtime 1 kHz ``--rt`` runs again with
  ``sava-foxglove`` running and one Foxglove WebSocket client (tests/foxglove_client.py) subscribed to every
  topic and reading everything, each printed with its ratio to the same run without them (measured above,
  in the same invocation), and the share of the served messages the client received.

Run on a quiet machine (check ``uptime`` first; the load is printed):
    .venv/bin/python benchmarks/bench_graph.py [--duration 10] [--rt-duration 60] [--rates 500 1000 2000]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import struct
import sys
import tempfile
import threading
import time
from pathlib import Path

from sava_ros.graph.domain import allocate_domain
from sava_ros.graph.launcher import Launcher, NodeSpec
from sava_ros.graph.runner import GraphConfig, GraphRun, run_graph, with_rt_preset
from sava_ros.models.params import PlantParams
from sava_ros.runconfig import (
    ControllerRunConfig,
    FoxgloveRunConfig,
    PlantRunConfig,
    RecorderRunConfig,
    RoadRunConfig,
)
from sava_ros.timebase import MAX_TIME_S

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' Foxglove protocol client
from tests.foxglove_client import FoxgloveClient, free_port

ROUNDS = 3000
N_ENTRIES = 13


# ------------------------------------------------------------------------------------ baseline


def _bare_loop(role: str, rounds: int) -> None:
    """One side of the bare round trip (a child process for the echo, this process for the driver)."""
    import numpy as np
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from sava_ros.contract import CONTROL_QOS, STATE, VALVE_CMD
    from sava_ros.nodes.messages import joint_state, qos_profile

    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node(f"bench_bare_{role}")
    qos = qos_profile(CONTROL_QOS)
    ping, pong = (STATE.name, VALVE_CMD.name) if role == "driver" else (VALVE_CMD.name, STATE.name)
    pub = node.create_publisher(JointState, ping, qos)
    sub = node.create_subscription(JointState, pong, lambda _m: None, qos, raw=True)
    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    names = [f"j{i}" for i in range(N_ENTRIES)]
    data = serialize_message(joint_state(names, np.arange(N_ENTRIES) * 1.0, np.ones(N_ENTRIES), np.ones(N_ENTRIES)))
    h, ph = sub.handle, pub.handle

    def take(timeout_ns: int) -> bytes | None:
        ws.clear_entities()
        ws.add_subscription(h)
        ws.wait(timeout_ns)
        got = h.take_message(JointState, True)
        return None if got is None else got[0]

    def ping(k: int) -> bytes:
        buf = bytearray(data)
        struct.pack_into("<I", buf, 8, k)  # header.stamp.nanosec carries the round's number
        return bytes(buf)

    try:
        if role == "echo":  # sends back what it got, bytes untouched
            while True:
                if (got := take(5_000_000_000)) is not None:
                    ph.publish_raw(got)
        else:
            while pub.get_subscription_count() < 1 or node.count_publishers(pong) < 1:
                time.sleep(0.05)
            while take(200_000_000) is None:  # the first answer proves the echo's subscription is matched
                ph.publish_raw(ping(0))
            time.sleep(0.2)
            while take(0) is not None:  # answers to the repeated first pings
                pass
            periods = []
            for k in range(1, rounds + 1):
                t0 = time.perf_counter_ns()
                ph.publish_raw(ping(k))
                while (got := take(1_000_000_000)) is None or struct.unpack_from("<I", got, 8)[0] != k:
                    if got is None:
                        raise RuntimeError(f"no answer to round {k} within 1 s")
                periods.append(time.perf_counter_ns() - t0)
            print(" ".join(str(p) for p in periods), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def bare_round_trip(rounds: int, *, hold_cpu_latency: bool = False) -> tuple[float, float, float]:
    """(round trips/s, p50 us, p99 us) of the bare two-process wait-set round trip; with
    ``hold_cpu_latency`` the driver holds /dev/cpu_dma_latency at 0 while it measures (``rt.cpu_dma_latency_us``)."""
    import subprocess

    with allocate_domain() as lease:
        env = lease.env()
        echo = NodeSpec("echo", (sys.executable, __file__, "--bare", "echo"))
        hold = ["--hold-cpu-latency"] if hold_cpu_latency else []
        with Launcher([echo], env=env, sink=lambda _line: None):
            out = subprocess.run(
                [sys.executable, __file__, "--bare", "driver", "--rounds", str(rounds), *hold],
                env=env,
                capture_output=True,
                text=True,
                timeout=120,
                check=True,
            ).stdout
    periods = sorted(int(p) for p in out.split()[rounds // 10 :])
    mean = statistics.fmean(periods)
    return 1e9 / mean, periods[len(periods) // 2] / 1e3, periods[int(0.99 * (len(periods) - 1))] / 1e3


# -------------------------------------------------------------------------------------- stages


def stage_costs(n: int = 20000) -> dict[str, float]:
    """Per-step cost [us] of each pure stage of a lockstep step, in this process, no transport."""
    import numpy as np

    from sava_ros.bag.cdr import JointStateCodec
    from sava_ros.contract import VALVE_ENTRIES, StateReader, StateWriter, state_names
    from sava_ros.control import make_controller
    from sava_ros.models.layout import layout_for
    from sava_ros.sim.loops import PlantLoop

    p = PlantParams()
    loop = PlantLoop(p, mode="lockstep", duration=MAX_TIME_S, command_timeout=0.005)
    names = state_names(layout_for(p.model))
    state = JointStateCodec(names, len(names), len(names), len(names))
    writer = StateWriter(p, state.position, state.velocity, state.effort)
    cmd = JointStateCodec(VALVE_ENTRIES, 2, 0, 0)
    reader = StateReader(layout_for(p.model))
    ctrl = make_controller("lyapunov", p, "both")
    x = np.zeros(layout_for(p.model).size)
    areas = loop.guard.failsafe.copy()
    loop.offer_road(0, (0.0, 0.0))
    data = state.encode(0)
    cmd_data = cmd.encode(0)

    def timed(fn) -> float:  # type: ignore[no-untyped-def]
        fn()
        t0 = time.perf_counter_ns()
        for _ in range(n):
            fn()
        return (time.perf_counter_ns() - t0) / n / 1e3

    def decode_state() -> None:
        state.decode(data)
        reader.read(state.position, state.velocity, state.effort, x)

    def state_message() -> None:
        loop.write_state(writer)
        state.encode(1)

    return {
        "plant: decode command": timed(lambda: cmd.decode(cmd_data)),
        "plant: safety guard": timed(lambda: loop.guard.submit(areas, 0.0)),
        "plant: integrate one period (10 substeps)": timed(lambda: loop.plant.advance(areas, (0.0, 0.0))),
        "plant: state message (kinematics + encode)": timed(state_message),
        "controller: decode state": timed(decode_state),
        "controller: Lyapunov law": timed(lambda: ctrl.compute(0.0, x)),
        "controller: encode command": timed(lambda: cmd.encode(1)),
    }


# --------------------------------------------------------------------------------------- graph


def config(mode: str, duration: float, rate_hz: float, bag: Path) -> GraphConfig:
    base = PlantParams()
    params = base.replace(
        integration=dataclasses.replace(
            base.integration, control_rate_hz=rate_hz, substeps=max(1, round(10 * 1000 / rate_hz))
        )
    )
    return GraphConfig(
        params=params,
        plant=PlantRunConfig(mode=mode, duration=duration, command_timeout=max(0.005, 5.0 / rate_hz)),
        controller=ControllerRunConfig(mode=mode, max_state_age=max(0.005, 5.0 / rate_hz)),
        road=RoadRunConfig(mode=mode, road="white-noise", duration=duration, rate_hz=rate_hz),
        recorder=RecorderRunConfig(path=str(bag)),
    )


def with_live_view(cfg: GraphConfig) -> tuple[GraphRun, float]:
    """Run ``cfg`` with ``sava-foxglove`` and one client that subscribes to every topic and reads everything;
    (the run, the share of the messages the node served that the client received)."""
    live = dataclasses.replace(cfg, foxglove=FoxgloveRunConfig(port=free_port()))
    assert live.foxglove is not None
    got: dict[str, int] = {}

    def client() -> None:  # connects as soon as the server is up (the graph waits for the node, not for it)
        c = FoxgloveClient.open(live.foxglove.url(), timeout=120.0, retry_s=0.005, keep=False)
        try:
            c.wait_for(lambda: len(c.channels) >= len(live.foxglove.served_topics), 30.0)
            c.subscribe(sorted(c.channels))
            c.read_until_closed()
            got.update(c.counts)
        finally:
            c.close()

    thread = threading.Thread(target=client, daemon=True)
    thread.start()
    run = run_graph(live, sink=lambda _line: None)
    thread.join(timeout=60.0)
    served = sum(run.nodes["foxglove"].taken.values())
    return run, sum(got.values()) / max(1, served)


def cpu_text(run: GraphRun) -> str:
    return ", ".join(f"{k} {v:.0f}" for k, v in run.cpu_per_period_us().items())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds of each lockstep run")
    ap.add_argument("--rt-duration", type=float, default=60.0, help="seconds of each realtime run")
    ap.add_argument("--rates", type=float, nargs="+", default=[500.0, 1000.0, 2000.0])
    ap.add_argument("--rounds", type=int, default=ROUNDS)
    ap.add_argument("--bare", choices=["echo", "driver"], help=argparse.SUPPRESS)
    ap.add_argument("--hold-cpu-latency", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.bare:
        if args.hold_cpu_latency:
            from sava_ros.realtime.hygiene import apply_hygiene

            apply_hygiene(cpu_dma_latency_us=0)  # held by this process until it exits
        _bare_loop(args.bare, args.rounds)
        return 0
    quiet = lambda _line: None  # noqa: E731
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs at start")
    rate, p50, p99 = bare_round_trip(args.rounds)
    print(
        f"baseline: bare rclpy round trip (2 processes, wait sets, raw {N_ENTRIES}-entry JointState): "
        f"{rate:,.0f} round trips/s, p50 {p50:.0f} us, p99 {p99:.0f} us"
    )
    held = bare_round_trip(args.rounds, hold_cpu_latency=True)
    print(
        f"  the same with /dev/cpu_dma_latency held at 0: {held[0]:,.0f} round trips/s, p50 {held[1]:.0f} us, "
        f"p99 {held[2]:.0f} us (CPUs kept out of idle states; rt.cpu_dma_latency_us)"
    )
    stages = stage_costs()
    print("per-step work of a lockstep step without transport [us]:")
    for name, us in stages.items():
        print(f"  {name:46s} {us:7.1f}")
    total = sum(stages.values())
    print(
        f"  {'sum':46s} {total:7.1f}  (+ the bare round trip p50 {p50:.0f} us = {total + p50:.0f} us: a step's floor)"
    )
    without: dict[str, GraphRun] = {}
    with tempfile.TemporaryDirectory(prefix="bench_graph_") as tmp:
        for label, single in (("lockstep, separate processes", False), ("lockstep, composed (one process)", True)):
            run = without[label] = run_graph(
                config("lockstep", args.duration, 1000.0, Path(tmp) / label.split()[1]),
                sink=quiet,
                single_process=single,
            )
            s = run.plant
            print(
                f"{label:34s} {s.steps_per_s:8,.0f} steps/s = {s.steps_per_s / rate:.2f} x baseline; round trip "
                f"p50 {1e3 * s.latency_p50_ms:.0f} us ({1e3 * s.latency_p50_ms / p50:.2f} x), p99 "
                f"{1e3 * s.latency_p99_ms:.0f} us; unrecorded {sum(run.unrecorded().values())}; CPU/period us: "
                f"{cpu_text(run)}"
            )
        cases = [(r, True) for r in args.rates] + [(1000.0, False)]
        for hz, hygiene in cases:
            cfg = config("realtime", args.rt_duration, hz, Path(tmp) / f"rt_{hz:g}_{hygiene}")
            run = run_graph(with_rt_preset(cfg) if hygiene else cfg, sink=quiet)
            if hz == 1000.0 and hygiene:
                without["realtime 1 kHz --rt"] = run
            s = run.plant
            tick = run.nodes["plant"].tick or {}
            print(
                f"realtime {hz:6.0f} Hz{' --rt' if hygiene else '     '}: latency p50 {1e3 * s.latency_p50_ms:.0f} us "
                f"({1e3 * s.latency_p50_ms / p50:.2f} x baseline) p99 {1e3 * s.latency_p99_ms:.0f} us "
                f"({1e3 * s.latency_p99_ms / p99:.2f} x) max {s.latency_max_ms:.2f} ms; periods without a command "
                f"{s.periods_without_command} ({100 * s.period_without_command_rate:.3f} %); deadline misses "
                f"{s.deadline_misses} ({100 * s.deadline_miss_rate:.3f} %); tick late p99 "
                f"{1e3 * float(tick.get('tick_late_p99_ms', float('nan'))):.0f} us; unrecorded "
                f"{sum(run.unrecorded().values())}; CPU/period us: {cpu_text(run)}; "
                f"hygiene: {run.nodes['plant'].runtime.get('rt_applied')}"
            )
        print("live view: sava-foxglove + one Foxglove client reading every topic, vs the same run above without:")
        base = without["lockstep, separate processes"].plant
        run, share = with_live_view(config("lockstep", args.duration, 1000.0, Path(tmp) / "lockstep_foxglove"))
        s = run.plant
        print(
            f"  lockstep, separate processes: {s.steps_per_s:8,.0f} steps/s = {s.steps_per_s / base.steps_per_s:.2f} x "
            f"without; round trip p50 {1e3 * s.latency_p50_ms:.0f} us "
            f"({s.latency_p50_ms / base.latency_p50_ms:.2f} x); "
            f"client received {100 * share:.1f} % of the served messages; CPU/period us: {cpu_text(run)}"
        )
        base = without["realtime 1 kHz --rt"].plant
        cfg = with_rt_preset(config("realtime", args.rt_duration, 1000.0, Path(tmp) / "rt_foxglove"))
        run, share = with_live_view(cfg)
        s = run.plant
        print(
            f"  realtime 1000 Hz --rt: latency p50 {1e3 * s.latency_p50_ms:.0f} us "
            f"({s.latency_p50_ms / base.latency_p50_ms:.2f} x without) p99 {1e3 * s.latency_p99_ms:.0f} us "
            f"({s.latency_p99_ms / base.latency_p99_ms:.2f} x); periods without a command "
            f"{100 * s.period_without_command_rate:.3f} % (without: {100 * base.period_without_command_rate:.3f} %); "
            f"deadline misses {s.deadline_misses} (without: {base.deadline_misses}); client received "
            f"{100 * share:.1f} % of the served messages; CPU/period us: {cpu_text(run)}"
        )
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
