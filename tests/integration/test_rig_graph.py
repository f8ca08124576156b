"""``sava graph --rig sim``: valve driver on the simulated rig (sensor model 'rig'), estimator, controller on
/sava/state_estimate and recorder, realtime in a private DDS domain; the bag shows the loop closed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sava_ros.cli.main import main as sava
from sava_ros.contract import NS_PER_S
from tests.integration.test_graph import recorded

pytestmark = pytest.mark.ros

DURATION_S = 3.0
#: Fractions of the recorded rig periods that must have an estimate, and a command fresh enough for the
#: driver's watchdog (stamp within its command_timeout of 5 ms). Estimates: 1.000 in every run (the chain
#: waits for its subscribers, the estimator takes every sample). Commands: 0.98 at load 2.2, 0.70 at load
#: 2.6 on this shared 2-core machine: four Python processes at 1 kHz need ~1.3 cores, and the realtime
#: controller skips an estimate older than its max_state_age and answers only the newest. The bound says
#: the loop is closed most of the time, not that it keeps 1 kHz on a busy machine (a late node loses
#: periods, it does not slow the rig down).
ESTIMATE_FRACTION = 0.95
COMMANDED_FRACTION = 0.5
COMMAND_TIMEOUT_NS = 5_000_000


def test_rig_sim_graph_records_an_estimate_and_a_command_per_period(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "rig"
    args = ["graph", "--rig", "sim", "--duration", str(DURATION_S), "--road", "white-noise", "--bag", str(bag)]
    assert sava([*args, "--quiet"]) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "rig run: 3000 valve writes" in out and "healthy True" in out, out
    states = recorded(bag, "/sava/state")
    estimates = recorded(bag, "/sava/state_estimate")
    commands = recorded(bag, "/sava/valve_cmd")
    assert len(states) >= 0.95 * DURATION_S * 1000, len(states)
    assert all(np.all(np.isnan(s.position[:3])) for s in states)  # the rig measures no absolute position
    assert all(np.all(np.isfinite(e.position)) and np.all(np.isfinite(e.velocity)) for e in estimates)
    state_stamps = np.array([s.stamp_ns for s in states])
    est_stamps = {e.stamp_ns for e in estimates}
    cmd_stamps = np.array(sorted(c.stamp_ns for c in commands))
    has_estimate = np.mean([t in est_stamps for t in state_stamps])
    k = np.searchsorted(cmd_stamps, state_stamps, side="right") - 1  # newest command answering a state <= t
    fresh = (k >= 0) & (state_stamps - cmd_stamps[np.maximum(k, 0)] <= COMMAND_TIMEOUT_NS)
    commanded = float(np.mean(fresh[len(fresh) // 20 :]))  # after the loop's first periods
    print(f"estimate per period {has_estimate:.3f}, commanded {commanded:.3f}, {len(commands)} commands")
    assert has_estimate >= ESTIMATE_FRACTION and commanded >= COMMANDED_FRACTION, (has_estimate, commanded)
    assert (state_stamps[-1] - state_stamps[0]) / NS_PER_S >= 0.95 * DURATION_S  # realtime: the wall clock


def test_rig_sim_refuses_lockstep_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert sava(["graph", "--rig", "sim", "--mode", "lockstep", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "realtime only" in err[0], err
