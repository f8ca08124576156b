"""The node logic without ROS: lockstep sequencing equals the offline simulator; watchdog; staleness."""

from __future__ import annotations

import numpy as np
import pytest

from sava_ros.contract import Mode, ns_from_s, pack_command, unpack_state
from sava_ros.control import make_controller
from sava_ros.errors import ParameterError
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams
from sava_ros.road import make_road
from sava_ros.safety import GuardState
from sava_ros.sim.loops import MAX_CATCH_UP, ControllerLoop, LatencyStats, PlantLoop
from sava_ros.sim.simulate import simulate


@pytest.mark.parametrize("model", ["lumped", "iso"])
def test_lockstep_sequence_equals_offline_simulation(model: str) -> None:
    p = PlantParams.default(model)
    T = 0.8
    road = make_road("swell", duration=T)
    offline = simulate(p, road, make_controller("lyapunov", p, "both"), duration=T)
    loop = PlantLoop(p, mode="lockstep", duration=T, command_timeout=0.005)
    ctrl = ControllerLoop(make_controller("lyapunov", p, "both"), loop.layout, max_state_age=1.0)
    states = []
    while not loop.done:
        t = loop.t
        assert not loop.ready()
        loop.offer_road(loop.t_ns, road.sample(t))
        msg = loop.state_message()
        states.append(unpack_state(loop.layout, msg))
        ctrl.offer_state(unpack_state(loop.layout, msg), msg.stamp_ns)
        areas, stamp = ctrl.command(t)
        assert loop.offer_command(pack_command(areas, stamp), t)
        assert loop.ready()
        loop.step()
    assert np.array_equal(np.array(states), offline.x)


def test_lockstep_ignores_commands_and_roads_for_other_periods() -> None:
    p = PlantParams()
    loop = PlantLoop(p, mode="lockstep", duration=0.01, command_timeout=0.005)
    loop.offer_road(loop.t_ns + 1, (0.0, 0.0))
    assert not loop.offer_command(pack_command(np.array([6e-6, 9e-6]), ns_from_s(0.001)), 0.0)
    assert loop.counters.stale_commands == 1 and not loop.ready()


def test_realtime_watchdog_drives_the_valves_to_failsafe() -> None:
    p = PlantParams()
    dt = p.integration.dt
    loop = PlantLoop(p, mode="realtime", duration=1.0, command_timeout=5 * dt)
    lim = hyd.area_limits(p)
    loop.offer_command(pack_command(lim[:, 1], 0), 0.0)
    applied = [loop.step(now_s=k * dt) for k in range(10)]
    np.testing.assert_array_equal(applied[5], lim[:, 1])  # 5 periods old: still inside the timeout
    np.testing.assert_array_equal(applied[6], hyd.passive_areas(p))  # then fail-safe
    assert loop.guard_status(10 * dt).state is GuardState.TIMEOUT


def test_controller_stops_commanding_on_a_stale_state() -> None:
    p = PlantParams()
    c = ControllerLoop(
        make_controller("lyapunov", p),
        PlantLoop(p, mode="realtime", duration=1, command_timeout=0.01).layout,
        max_state_age=0.005,
    )
    assert c.command(0.0) is None
    c.offer_state(np.zeros(10), 0)
    assert c.command(0.004) is not None
    assert c.command(0.0051) is None and c.stale_skips == 1


def test_latency_percentiles_and_bad_arguments() -> None:
    s = LatencyStats()
    assert np.isnan(s.percentiles()["p50"])
    for v in np.arange(1, 101) * 1e-5:
        s.add(v)
    q = s.percentiles()
    assert q["p50"] == pytest.approx(50.5e-5) and q["max"] == pytest.approx(1e-3)
    with pytest.raises(ParameterError, match="duration"):
        PlantLoop(PlantParams(), mode=Mode.LOCKSTEP, duration=0, command_timeout=0.01)


def test_realtime_tick_counts_each_missed_period_once() -> None:
    p = PlantParams()
    dt = p.integration.dt
    loop = PlantLoop(p, mode="realtime", duration=1.0, command_timeout=1.0)
    assert loop.realtime_tick(0.0, 0.0) == 1 and loop.counters.deadline_misses == 0
    assert loop.realtime_tick(1.5 * dt, 0.0) == 1 and loop.counters.deadline_misses == 0  # on time
    assert loop.realtime_tick(5.2 * dt, 0.0) == 4 and loop.counters.deadline_misses == 3  # 3 ticks missed
    # a backlog longer than MAX_CATCH_UP is integrated over several ticks and counted once
    n = loop.realtime_tick(200.5 * dt, 0.0) + loop.realtime_tick(200.9 * dt, 0.0) + loop.realtime_tick(201.0 * dt, 0.0)
    assert n == 3 * MAX_CATCH_UP and loop.counters.deadline_misses == 3 + (201 - 6 - 1)
    while loop.counters.steps < 201:  # the backlog drains without counting its periods again
        loop.realtime_tick(201.0 * dt, 0.0)
    assert loop.counters.deadline_misses == 3 + 194 <= loop.counters.steps


def test_controller_refuses_a_state_with_nan() -> None:
    p = PlantParams()
    c = ControllerLoop(
        make_controller("lyapunov", p),
        PlantLoop(p, mode="lockstep", duration=1, command_timeout=0.01).layout,
        max_state_age=1.0,
    )
    x = np.zeros(10)
    x[1] = np.nan  # a rig without a sprung-mass position sensor
    c.offer_state(x, 0)
    assert c.command(0.0) is None and c.rejected_states == 1 and c.commands == 0
    passive = ControllerLoop(make_controller("passive", p), c.layout, max_state_age=1.0)
    passive.offer_state(x, 0)
    assert passive.command(0.0) is not None  # the fixed valves need no state


def test_a_state_that_waited_in_a_queue_is_stale() -> None:
    """Staleness is judged by the state's stamp: a backlog of old states is not commanded on."""
    p = PlantParams()
    c = ControllerLoop(
        make_controller("lyapunov", p),
        PlantLoop(p, mode="realtime", duration=1, command_timeout=0.01).layout,
        max_state_age=0.005,
    )
    c.offer_state(np.zeros(10), ns_from_s(100.0))
    assert c.command(100.1) is None and c.stale_skips == 1  # received now, stamped 100 ms ago
    c.offer_state(np.zeros(10), ns_from_s(100.098))
    assert c.command(100.1) is not None


def test_realtime_road_watchdog_counts_and_reports_steps_on_a_stale_road() -> None:
    p = PlantParams()
    dt = p.integration.dt
    loop = PlantLoop(p, mode="realtime", duration=1.0, command_timeout=1.0, road_timeout=0.1)
    assert loop.offer_command(pack_command(hyd.passive_areas(p), ns_from_s(10.0)), 10.0)
    loop.step(now_s=10.0)  # the first step: the first road sample gets road_timeout from here
    assert loop.road_age(10.05) == pytest.approx(0.05) and loop.counters.road_stale_steps == 0
    loop.step(now_s=10.2)  # 0.2 s and still no road sample
    assert loop.counters.road_stale_steps == 1
    assert loop.report(10.2, 1.0, started=True)[:2] == (
        "warn",
        "road stale (no road sample yet): stepping on the last road sample",
    )
    loop.offer_road(0, (0.01, 0.2), now_s=10.3)
    loop.step(now_s=10.3 + dt)
    assert loop.road_sample() == (0.01, 0.2) and loop.counters.road_stale_steps == 1
    assert loop.report(10.3 + dt, 1.0, started=True)[0] == "ok"
    loop.step(now_s=10.45)  # the road node died after its sample at 10.3
    level, message, values = loop.report(10.45, 1.0, started=True)
    assert (level, values["road_stale_steps"]) == ("warn", 2) and "no /sava/road for 0.15 s" in message
    assert loop.road_sample() == (0.01, 0.2)  # held, as the message says
    with pytest.raises(ParameterError, match="road_timeout"):
        PlantLoop(p, mode="realtime", duration=1.0, command_timeout=1.0, road_timeout=0.0)


def test_lockstep_never_counts_a_stale_road() -> None:
    p = PlantParams()
    loop = PlantLoop(p, mode="lockstep", duration=0.01, command_timeout=0.005, road_timeout=1e-9)
    loop.offer_road(0, (0.0, 0.0))
    loop.step()
    assert loop.road_age(123.0) == 0.0 and loop.counters.road_stale_steps == 0
    assert loop.report(0.001, 1.0, started=True)[2]["road_stale_steps"] == 0
