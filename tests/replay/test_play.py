"""``sava bag play`` republishes a bag: every message, at the recorded timing over --rate, filtered by
--topics, with /clock from bag time under --clock. Each test runs in its own DDS domain."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from sava_ros.contract import CLOCK, DIAGNOSTICS, ROAD, STATE, VALVE_CMD
from sava_ros.graph.domain import allocate_domain
from sava_ros.nodes.player import qos_from_offered
from tests.replay.bags import T0_NS, run, write_run_bag

COUNTER = Path(__file__).with_name("counter_node.py")
#: Wall spacing of the periods in the played bag [ns]: 60 periods over 0.6 s of log time.
PERIOD_NS = 10_000_000
N_PERIODS = 60
#: Bound on starting a node process and running the playback [s] (a loaded CI machine is slow).
PROCESS_TIMEOUT_S = 60.0
#: The played span may differ from the recorded span / rate by this much [s] (scheduler jitter).
SPAN_SLACK_S = 0.15


@pytest.fixture(scope="module")
def played_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    sim = run(duration=N_PERIODS * 1e-3)
    return write_run_bag(tmp_path_factory.mktemp("play") / "run", sim, wall_period_ns=PERIOD_NS)


@pytest.fixture
def domain_env() -> Iterator[dict[str, str]]:
    with allocate_domain() as lease:
        yield lease.env()


def play(bag: Path, env: dict[str, str], out: Path, *args: str) -> tuple[dict[str, list[list[int]]], str]:
    """Start a counter, play the bag to it, stop the counter; (what it heard, the player's stdout)."""
    counter = subprocess.Popen(
        [sys.executable, str(COUNTER), str(out)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        assert counter.stdout is not None
        assert counter.stdout.readline().strip() == "READY"
        player = subprocess.run(
            [sys.executable, "-m", "sava_ros.cli.main", "bag", "play", str(bag), "--wait-for-subscribers", "1", *args],
            env=env,
            capture_output=True,
            text=True,
            timeout=PROCESS_TIMEOUT_S,
        )
        assert player.returncode == 0, player.stderr
        counter.send_signal(signal.SIGINT)
        counter.wait(timeout=PROCESS_TIMEOUT_S)
    finally:
        if counter.poll() is None:
            counter.kill()
            counter.wait()
        if counter.stdout is not None:
            counter.stdout.close()
    return json.loads(out.read_text()), player.stdout


@pytest.mark.ros
def test_play_every_message_at_half_the_recorded_time(
    played_bag: Path, domain_env: dict[str, str], tmp_path: Path
) -> None:
    heard, stdout = play(played_bag, domain_env, tmp_path / "heard.json", "--rate", "2")
    counts = {t: len(v) for t, v in heard.items()}
    assert counts == {
        STATE.name: N_PERIODS,
        ROAD.name: N_PERIODS,
        VALVE_CMD.name: N_PERIODS,
        CLOCK.name: N_PERIODS,
        DIAGNOSTICS.name: 2,
    }
    assert f"played {4 * N_PERIODS + 2} messages" in stdout
    states = np.array(heard[STATE.name])
    assert list(states[:, 1]) == [k * 1_000_000 for k in range(N_PERIODS)]  # in order, every stamp
    span = (states[-1, 0] - states[0, 0]) * 1e-9
    recorded = (N_PERIODS - 1) * PERIOD_NS * 1e-9
    assert abs(span - recorded / 2) < SPAN_SLACK_S
    gaps = np.diff(states[:, 0]) * 1e-9
    assert np.median(gaps) == pytest.approx(PERIOD_NS * 1e-9 / 2, abs=2e-3)


@pytest.mark.ros
def test_topics_filter_start_offset_and_clock(played_bag: Path, domain_env: dict[str, str], tmp_path: Path) -> None:
    heard, stdout = play(
        played_bag,
        domain_env,
        tmp_path / "heard.json",
        "--topics",
        STATE.name,
        CLOCK.name,
        "--clock",
        "100",
        "--start-offset",
        "0.3",
    )
    first = 300_000_000 // PERIOD_NS  # the state of period k is sent at k * 10 ms + 2 us of log time
    assert [s for _, s in heard[STATE.name]] == [k * 1_000_000 for k in range(first, N_PERIODS)]
    assert heard[ROAD.name] == [] and heard[VALVE_CMD.name] == [] and heard[DIAGNOSTICS.name] == []
    clock = np.array(heard[CLOCK.name])
    played_span = (N_PERIODS - first) * PERIOD_NS * 1e-9
    # the player's own /clock in bag (log) time at 100 Hz from the offset on, not the recorded sim-time /clock
    assert len(clock) == pytest.approx(100 * played_span, abs=10)
    assert np.all(np.diff(clock[:, 1]) > 0)
    assert T0_NS + first * PERIOD_NS <= clock[0, 1] < T0_NS + (first + 1) * PERIOD_NS
    assert clock[-1, 1] <= T0_NS + N_PERIODS * PERIOD_NS
    assert "/clock ticks=" in stdout


def test_qos_from_the_recorded_profiles() -> None:
    reliable = "- history: keep_last\n  depth: 100\n  reliability: reliable\n  durability: volatile"
    latched = "- history: keep_last\n  depth: 1\n  reliability: reliable\n  durability: transient_local"
    unknown = "- history: unknown\n  depth: 0\n  reliability: best_effort\n  durability: volatile"
    q = qos_from_offered(reliable)
    assert (q.reliability, q.durability, q.history, q.depth) == ("reliable", "volatile", "keep_last", 100)
    assert qos_from_offered(latched).durability == "transient_local"
    both = qos_from_offered(reliable + "\n" + unknown.replace("- history", "- history", 1))
    assert both.reliability == "best_effort" and both.depth == 100  # one best-effort publisher: best effort
    assert qos_from_offered(unknown).depth == 10
    assert qos_from_offered("not: [yaml") == qos_from_offered("")


@pytest.mark.ros
def test_ctrl_c_stops_a_looping_playback(played_bag: Path, domain_env: dict[str, str]) -> None:
    player = subprocess.Popen(
        [sys.executable, "-m", "sava_ros.cli.main", "bag", "play", str(played_bag), "--loop", "--clock"],
        env=domain_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert player.stdout is not None
        assert player.stdout.readline().startswith("playing 4 topic(s)")  # the recorded /clock is replaced
        player.send_signal(signal.SIGINT)
        out, err = player.communicate(timeout=PROCESS_TIMEOUT_S)
    finally:
        if player.poll() is None:
            player.kill()
            player.communicate()
    assert player.returncode == 0, err
    assert "stopped by Ctrl-C" in out and "Traceback" not in err


@pytest.mark.ros
def test_damaged_bag_plays_what_is_readable(tmp_path: Path, domain_env: dict[str, str]) -> None:
    bag = write_run_bag(tmp_path / "cut", run(duration=1.0), chunk_size=16 * 1024, wall_period_ns=10_000)
    mcap = bag / "cut_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    (bag / "metadata.yaml").unlink()
    player = subprocess.run(
        [sys.executable, "-m", "sava_ros.cli.main", "bag", "play", str(bag)],
        env=domain_env,
        capture_output=True,
        text=True,
        timeout=PROCESS_TIMEOUT_S,
    )
    assert player.returncode == 0, player.stderr
    played = int(player.stdout.split("played ")[1].split(" messages")[0])
    assert 0 < played < 4 * 1000
    assert "sava bag play: warning: bag" in player.stderr and "sava bag repair" in player.stderr
