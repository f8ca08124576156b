"""``sava topic``, ``sava node`` and ``sava monitor`` on a running graph, checked against the run's own bag.

One realtime graph run with a bag is watched from its start by the tools as separate processes, as a user
would run them (``--domain N``): ``topic echo --csv /sava/valve_cmd``, ``topic echo /sava/road`` (YAML),
``topic hz /sava/state`` and ``monitor`` (plain text, not on a terminal); ``topic list -t`` and ``node
list`` run while the graph runs. The tools start once the graph's nodes are up (``NodesUp``, as ``sava graph
--monitor`` starts its monitor) and the run waits for two watchers on every control topic (``watchers=2``:
each is heard by two of the tools), so the tools see it from its first message.
"""

from __future__ import annotations

import csv
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from sava_ros.bag import export_csv, open_bag
from sava_ros.contract import ALL_TOPICS, STATE, VALVE_CMD
from sava_ros.graph.domain import allocate_domain
from sava_ros.graph.runner import GraphRun, NodesUp, run_graph
from sava_ros.introspect.echo import to_plain
from sava_ros.introspect.monitor import parse_text
from tests.integration.test_graph import config

pytestmark = pytest.mark.ros

#: Run length [s]: long enough for the list commands (LIST_SPIN_S of discovery each) to run inside it.
DURATION_S = 10.0
#: On a loaded machine a participant may answer only at its next announcement (every 3 s): the lists
#: look this long.
LIST_SPIN_S = "4"
#: hz and the monitor subscribe best effort (as ros2 topic hz: they never hold a publisher back), so a
#: tool starved of CPU on a loaded machine may miss a few messages; the reliable echo misses none.
BEST_EFFORT_SHARE = 0.97
#: The monitor's rate over its last 2 s against the bag's over the same 2 s of wall clock: a loaded 2-core
#: machine makes a realtime run's rate vary within seconds (late ticks) and delays a tool's receive times
#: by its scheduling lag, so the two windows hold slightly different messages; a wrong window, unit or
#: count is off by far more.
MONITOR_RATE_REL = 0.2
#: Two readers of one topic see the same messages at slightly different receive times: their rates over
#: the same messages agree far better than this.
RATE_REL = 0.03
#: How long a tool may take to start, or the graph to come up, on a loaded 2-core machine [s].
START_S = 90.0


@dataclass
class Watched:
    run: GraphRun
    bag: Path
    domain_id: int
    out: dict[str, str]  # tool -> its stdout
    codes: dict[str, int]


def _sava(*args: str) -> list[str]:
    return [sys.executable, "-m", "sava_ros.cli.main", *args]


def _wait_for_monitor(path: Path, row: str, level: str, timeout: float) -> None:
    """Until the monitor's latest snapshot in ``path`` shows node ``row`` at ``level``."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        blocks = path.read_text().split("sava monitor: ") if path.exists() else []
        if len(blocks) > 2:  # the last complete snapshot
            _, nodes = parse_text("sava monitor: " + blocks[-2])
            if row in nodes and nodes[row][1] == level:
                return
        time.sleep(0.2)
    raise AssertionError(f"the monitor never showed {row} as {level} in {path}")


@pytest.fixture(scope="module")
def watched(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Watched]:
    tmp = tmp_path_factory.mktemp("watched")
    bag = tmp / "bag"
    cfg = replace(config(bag, mode="realtime", duration=DURATION_S), watchers=2)
    streams = {
        "echo_csv": ("topic", "echo", VALVE_CMD.name, "--csv"),
        "echo_yaml": ("topic", "echo", "/sava/road"),
        "hz": ("topic", "hz", STATE.name),
        "monitor": ("monitor",),
    }
    with allocate_domain() as lease:
        d = str(lease.domain_id)
        procs: dict[str, subprocess.Popen[bytes]] = {}
        files = {name: open(tmp / f"{name}.out", "wb") for name in streams}  # noqa: SIM115

        lists: dict[str, subprocess.Popen[bytes]] = {}

        def start_tools() -> None:  # once the graph's nodes are up, as `sava graph --monitor` does
            # the lists first: with localhost-only discovery a participant that joins after many others may
            # not see the graph's nodes for seconds (docs/observability.md), and the lists look only a while
            lists["topic_list"] = subprocess.Popen(
                _sava("topic", "list", "-t", "--domain", d, "--spin-time", LIST_SPIN_S), stdout=subprocess.PIPE
            )
            lists["node_list"] = subprocess.Popen(
                _sava("node", "list", "--domain", d, "--spin-time", LIST_SPIN_S), stdout=subprocess.PIPE
            )
            for name, args in streams.items():
                timeout = () if name == "monitor" else ("--timeout", str(START_S))
                procs[name] = subprocess.Popen(_sava(*args, "--domain", d, *timeout), stdout=files[name])

        try:
            result: dict[str, GraphRun] = {}
            sink = NodesUp(cfg, start_tools)
            graph = threading.Thread(
                target=lambda: result.update(run=run_graph(cfg, lease=lease, sink=sink)), daemon=True
            )
            graph.start()
            _wait_for_monitor(tmp / "monitor.out", "/sava_plant", "OK", START_S)  # the graph runs
            listed = {name: proc.communicate(timeout=START_S) for name, proc in lists.items()}
            graph.join(timeout=START_S + 3 * DURATION_S)
            assert "run" in result, "the graph run did not finish"
            _wait_for_monitor(tmp / "monitor.out", "/sava_road", "GONE", START_S)  # it saw the graph go
        finally:
            for proc in procs.values():
                proc.send_signal(signal.SIGINT)
            codes = {name: proc.wait(timeout=30) for name, proc in procs.items()}
            for f in files.values():
                f.close()
        out = {name: (tmp / f"{name}.out").read_text() for name in streams}
        for name, (stdout, _) in listed.items():
            out[name] = stdout.decode()
            codes[name] = lists[name].returncode
        yield Watched(result["run"], bag, lease.domain_id, out, codes)


def test_tools_end_cleanly(watched: Watched) -> None:
    assert watched.codes == dict.fromkeys(watched.codes, 0)


def test_echo_csv_rows_are_the_bags_rows(watched: Watched, tmp_path: Path) -> None:
    echoed = list(csv.reader(watched.out["echo_csv"].splitlines()))
    files = {p.name: p for p in export_csv(watched.bag, tmp_path)}
    exported = list(csv.reader(files["sava_valve_cmd.csv"].read_text().splitlines()))
    assert echoed[0] == exported[0]  # one header: the columns of `sava bag export --csv`
    assert echoed[0][3:] == ["valve_seat.position", "valve_suspension.position"]
    bag_rows = {row[2]: row for row in exported[1:]}  # by publish time (the controller's send time)
    rows = echoed[1:]
    assert len(rows) == len(bag_rows) == watched.run.nodes["controller"].sent[VALVE_CMD.name] > 100
    for row in rows:
        want = bag_rows[row[2]]
        assert row[0] == want[0] and row[3:] == want[3:]  # stamp and values, exact (repr of the doubles)
        assert int(row[1]) >= int(row[2])  # received after it was sent


def test_echo_yaml_documents_are_the_bags_messages(watched: Watched) -> None:
    docs = [yaml.safe_load(d) for d in watched.out["echo_yaml"].split("---\n") if d.strip()]
    b = open_bag(watched.bag)
    recorded = [to_plain(b.decode(m)) for m in b.messages(["/sava/road"])]
    assert len(docs) == len(recorded) > 100
    key = lambda d: (d["header"]["stamp"]["sec"], d["header"]["stamp"]["nanosec"])  # noqa: E731
    assert sorted(docs, key=key) == sorted(recorded, key=key)
    assert docs[0]["name"] == ["road"] and docs[0]["velocity"] and docs[0]["effort"] == []


def _bag_rate(times_ns: np.ndarray) -> float:
    return (len(times_ns) - 1) / ((times_ns[-1] - times_ns[0]) / 1e9)


def test_hz_gives_the_rate_the_bag_shows(watched: Watched) -> None:
    blocks = re.findall(
        r"average rate: ([\d.]+)\n\tmin: ([\d.]+)s max: ([\d.]+)s std dev: ([\d.]+)s window: (\d+)", watched.out["hz"]
    )
    assert blocks, watched.out["hz"]
    rate, low, high, _, window = (float(v) for v in blocks[-1])  # the last: every message it heard
    b = open_bag(watched.bag)
    log_ns = np.array(sorted(m.log_time_ns for m in b.messages([STATE.name])))
    assert BEST_EFFORT_SHARE * len(log_ns) <= window <= len(log_ns)  # hz heard the states the recorder did
    assert rate == pytest.approx(_bag_rate(log_ns), rel=RATE_REL)
    assert low <= 1.0 / rate <= high


def test_topic_list_and_node_list_show_the_graph(watched: Watched) -> None:
    listed = watched.out["topic_list"].splitlines()
    for topic in ALL_TOPICS:
        assert f"{topic.name} [{topic.type}]" in listed
    assert listed == sorted(listed)
    nodes = watched.out["node_list"].splitlines()
    assert {"/sava_plant", "/sava_controller", "/sava_road", "/sava_recorder"} <= set(nodes)
    assert not any("/_" in n for n in nodes)  # the tools are hidden nodes


def _snapshots(text: str) -> list[tuple[float, dict[str, list[str]], dict[str, list[str]]]]:
    out = []
    for block in text.split("sava monitor: ")[1:]:
        wall = float(re.search(r"wall clock ([\d.]+) s", block).group(1))  # type: ignore[union-attr]
        out.append((wall, *parse_text("sava monitor: " + block)))
    return out


def test_monitor_shows_every_node_and_the_runs_numbers(watched: Watched) -> None:
    snaps = _snapshots(watched.out["monitor"])
    assert len(snaps) >= DURATION_S  # one a second
    b = open_bag(watched.bag)
    log_ns = np.array(sorted(m.log_time_ns for m in b.messages([STATE.name])))
    # a snapshot inside the run: its /sava/state rate is the rate over the span before it in the bag too
    inside = [s for s in snaps if log_ns[0] + 2.5e9 < s[0] * 1e9 < log_ns[-1] - 0.5e9]
    assert inside
    for wall, topics, _ in inside:
        span = log_ns[(log_ns >= wall * 1e9 - 2e9) & (log_ns <= wall * 1e9)]
        assert float(topics[STATE.name][2]) == pytest.approx(_bag_rate(span), rel=MONITOR_RATE_REL)
    _, topics, nodes = snaps[-1]
    assert {"/sava_plant", "/sava_controller", "/sava_road", "/sava_recorder"} <= set(nodes)
    assert BEST_EFFORT_SHARE * len(log_ns) <= int(topics[STATE.name][3]) <= len(log_ns)  # it heard the states
    plant = dict(
        zip(
            ["node", "level", "message", "p50", "p99", "misses", "watchdog", "guard", "values"],
            nodes["/sava_plant"],
            strict=True,
        )
    )
    s = watched.run.plant
    assert s is not None
    # the plant's last /diagnostics is its final summary
    assert f"steps={s.steps}" in plant["values"]
    assert float(plant["p50"]) == pytest.approx(s.latency_p50_ms, rel=1e-5)
    assert float(plant["p99"]) == pytest.approx(s.latency_p99_ms, rel=1e-5)
    assert int(plant["misses"]) == s.deadline_misses and int(plant["watchdog"]) == s.watchdog_timeouts
    # and every cell is what the plant's last /diagnostics in the bag says (the guard's state is taken
    # then; the run summary's a moment later, when the watchdog may have fired after the last command)
    last = [st for m in b.messages(["/diagnostics"]) for st in b.decode(m).status if st.name == "sava/plant"][-1]
    values = {kv.key: kv.value for kv in last.values}
    cells = (values["latency_p50_ms"], values["latency_p99_ms"], values["deadline_misses"])
    assert (plant["p50"], plant["p99"], plant["misses"]) == cells
    assert (plant["watchdog"], plant["guard"]) == (values["watchdog_timeouts"], values["guard_state"])
    assert nodes["/sava_road"][1:3] == ["GONE", "left the graph"]  # the run is over
    # the recorder's own /diagnostics: what it had recorded and its bag's size a moment before the end
    recorder = nodes["/sava_recorder"]
    assert recorder[1:3] == ["GONE", "left the graph (last: OK recording)"]
    got = dict(kv.split("=") for kv in recorder[-1].split())
    assert 0 < int(got["recorded"]) <= sum(1 for _ in b.messages())
    assert 0 <= float(got["bag_mb"]) <= sum(p.stat().st_size for p in watched.bag.glob("*.mcap")) / 2**20
    assert float(got["backlog_ms"]) >= 0


def test_an_unknown_topic_is_one_line_listing_the_known_ones() -> None:
    with allocate_domain() as lease:  # an empty domain: only the tool's own topics exist
        proc = subprocess.run(
            _sava("topic", "echo", "sava/nope", "--domain", str(lease.domain_id), "--timeout", "0.5"),
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert proc.returncode == 2 and proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"sava topic: error: no topic /sava/nope in DDS domain {lease.domain_id} after 0.5 s")
    assert "known topics: /parameter_events, /rosout" in lines[0] and "--domain N" in lines[0]


@pytest.mark.slow  # a second graph run; the tools' side of it is in the fixture above
def test_sava_graph_monitor_watches_its_own_run(tmp_path: Path) -> None:
    argv = _sava("graph", "--mode", "realtime", "--duration", "2", "--bag", str(tmp_path / "b"), "--monitor")
    proc = subprocess.run([*argv, "--quiet", "--allow-degraded"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    domain = re.search(r"DDS domain (\d+)$", proc.stdout.split("\nperiods")[0].splitlines()[-1])
    assert domain, proc.stdout
    d = domain.group(1)
    assert proc.stderr.splitlines()[0] == (
        f"graph in DDS domain {d} (localhost only); watch it with `sava topic list --domain {d}`, "
        f"`sava monitor --domain {d}`"
    )
    snaps = _snapshots(proc.stdout.split("realtime run:")[0])  # the monitor's, then the run's summary
    assert snaps and all(f"DDS domain {d}," in text for text in proc.stdout.split("sava monitor: ")[1:])
    _, topics, nodes = max(snaps, key=lambda s: int(s[1].get(STATE.name, ["", "", "", "0"])[3]))
    assert int(topics[STATE.name][3]) > 0  # it heard the run
    assert {"/sava_plant", "/sava_controller", "/sava_road", "/sava_recorder"} <= set(nodes)
