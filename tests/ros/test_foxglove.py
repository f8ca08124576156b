"""``sava graph --foxglove``: a Foxglove WebSocket client (tests/foxglove_client.py, written from the protocol
spec) connected to the live graph receives what the bag records, byte for byte; a client that stops reading
does not slow the graph (lockstep, exact counts: every period answered and recorded, the viewer took every
message); past the socket buffers the server drops the oldest messages for such a client; the node refuses a
port in use and an unknown topic in one line."""

from __future__ import annotations

import os
import socket
import subprocess
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sava_ros.bag import Bag, BagMessage, open_bag
from sava_ros.contract import ALL_TOPICS, STATE, VALVE_CMD, ns_from_stamp
from sava_ros.graph.launcher import node_argv
from sava_ros.graph.runner import GraphConfig, GraphRun, run_graph
from sava_ros.models.params import PlantParams
from sava_ros.runconfig import (
    ControllerRunConfig,
    FoxgloveRunConfig,
    PlantRunConfig,
    RecorderRunConfig,
    RoadRunConfig,
)
from tests.foxglove_client import FoxgloveClient, free_port

pytestmark = pytest.mark.ros

DURATION_S = 3.0
RATE_HZ = 1000.0
#: Messages the live client must have received per topic in a 3 s run at 1 kHz: it connects while the nodes
#: start, so it may miss the first few hundred, never most of the run.
MIN_LIVE = 300
#: The stalled client's socket receive buffer [bytes]: small, so the server's queue for it fills in the run.
STALLED_RCVBUF = 4096
#: The drop test's volume: 100 000 messages of 400 bytes (40 MB), ten times what loopback TCP buffers hold.
DROP_MESSAGES = 100_000
DROP_PAYLOAD = 400


def config(bag: Path, port: int, mode: str) -> GraphConfig:
    return GraphConfig(
        params=PlantParams(),
        plant=PlantRunConfig(mode=mode, duration=DURATION_S),
        controller=ControllerRunConfig(mode=mode),
        road=RoadRunConfig(mode=mode, road="white-noise", duration=DURATION_S, rate_hz=RATE_HZ),
        recorder=RecorderRunConfig(path=str(bag)),
        foxglove=FoxgloveRunConfig(port=port),
    )


class GraphThread(threading.Thread):
    """``run_graph`` in a thread, so the test's client talks to the server while the graph runs."""

    def __init__(self, cfg: GraphConfig) -> None:
        super().__init__(daemon=True)
        self.cfg = cfg
        self.run_result: GraphRun | None = None
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            self.run_result = run_graph(self.cfg)
        except BaseException as err:  # re-raised in the test's thread
            self.error = err

    def result(self) -> GraphRun:
        self.join(timeout=300)
        assert not self.is_alive(), "the graph did not end"
        if self.error is not None:
            raise self.error
        assert self.run_result is not None
        return self.run_result


def stamp_ns(msg: Any) -> int:
    return ns_from_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec)


def bag_by_stamp(bag: Bag, topic: str) -> dict[int, BagMessage]:
    """The bag's messages of ``topic`` by header stamp [ns]."""
    return {stamp_ns(bag.decode(m)): m for m in bag.messages([topic])}


def test_a_live_client_receives_what_the_bag_records(tmp_path: Path) -> None:
    port = free_port()
    graph = GraphThread(config(tmp_path / "bag", port, "realtime"))  # the client joins the running graph
    graph.start()
    client = FoxgloveClient.open(f"ws://127.0.0.1:{port}")
    try:
        client.subscribe([STATE.name, VALVE_CMD.name])
        client.read_until_closed(stop=lambda: not graph.is_alive())
    finally:
        client.close()
    run = graph.result()

    # every contract topic is advertised with the schema a bag stores
    assert sorted(client.channels) == sorted(t.name for t in ALL_TOPICS)
    bag = open_bag(tmp_path / "bag")
    for topic in (STATE.name, VALVE_CMD.name):
        recorded = bag_by_stamp(bag, topic)
        live = client.received.get(topic, [])
        assert len(live) >= MIN_LIVE, (topic, len(live))
        decode = client.decoder(topic)  # from the advertised schema text
        stamps = set()
        for msg in live:
            d = decode(msg.payload)
            stamp = stamp_ns(d)
            assert stamp not in stamps, f"{topic}: {stamp} received twice"
            stamps.add(stamp)
            assert stamp in recorded, f"{topic}: a live message stamped {stamp} is not in the bag"
            r = bag.decode(recorded[stamp])
            assert list(d.name) == list(r.name) and len(d.name) > 0
            for arr in ("position", "velocity", "effort"):
                np.testing.assert_array_equal(getattr(d, arr), getattr(r, arr), err_msg=f"{topic} {arr} at {stamp}")
            assert msg.payload == recorded[stamp].data  # the CDR bytes themselves, untouched
    assert run.nodes["foxglove"].report["subscriptions"] >= 2


def test_a_client_that_stops_reading_does_not_slow_the_graph(tmp_path: Path) -> None:
    """Lockstep, where the counts are exact: every period is answered by its command and recorded, and the
    viewer takes every message from DDS while its one client reads nothing (a viewer whose loop waited for
    the client would fall behind the graph); the client gets a small part of them, the rest is dropped."""
    port = free_port()
    graph = GraphThread(config(tmp_path / "bag", port, "lockstep"))
    graph.start()
    topics = [t.name for t in ALL_TOPICS]
    # subscribes to everything, then reads nothing: its socket and the server's queue for it fill
    client = FoxgloveClient.open(f"ws://127.0.0.1:{port}", receive_buffer=STALLED_RCVBUF, max_queue=1)
    try:
        client.subscribe(topics)
        run = graph.result()
        client.read_until_closed(idle_s=2.0)  # what it was sent, read only once the run is over
    finally:
        client.close()

    s = run.plant
    steps = round(DURATION_S * RATE_HZ)
    assert s is not None and s.steps == steps
    assert s.commands_accepted == steps and s.watchdog_timeouts == 0  # every period under its own command
    assert run.nodes["controller"].sent[VALVE_CMD.name] == steps
    assert run.unrecorded() == {}
    fox = run.nodes["foxglove"]
    for topic, node in ((STATE.name, "plant"), (VALVE_CMD.name, "controller")):
        assert fox.taken[topic] == run.nodes[node].sent[topic], topic  # the viewer kept up with the graph
    # what the stalled client got once it read again: real messages, none invented (a short run fits in the
    # loopback socket buffers; the drop itself is the next test's)
    got = sum(client.counts.values())
    assert 0 < got <= sum(fox.taken.get(t, 0) for t in topics)


def test_the_server_drops_the_oldest_messages_for_a_client_that_does_not_read() -> None:
    """The SDK's slow-client policy as the node configures it (``backlog``), at a volume past the socket
    buffers: logging never waits for the client, which then gets a bounded part of the stream, ending with
    the newest messages (the oldest queued ones were dropped)."""
    import foxglove

    from sava_ros.nodes.foxglove import _Clients, channel_for, start_server

    context = foxglove.Context()
    channel = channel_for(STATE, context)
    server = start_server(FoxgloveRunConfig(port=0, backlog=64), context, _Clients())
    try:
        client = FoxgloveClient.open(f"ws://127.0.0.1:{server.port}", receive_buffer=STALLED_RCVBUF, max_queue=1)
        client.subscribe([STATE.name])
        assert client.wait_for(lambda: channel.has_sinks(), timeout=10.0)
        sent = DROP_MESSAGES
        payload = b"\x00\x01\x00\x00" + bytes(DROP_PAYLOAD)
        for k in range(sent):  # ~40 MB: far past what the kernel buffers for one connection
            channel.log(payload, log_time=k + 1)
        client.read_until_closed(idle_s=2.0)
        client.close()
    finally:
        server.stop()
    got = [m.log_time_ns for m in client.received[STATE.name]]
    assert 0 < len(got) < sent / 4, len(got)
    assert got == sorted(got) and got[-1] == sent  # in order, and the newest arrived: the oldest were dropped


@pytest.mark.parametrize(
    ("params", "said"),
    [({"port": "TAKEN"}, "the port is in use"), ({"topics": ["/sava/stat"]}, "not a topic of the contract")],
)
def test_the_node_refuses_a_port_in_use_and_an_unknown_topic_in_one_line(params: dict[str, Any], said: str) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        values = {k: (taken.getsockname()[1] if v == "TAKEN" else v) for k, v in params.items()}
        proc = subprocess.run(
            node_argv("sava_ros.nodes.foxglove", params=values),
            capture_output=True,
            text=True,
            timeout=60,
            env=dict(os.environ),
            check=False,
        )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2 and "Traceback" not in out, out
    errors = [ln for ln in out.splitlines() if "[ERROR]" in ln]
    assert len(errors) == 1 and said in errors[0], out
