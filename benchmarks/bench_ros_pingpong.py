"""Measure the ROS transport the lockstep graph stands on: round trip, lockstep rate, raw subscriptions.

Run: ``.venv/bin/python benchmarks/bench_ros_pingpong.py [--rounds 2000]``. It allocates its own DDS
domain, starts the peer process with the graph launcher, and prints figures with ratios against the
baseline of the same run (SingleThreadedExecutor, two processes, deserialized messages). No assertions:
the numbers go into docs/ros_runtime.md.

Cases (the last row is the node runtime's own loop, from ``bench_graph.py``):
- ``rtt``: a 20-entry JointState goes to the peer and comes back unchanged (peer deserializes and
  republishes, or with ``raw`` forwards the serialized bytes untouched).
- ``lockstep``: the "plant" publishes a 20-entry state, the "controller" answers a 2-entry command, the plant
  converts it to arrays, advances a trivial state and publishes the next state. Across two processes and
  with both nodes in one process (one executor).
- ``sim time``: a ``use_sim_time`` node's clock before and after ``/clock`` messages, and how a 0.1 s timer
  fires when /clock jumps.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np
import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.task import Future
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState

from sava_ros.contract import CONTROL_QOS, STATE, VALVE_CMD
from sava_ros.graph.domain import allocate_domain
from sava_ros.graph.launcher import Launcher, NodeSpec
from sava_ros.nodes.runtime import (
    clock_msg,
    create_clock_publisher,
    joint_arrays,
    joint_state,
    now_ns,
    qos_profile,
    stamp_ns,
)


def _events() -> Executor:
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


#: Executors compared. EventsExecutor is only usable with spin_until_future_complete here: its spin()
#: never returns on shutdown or SIGINT and a peer spinning on it delivered nothing, so peers always use
#: the SingleThreadedExecutor and only the driving side varies.
EXECUTORS: dict[str, Callable[[], Executor]] = {"single": SingleThreadedExecutor, "events": _events}

N_ENTRIES = 20
NAMES = [f"j{i}" for i in range(N_ENTRIES)]
QOS = qos_profile(CONTROL_QOS)  # reliable, keep_last 100: what the control loop uses
# The benchmark reuses the contract's control-loop topics: ping = state, pong = valve command.
PING, PONG = STATE.name, VALVE_CMD.name


def state_msg(k: int, x: np.ndarray) -> JointState:
    return joint_state(NAMES, x, x, x, stamp_ns=k)


# ------------------------------------------------------------------------------------------ peer


class Echo(Node):
    """The peer: answers every ping with the same message (rtt) or with a 2-entry command (lockstep)."""

    def __init__(self, mode: str) -> None:
        super().__init__("bench_peer")
        self.pub = self.create_publisher(JointState, PONG, QOS)
        raw = mode == "raw"
        cb = {"echo": self.echo, "raw": self.pub.publish, "cmd": self.command}[mode]
        self.create_subscription(JointState, PING, cb, QOS, raw=raw)

    def echo(self, msg: JointState) -> None:
        self.pub.publish(msg)

    def command(self, msg: JointState) -> None:
        _names, pos, _v, _e, stamp = joint_arrays(msg)
        self.pub.publish(joint_state(["valve_seat", "valve_suspension"], pos[:2] * 1e-6, stamp_ns=stamp))


def peer_main(argv: list[str]) -> int:
    executor, mode = argv
    rclpy.init()
    node = Echo(mode)
    exe = EXECUTORS[executor]()
    exe.add_node(node)
    try:
        exe.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        exe.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# ---------------------------------------------------------------------------------------- driver


class Plant(Node):
    """Sends ``rounds`` pings, each one from the callback of the previous answer; records periods."""

    def __init__(self, rounds: int, advance: bool, name: str = "bench_plant") -> None:
        super().__init__(name)
        self.rounds, self.advance = rounds, advance
        self.x = np.linspace(0.0, 1.0, N_ENTRIES)
        self.k = 0
        self.periods: list[int] = []
        self.t_sent = 0
        self.done = Future()
        self.pub = self.create_publisher(JointState, PING, QOS)
        self.create_subscription(JointState, PONG, self.on_pong, QOS)
        self.kick = self.create_timer(0.2, self.send_first)

    def send_first(self) -> None:
        # Matched counts can include a peer of the previous case that discovery has not yet dropped, so
        # the first ping is repeated until an answer arrives; answers to repeats are ignored by stamp.
        if self.pub.get_subscription_count() and self.count_publishers(PONG):
            self.send()

    def send(self) -> None:
        self.t_sent = time.perf_counter_ns()
        self.pub.publish(state_msg(self.k, self.x))

    def on_pong(self, msg: JointState) -> None:
        if stamp_ns(msg.header.stamp) != self.k or self.done.done():
            return
        self.kick.cancel()
        self.periods.append(time.perf_counter_ns() - self.t_sent)
        if self.advance:
            _names, pos, _v, _e, _stamp = joint_arrays(msg)
            self.x = self.x + 1e-3 * pos.sum()
        self.k += 1
        if self.k >= self.rounds:
            self.done.set_result(True)
        else:
            self.send()


def run_cross(executor: str, mode: str, rounds: int, env: dict[str, str]) -> list[int]:
    """One case with the peer (SingleThreadedExecutor) in another process; returns periods [ns]."""
    spec = NodeSpec("peer", (sys.executable, __file__, "--peer", "single", mode))
    with Launcher([spec], env=env, sink=lambda line: None) as graph:
        rclpy.init()
        node = Plant(rounds, advance=mode == "cmd")
        exe = EXECUTORS[executor]()
        exe.add_node(node)
        try:
            exe.spin_until_future_complete(node.done, timeout_sec=120.0)
            graph.check()
        finally:
            exe.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
    return node.periods


def run_in_process(executor: str, rounds: int) -> list[int]:
    rclpy.init()
    plant, peer = Plant(rounds, advance=True), Echo("cmd")
    exe = EXECUTORS[executor]()
    exe.add_node(plant)
    exe.add_node(peer)
    try:
        exe.spin_until_future_complete(plant.done, timeout_sec=120.0)
    finally:
        exe.shutdown()
        plant.destroy_node()
        peer.destroy_node()
        rclpy.try_shutdown()
    return plant.periods


def conversion_cost(rounds: int) -> float:
    """Per-step cost [us] of building the 20-entry state + parsing a command, with no transport at all."""
    x = np.linspace(0.0, 1.0, N_ENTRIES)
    cmd = joint_state(["valve_seat", "valve_suspension"], [1e-6, 2e-6])
    t0 = time.perf_counter_ns()
    for k in range(rounds):
        state_msg(k, x)
        joint_arrays(cmd)
    return (time.perf_counter_ns() - t0) / rounds / 1e3


def serialization_cost(rounds: int) -> tuple[float, float]:
    """(serialize, deserialize) cost [us] of the 20-entry state."""
    msg = state_msg(1, np.linspace(0.0, 1.0, N_ENTRIES))
    data = serialize_message(msg)
    t0 = time.perf_counter_ns()
    for _ in range(rounds):
        serialize_message(msg)
    t1 = time.perf_counter_ns()
    for _ in range(rounds):
        deserialize_message(data, JointState)
    t2 = time.perf_counter_ns()
    return (t1 - t0) / rounds / 1e3, (t2 - t1) / rounds / 1e3


def sim_time_facts() -> list[str]:
    """What a use_sim_time node sees: its clock before/after /clock, and timer firings per /clock jump."""
    rclpy.init()
    owner = Node("bench_clock_owner")
    user = Node("bench_sim_user", parameter_overrides=[rclpy.parameter.Parameter("use_sim_time", value=True)])
    pub = create_clock_publisher(owner)
    fired: list[int] = []
    user.create_timer(0.1, lambda: fired.append(now_ns(user)))
    exe = SingleThreadedExecutor()
    exe.add_node(owner)
    exe.add_node(user)
    facts = [f"now() before any /clock: {now_ns(user)} ns"]
    try:
        deadline = time.monotonic() + 1.0  # discovery, and 10 timer periods of wall time without /clock
        while time.monotonic() < deadline or not pub.get_subscription_count():
            exe.spin_once(timeout_sec=0.05)
        facts.append(f"0.1 s timer during 1 s of wall time with no /clock: fired {len(fired)} times")
        for step, t_ns in enumerate(range(10_000_000, 1_000_000_001, 10_000_000)):  # 10 ms steps to 1 s
            pub.publish(clock_msg(t_ns))
            for _ in range(3):
                exe.spin_once(timeout_sec=0.01)
            if step == 0:
                facts.append(f"now() after /clock 10 ms: {now_ns(user)} ns")
        n_small = len(fired)
        pub.publish(clock_msg(2_000_000_000))  # one jump of 1 s = 10 timer periods
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end:
            exe.spin_once(timeout_sec=0.01)
        facts.append(f"0.1 s timer over 1 s of /clock in 10 ms steps: fired {n_small} times")
        facts.append(f"after one /clock jump of 1 s: fired {len(fired) - n_small} more time(s)")
        facts.append(f"timer callbacks saw sim times [ms]: {[t // 1_000_000 for t in fired]}")
    finally:
        exe.shutdown()
        owner.destroy_node()
        user.destroy_node()
        rclpy.try_shutdown()
    return facts


def summary(periods: list[int]) -> tuple[float, float, float]:
    """(median, p99, mean) in us, first 10% dropped as warm-up."""
    data = sorted(periods[len(periods) // 10 :])
    us = [p / 1e3 for p in data]
    return statistics.median(us), us[int(0.99 * (len(us) - 1))], statistics.fmean(us)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2000)
    parser.add_argument("--peer", nargs=2, metavar=("EXECUTOR", "MODE"), help=argparse.SUPPRESS)
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    if args.peer:
        return peer_main(args.peer)

    with allocate_domain() as lease:
        env = lease.env()
        os.environ.update(env)  # this process joins the same private domain
        print(
            f"domain {lease.domain_id}, {args.rounds} rounds per case, {N_ENTRIES}-entry JointState, "
            f"reliable keep_last {CONTROL_QOS.depth}"
        )
        cases: list[tuple[str, list[int]]] = []
        for executor in ("single", "events"):
            cases.append((f"rtt cross-process {executor}", run_cross(executor, "echo", args.rounds, env)))
            if executor == "single":
                cases.append((f"rtt cross-process {executor} raw peer", run_cross(executor, "raw", args.rounds, env)))
            cases.append((f"lockstep cross-process {executor}", run_cross(executor, "cmd", args.rounds, env)))
            cases.append((f"lockstep in-process {executor}", run_in_process(executor, args.rounds)))
        base = summary(cases[0][1])[0]
        print(f"\n{'case':44s} {'median us':>10s} {'p99 us':>9s} {'mean us':>9s} {'rate Hz':>9s} {'x base':>7s}")
        for name, periods in cases:
            med, p99, mean = summary(periods)
            print(f"{name:44s} {med:10.1f} {p99:9.1f} {mean:9.1f} {1e6 / mean:9.0f} {med / base:7.2f}")
        # the node runtime's primitive: a bare wait-set loop on both sides (benchmarks/bench_graph.py)
        from bench_graph import bare_round_trip

        rate, med, p99 = bare_round_trip(args.rounds)
        name = "rtt cross-process wait set, raw, both sides"
        print(f"{name:44s} {med:10.1f} {p99:9.1f} {1e6 / rate:9.1f} {rate:9.0f} {med / base:7.2f}")
        conv = conversion_cost(args.rounds * 5)
        ser, des = serialization_cost(args.rounds * 5)
        print(f"\nno transport: build state + parse command {conv:.1f} us/step ({conv / base:.3f} x base)")
        print(f"serialize 20-entry JointState {ser:.1f} us, deserialize {des:.1f} us")
        print("\nsim time (/clock + use_sim_time, one process):")
        for fact in sim_time_facts():
            print("  " + fact)
    return 0


if __name__ == "__main__":
    sys.exit(main())
