"""The topic contract: one definition of every topic, and exact state/command packing."""

from __future__ import annotations

import numpy as np
import pytest

from sava_ros import contract as C
from sava_ros.models.layout import layout_for
from sava_ros.models.params import PlantParams
from sava_ros.road import make_road
from sava_ros.sim.simulate import simulate


def test_topic_names_are_unique_and_standard_types() -> None:
    names = [t.name for t in C.ALL_TOPICS]
    assert len(set(names)) == len(names)
    assert {t.type.split("/")[0] for t in C.ALL_TOPICS} <= {
        "sensor_msgs",
        "rosgraph_msgs",
        "diagnostic_msgs",
        "std_msgs",
    }
    assert C.STATE.qos.reliability == "reliable" and C.VALVE_CMD.qos.depth >= 10


def test_time_conversions_round_trip() -> None:
    for t in (0.0, 1e-3, 12.345678901, 3600.0):
        assert C.s_from_ns(C.ns_from_s(t)) == pytest.approx(t, abs=1e-9)
    assert C.ns_from_s(0.0015) == 1_500_000
    assert isinstance(C.ns_from_s(1.0), int)


@pytest.mark.parametrize("model", ["lumped", "iso"])
def test_state_round_trip_and_content(model: str) -> None:
    p = PlantParams.default(model)
    r = simulate(p, make_road("swell", duration=1.0), duration=1.0)
    k = 450  # on the bump
    msg = C.pack_state(p, r.x[k], tuple(r.road[k]), 7)
    lay = layout_for(model)
    assert msg.names == C.state_names(lay) and msg.stamp_ns == 7
    assert np.array_equal(C.unpack_state(lay, msg), r.x[k])
    i = msg.names.index
    assert msg.effort[i("seat" if model == "lumped" else "human_upper")] == pytest.approx(
        r.seat_acceleration[k], rel=1e-12
    )
    assert msg.position[i("sava_seat")] == pytest.approx(r["stroke1"][k], rel=1e-12)
    assert msg.velocity[i("sava_suspension")] == pytest.approx(r["vrel2"][k], rel=1e-12)
    assert msg.effort[i("sava_suspension")] == r["dP2"][k]
    # entries may come in any order
    perm = np.arange(len(msg.names))[::-1]
    shuffled = C.JointArrays(
        tuple(msg.names[j] for j in perm), msg.position[perm], msg.velocity[perm], msg.effort[perm], 7
    )
    assert np.array_equal(C.unpack_state(lay, shuffled), r.x[k])


def test_iso_seat_node_has_no_acceleration_in_the_message() -> None:
    p = PlantParams.default("iso")
    r = simulate(p, make_road("swell", duration=1.0), duration=1.0)
    msg = C.pack_state(p, r.x[400], tuple(r.road[400]), 0)
    assert np.isnan(msg.effort[msg.names.index("seat")])
    assert np.all(np.isfinite(np.delete(msg.effort, msg.names.index("seat"))))
    # the result's seat-node acceleration is the derivative of its velocity
    assert r["a_a"][400] == pytest.approx((r["v_a"][401] - r["v_a"][399]) / (r.t[401] - r.t[399]), rel=1e-12)


def test_command_packing_and_incomplete_commands() -> None:
    msg = C.pack_command(np.array([1e-6, 2e-6]), 99)
    assert np.array_equal(C.unpack_command(msg), [1e-6, 2e-6])
    only_seat = C.JointArrays(("valve_seat",), np.array([1e-6]), np.zeros(0), np.zeros(0), 0)
    out = C.unpack_command(only_seat)
    assert out[0] == 1e-6 and np.isnan(out[1])
    ragged = C.JointArrays(("valve_seat", "valve_suspension"), np.array([1e-6]), np.zeros(0), np.zeros(0), 0)
    assert np.all(np.isnan(C.unpack_command(ragged)))
    road = C.pack_road((0.01, -0.2), 5)
    assert C.unpack_road(road) == (0.01, -0.2)


def test_realtime_inputs_keep_only_the_newest_sample() -> None:
    assert C.input_qos(C.STATE, realtime=False) == C.STATE.qos
    rt = C.input_qos(C.STATE, realtime=True)
    assert rt.depth == 1 and rt.history == "keep_last" and rt.reliability == C.STATE.qos.reliability
