"""load_recorded_run: a bag of a run gives that run back, with its timing; damaged bags still load."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from sava_ros.analysis.recorded import (
    RecordedRunError,
    RecordedRunWarning,
    infer_case,
    load_recorded_run,
)
from sava_ros.bag import BagWriter, NotABagError
from sava_ros.contract import (
    CLOCK,
    DIAGNOSTICS,
    ROAD,
    STATE,
    VALVE_CMD,
    JointArrays,
    ns_from_s,
    pack_command,
    pack_road,
    pack_state,
)
from sava_ros.control.base import Case
from sava_ros.models import sava as hyd
from sava_ros.models.layout import ModelKind
from sava_ros.nodes.messages import to_msg
from tests.replay.bags import COMPUTE_NS, DELAY_NS, WALL_PERIOD_NS, run, write_run_bag

#: t is rebuilt from integer-ns stamps, the simulator's is k * dt: equal to rounding (1 ulp at 1 s).
T_ATOL = 1e-12


@pytest.mark.parametrize(("model", "case"), [("lumped", "both"), ("iso", "seat")])
def test_bag_gives_the_simulated_run_back(tmp_path: Path, model: str, case: str) -> None:
    sim = run(model=model, case=case, duration=0.5)
    rec = load_recorded_run(write_run_bag(tmp_path / "run", sim))
    r = rec.result
    assert r.params == sim.params and r.params.model is ModelKind(model)
    assert r.x.tobytes() == sim.x.tobytes()
    assert r.cmd.tobytes() == sim.cmd.tobytes()
    assert r.road.tobytes() == sim.road.tobytes()
    np.testing.assert_allclose(r.t, sim.t, rtol=0, atol=T_ATOL)
    assert rec.case is Case(case) and r.meta["case"] == case and r.meta["mode"] == "lockstep"
    assert rec.warnings == ()


def test_timing_statistics(tmp_path: Path) -> None:
    sim = run(duration=0.3)
    n = len(sim.t)
    rec = load_recorded_run(write_run_bag(tmp_path / "run", sim))
    tm = rec.timing
    assert tm.mode == "lockstep"
    assert tm.counts == {CLOCK.name: n, STATE.name: n, ROAD.name: n, VALVE_CMD.name: n, DIAGNOSTICS.name: 2}
    # the synthetic command is received DELAY + COMPUTE after its state, sent DELAY + COMPUTE after it too
    assert tm.latency["log"].count == n
    assert tm.latency["log"].p50_ms == pytest.approx((DELAY_NS + COMPUTE_NS) * 1e-6)
    assert tm.latency["publish"].max_ms == pytest.approx((DELAY_NS + COMPUTE_NS) * 1e-6)
    assert "stamp" not in tm.latency  # sim-time stamps: no wall-clock latency from them
    assert tm.topics[STATE.name].rate_hz == pytest.approx(1e9 / WALL_PERIOD_NS)
    assert tm.topics[STATE.name].gaps == 0
    assert tm.period_s == pytest.approx(sim.params.integration.dt)
    assert tm.realtime_factor == pytest.approx(sim.params.integration.dt * 1e9 / WALL_PERIOD_NS)
    assert (tm.missing_periods, tm.unanswered_states, tm.orphan_commands, tm.road_fallbacks) == (0, 0, 0, 0)
    assert rec.diagnostics["sava/plant"].values == {"steps": str(n)}
    assert rec.diagnostics["sava/controller"].message == "running"


def test_unanswered_state_holds_the_previous_command(tmp_path: Path) -> None:
    sim = run(duration=0.2)
    rec = load_recorded_run(write_run_bag(tmp_path / "run", sim, skip_commands=frozenset({0, 50})))
    assert rec.timing.unanswered_states == 2
    assert list(rec.result.cmd[50]) == list(sim.cmd[49])
    # the first state had no command yet: the safety layer's fail-safe passive opening
    assert list(rec.result.cmd[0]) == list(hyd.passive_areas(sim.params))
    assert infer_case(rec.result) is Case.BOTH


def test_truncated_bag_loads_what_is_readable(tmp_path: Path) -> None:
    sim = run(duration=1.0)
    bag = write_run_bag(tmp_path / "run", sim, chunk_size=16 * 1024)
    mcap = bag / "run_0.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    (bag / "metadata.yaml").unlink()
    with pytest.warns(RecordedRunWarning, match="unfinished|damaged"):
        rec = load_recorded_run(bag)
    n = len(rec.result.t)
    assert 0 < n < len(sim.t)
    assert rec.result.x.tobytes() == sim.x[:n].tobytes()
    assert rec.warnings and "sava bag repair" in rec.warnings[0]


def test_not_a_bag_and_no_states(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag at all")
    with pytest.raises(NotABagError):
        load_recorded_run(junk)
    from tests.bag.bagdata import samples, write_samples

    empty = write_samples(tmp_path / "other", [s for s in samples(40) if s.topic != STATE.name])
    with pytest.raises(RecordedRunError, match="no readable /sava/state"):
        load_recorded_run(empty)


def test_wrong_model_parameters_are_one_clear_error(tmp_path: Path) -> None:
    from sava_ros.models.params import PlantParams

    bag = write_run_bag(tmp_path / "run", run(duration=0.1))
    with pytest.raises(RecordedRunError, match="human_upper"):
        load_recorded_run(bag, PlantParams.default("iso"))


def test_a_run_on_a_stale_road_is_flagged(tmp_path: Path) -> None:
    sim = run(duration=0.2)
    with pytest.warns(RecordedRunWarning, match="stepped 37 periods on a stale road sample"):
        rec = load_recorded_run(
            write_run_bag(tmp_path / "run", sim, realtime=True, plant_values={"road_stale_steps": "37"})
        )
    assert any("stale road" in w for w in rec.warnings)
    clean = load_recorded_run(
        write_run_bag(tmp_path / "ok", sim, realtime=True, plant_values={"road_stale_steps": "0"})
    )
    assert clean.warnings == ()


def test_an_irregular_stream_is_matched_by_stamp(tmp_path: Path) -> None:
    """Out-of-order, duplicated and missing states; repeated and orphan commands; a sparse road: each is
    counted, and the rebuilt run follows the rules of the module docstring."""
    sim = run(duration=0.01)
    period = ns_from_s(sim.params.integration.dt)
    road0 = (0.01, 0.2)
    a, b = np.array([1e-6, 2e-6]), np.array([3e-6, 4e-6])
    log = iter(range(1_000, 100_000, 1_000))
    with BagWriter(tmp_path / "run") as w:
        for topic in (STATE, ROAD, VALVE_CMD):
            w.add_topic(topic.name, topic.type, topic.qos)

        def put(topic: str, arrays: JointArrays) -> None:
            t = next(log)
            w.write(topic, serialize_message(to_msg(arrays)), log_time_ns=t, publish_time_ns=t)

        put(ROAD.name, pack_road(road0, 0))
        for k in (1, 0, 1, 2, 4, 5):  # period 1 arrives first and twice; period 3 is missing
            put(STATE.name, pack_state(sim.params, sim.x[k], road0, k * period))
        put(VALVE_CMD.name, pack_command(a, 0))
        put(VALVE_CMD.name, pack_command(b, 0))  # a second answer to state 0: not used
        for k in (3, 2, 4, 5):  # period 3's command answers no recorded state
            put(VALVE_CMD.name, pack_command(b, k * period))
    with pytest.warns(RecordedRunWarning, match=f"a second {STATE.name} stamped {period} ns was ignored"):
        rec = load_recorded_run(tmp_path / "run")
    tm = rec.timing
    assert list(rec.stamps_ns) == [k * period for k in (0, 1, 2, 4, 5)]
    assert rec.result.x.tobytes() == sim.x[[0, 1, 2, 4, 5]].tobytes()
    assert list(rec.answered) == [True, False, True, True, True]
    assert rec.result.cmd.tolist() == [a.tolist()] * 2 + [b.tolist()] * 3  # state 1 holds state 0's command
    assert rec.result.road.tolist() == [list(road0)] * 5  # the newest earlier sample
    assert (tm.repeated_answers, tm.orphan_commands, tm.unanswered_states) == (1, 1, 1)
    assert (tm.missing_periods, tm.road_fallbacks, tm.mode) == (1, 4, "realtime")
    assert tm.period_s == pytest.approx(sim.params.integration.dt)
