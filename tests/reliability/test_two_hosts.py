"""Two hosts: the controller in one network namespace, the plant, road and recorder in another, DDS over a
veth pair between them. Cutting the link mid-run sends the valves to fail-safe within the plant's
watchdog; restoring it resumes control.

The namespaces and the veth pair are created inside the namespaces (``ip -n NS link add ... peer ...
netns NS2``), so the host's interfaces are never touched; they are deleted however the test ends.
FastDDS is told to use UDP only (FASTDDS_BUILTIN_TRANSPORTS=UDPv4): with its default shared-memory
transport two processes on one kernel would talk through /dev/shm and the cut would cut nothing.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from sava_ros.graph.launcher import Launcher, NodeSpec
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams
from tests.reliability.graphs import (
    COMMAND_TIMEOUT_S,
    command_receive_times,
    command_send_times,
    controller_spec,
    plant_spec,
    recorder_spec,
    road_spec,
    state_valves,
)

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SUBNET = "10.231.77"
#: How long the link stays down [s]: many watchdog timeouts, well inside DDS's 20 s participant lease.
CUT_S = 3.0
#: Fail-safe must follow the last command received within the watchdog timeout plus the plant's tick
#: and scheduling slack on a loaded 2-core machine.
FAILSAFE_SLACK_S = 0.15
#: Control must be back this long after the link is restored [s] (reliable resend, rematching).
RESUME_S = 5.0
RUN_S = 40.0
PASSIVE = np.array(hyd.passive_areas(PlantParams()))


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


@dataclass(frozen=True)
class Hosts:
    controller_ns: str
    plant_ns: str
    controller_if: str


@pytest.fixture
def hosts() -> Iterator[Hosts]:
    """Two network namespaces joined by a veth pair (10.x addresses), removed at teardown."""
    if shutil.which("ip") is None:
        pytest.skip("iproute2 (ip) is not installed: apt-get install -y iproute2")
    tag = f"{os.getpid() % 100000}"
    a, b = f"sava_ctl_{tag}", f"sava_plant_{tag}"
    created: list[str] = []
    try:
        for ns in (a, b):
            try:
                ip("netns", "add", ns)
            except subprocess.CalledProcessError as err:
                pytest.skip(f"cannot create network namespaces here: {err.stderr.strip()}")
            created.append(ns)
        ip("-n", a, "link", "add", "va", "type", "veth", "peer", "name", "vb", "netns", b)
        for ns, dev, host in ((a, "va", 1), (b, "vb", 2)):
            ip("-n", ns, "addr", "add", f"{SUBNET}.{host}/24", "dev", dev)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", dev, "up")
            ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)  # DDS discovery multicast
        yield Hosts(a, b, "va")
    finally:
        for ns in created:
            subprocess.run(["ip", "netns", "del", ns], check=False, capture_output=True, timeout=10)


def in_ns(ns: str, spec: NodeSpec) -> NodeSpec:
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    return NodeSpec(spec.name, ("ip", "netns", "exec", ns, *spec.argv), spec.finishes, env)


def test_cut_link_sends_the_valves_to_failsafe_and_restoring_it_resumes_control(
    tmp_path: Path, hosts: Hosts, launch: Callable[..., Launcher]
) -> None:
    bag = tmp_path / "bag"
    plant_side = launch(
        [in_ns(hosts.plant_ns, s) for s in (recorder_spec(bag), road_spec(RUN_S), plant_spec(RUN_S, subscribers=2))]
    )
    launch([in_ns(hosts.controller_ns, controller_spec(subscribers=2))])
    deadline = time.monotonic() + 60.0
    while not any("running" in ln for ln in plant_side.tail("plant")):
        plant_side.check()
        assert time.monotonic() < deadline, "the plant never heard the controller across the namespaces"
        time.sleep(0.05)
    time.sleep(3.0)
    t_cut = time.time()
    ip("-n", hosts.controller_ns, "link", "set", hosts.controller_if, "down")
    time.sleep(CUT_S)
    t_restore = time.time()
    ip("-n", hosts.controller_ns, "link", "set", hosts.controller_if, "up")
    plant_side.wait(timeout=RUN_S + 60.0)
    time.sleep(1.0)
    plant_side.stop()

    t, areas = state_valves(bag)  # receive times in the plant's namespace (one kernel clock)
    cmd = command_send_times(bag)
    at_failsafe = np.all(areas == PASSIVE, axis=1)
    before = cmd[cmd < t_cut + 0.5]
    assert len(before) > 100, "control never ran across the link"
    gaps = np.diff(cmd)
    k = int(np.argmax(gaps))
    t_last, t_back = cmd[k], cmd[k + 1]
    assert t_cut - 0.5 < t_last < t_restore and gaps[k] > CUT_S * 0.8, (t_cut, t_last, gaps[k])
    rx = command_receive_times(bag)  # at the recorder, next to the plant
    t_last_rx = rx[rx < t_restore].max()  # the last command that crossed before the cut
    first_failsafe = t[(t > t_last_rx) & at_failsafe][0]
    settled = (t > t_last_rx + COMMAND_TIMEOUT_S + FAILSAFE_SLACK_S) & (t < t_restore)
    resumed = t > t_back + RESUME_S
    print(
        f"\ntwo hosts: link cut for {CUT_S:g} s; last command sent {1e3 * (t_last - t_cut):+.0f} ms and received "
        f"{1e3 * (t_last_rx - t_cut):+.0f} ms after the cut; valves fail-safe "
        f"{1e3 * (first_failsafe - t_last_rx):.0f} ms after the last command arrived "
        f"(watchdog {1e3 * COMMAND_TIMEOUT_S:g} ms); commands back {t_back - t_restore:.2f} s after the link came up"
    )
    assert first_failsafe - t_last_rx <= COMMAND_TIMEOUT_S + FAILSAFE_SLACK_S
    assert np.all(at_failsafe[settled]), "the valves left the fail-safe opening while the link was down"
    assert t_back - t_restore < RESUME_S, "commands did not come back after the link was restored"
    assert np.any(resumed) and np.mean(at_failsafe[resumed]) < 0.9, "control did not resume"
