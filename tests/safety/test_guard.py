from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sava_ros.errors import ParameterError
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams
from sava_ros.safety import CommandGuard, GuardState

P = PlantParams()
LIM = hyd.area_limits(P)
PASSIVE = np.array(hyd.passive_areas(P))


def test_valid_command_passes_and_is_clamped() -> None:
    g = CommandGuard(P, command_timeout=0.005)
    assert g.state(0.0) is GuardState.WAITING
    np.testing.assert_array_equal(g.output(0.0), PASSIVE)
    assert g.submit([1.0, 0.0], 0.0)
    np.testing.assert_array_equal(g.output(0.001), [LIM[0, 1], LIM[1, 0]])
    s = g.status(0.001)
    assert s.state is GuardState.OK and s.accepted == 1 and s.clamped == 1


@pytest.mark.parametrize(
    ("cmd", "reason"),
    [
        ([np.nan, 1e-6], "non-finite"),
        ([np.inf, 1e-6], "non-finite"),
        ([-np.inf, 1e-6], "non-finite"),
        ([1e-6], "wrong length"),
        ([1e-6] * 3, "wrong length"),
        ([], "wrong length"),
    ],
)
def test_bad_commands_never_reach_the_valves(cmd: list[float], reason: str) -> None:
    g = CommandGuard(P, command_timeout=0.005)
    g.submit([6e-6, 9e-6], 0.0)
    before = g.output(0.001)
    assert not g.submit(cmd, 0.001)
    np.testing.assert_array_equal(g.output(0.002), before)
    assert g.status(0.002).rejected == {reason: 1}


def test_watchdog_goes_failsafe_and_recovers() -> None:
    g = CommandGuard(P, command_timeout=0.005)
    g.submit(LIM[:, 1], 0.0)
    np.testing.assert_array_equal(g.output(0.005), LIM[:, 1])  # exactly at the timeout: still OK
    np.testing.assert_array_equal(g.output(0.0051), PASSIVE)
    assert g.state(0.0051) is GuardState.TIMEOUT and g.status(0.006).timeouts == 1
    g.output(0.007)
    assert g.status(0.007).timeouts == 1  # one timeout episode, counted once
    g.submit(LIM[:, 0], 0.010)
    np.testing.assert_array_equal(g.output(0.010), LIM[:, 0])


def test_estop_latches_until_reset() -> None:
    g = CommandGuard(P, command_timeout=1.0)
    g.submit(LIM[:, 1], 0.0)
    g.estop(True)
    g.submit(LIM[:, 1], 0.1)
    np.testing.assert_array_equal(g.output(0.1), PASSIVE)
    g.estop(False)
    np.testing.assert_array_equal(g.output(0.2), LIM[:, 1])


def test_bad_configuration() -> None:
    with pytest.raises(ParameterError, match="command_timeout"):
        CommandGuard(P, command_timeout=0.0)
    with pytest.raises(ParameterError, match="failsafe"):
        CommandGuard(P, command_timeout=0.01, failsafe_areas=[np.nan, 1.0])
    g = CommandGuard(P, command_timeout=0.01, failsafe_areas=[1.0, 1.0])
    np.testing.assert_array_equal(g.failsafe, LIM[:, 1])


@settings(max_examples=400, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=4))
def test_fuzzed_commands_always_leave_valid_areas(cmd: list[float]) -> None:
    g = CommandGuard(P, command_timeout=0.01)
    g.submit(cmd, 0.0)
    out = g.output(0.0)
    assert out.shape == (2,) and np.all(np.isfinite(out))
    assert np.all(out >= LIM[:, 0]) and np.all(out <= LIM[:, 1])


def test_command_messages_are_matched_by_name() -> None:
    from sava_ros.contract import JointArrays, pack_command

    g = CommandGuard(P, command_timeout=1.0)
    empty = np.zeros(0)
    assert g.submit_command(pack_command(np.array([6e-6, 9e-6]), 0), 0.0)
    swapped = JointArrays(("valve_suspension", "valve_seat"), np.array([9e-6, 6e-6]), empty, empty, 0)
    assert g.submit_command(swapped, 0.0)
    np.testing.assert_array_equal(g.output(0.0), [6e-6, 9e-6])
    assert not g.submit_command(JointArrays(("valve_seat",), np.array([6e-6]), empty, empty, 0), 0.0)
    ragged = JointArrays(("valve_seat", "valve_suspension"), np.array([6e-6]), empty, empty, 0)
    assert not g.submit_command(ragged, 0.0)
    assert g.status(0.0).rejected == {"missing entry": 1, "wrong length": 1}
