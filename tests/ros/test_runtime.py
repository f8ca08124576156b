"""runtime.py in this process: QoS mapping, dataclass parameters and descriptors, JointState, sim time."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from sava_ros.contract import ALL_TOPICS, ESTOP
from sava_ros.errors import ParameterError
from sava_ros.nodes.messages import joint_arrays, joint_state, qos_profile
from sava_ros.nodes.params import declare_dataclass_parameters, read_dataclass_parameters
from tests.ros.helper_node import DemoParams, Mode, Vehicle

pytestmark = pytest.mark.ros


def make_node(ctx, name: str = "t", **overrides: object) -> Node:
    params = [Parameter(k, value=v) for k, v in overrides.items()]
    return Node(name, context=ctx, parameter_overrides=params)


@pytest.mark.parametrize("topic", ALL_TOPICS, ids=lambda t: t.name)
def test_qos_profile_follows_the_contract(topic) -> None:
    qos = qos_profile(topic.qos)
    assert qos.depth == topic.qos.depth
    assert qos.reliability is ReliabilityPolicy[topic.qos.reliability.upper()]
    assert qos.durability is DurabilityPolicy[topic.qos.durability.upper()]
    assert qos.history is HistoryPolicy[topic.qos.history.upper()]


def test_estop_latches() -> None:
    assert qos_profile(ESTOP.qos).durability is DurabilityPolicy.TRANSIENT_LOCAL


def test_joint_state_round_trip_through_cdr() -> None:
    names = [f"j{i}" for i in range(20)]
    pos, vel, eff = np.arange(20.0), np.linspace(-1, 1, 20), np.full(20, 1e5)
    stamp = 1_797_155_033_679_343_439  # ns since the epoch, far beyond float64's exact ns range
    msg = deserialize_message(serialize_message(joint_state(names, pos, vel, eff, stamp)), JointState)
    got_names, got_pos, got_vel, got_eff, got_stamp = joint_arrays(msg)
    assert got_names == tuple(names) and got_stamp == stamp
    np.testing.assert_array_equal(got_pos, pos)
    np.testing.assert_array_equal(got_vel, vel)
    np.testing.assert_array_equal(got_eff, eff)


def test_joint_state_empty_arrays_and_length_check() -> None:
    _names, pos, vel, eff, stamp = joint_arrays(joint_state(["a", "b"], [1.0, 2.0]))
    assert pos.tolist() == [1.0, 2.0] and vel.size == 0 and eff.size == 0 and stamp == 0
    with pytest.raises(ValueError, match="velocity has 1 values for 2 names"):
        joint_state(["a", "b"], [1.0, 2.0], [1.0])


def test_defaults_and_overrides_in_process(rclpy_context) -> None:
    node = make_node(rclpy_context, **{"vehicle.k_t": 1.0e5, "kind": "iso", "gains": [5.0]})
    try:
        names = declare_dataclass_parameters(node, DemoParams)
        assert names == ["vehicle.m_s", "vehicle.k_t", "kind", "label", "steps", "gains", "verbose"]
        params = read_dataclass_parameters(node, DemoParams)
        assert params == DemoParams(vehicle=Vehicle(k_t=1.0e5), kind=Mode.ISO, gains=(5.0,))
    finally:
        node.destroy_node()


def test_defaults_instance_and_prefix(rclpy_context) -> None:
    node = make_node(rclpy_context)
    try:
        base = DemoParams(vehicle=Vehicle(m_s=77.0), steps=3)
        declare_dataclass_parameters(node, DemoParams, prefix="plant.", defaults=base)
        assert node.get_parameter("plant.vehicle.m_s").value == 77.0
        assert read_dataclass_parameters(node, DemoParams, prefix="plant.") == base
    finally:
        node.destroy_node()


def test_descriptors_carry_doc_unit_range_and_read_only(rclpy_context) -> None:
    node = make_node(rclpy_context)
    try:
        declare_dataclass_parameters(node, DemoParams)
        m_s, kind, steps, gains = node.describe_parameters(["vehicle.m_s", "kind", "steps", "gains"])
        assert m_s.type == ParameterType.PARAMETER_DOUBLE and m_s.read_only
        assert m_s.description == "sprung mass [kg]" and "unit: kg" in m_s.additional_constraints
        assert m_s.floating_point_range[0].from_value == 0.0
        assert m_s.floating_point_range[0].to_value == float("inf")
        assert kind.type == ParameterType.PARAMETER_STRING and "one of: lumped, iso" in kind.additional_constraints
        assert (steps.integer_range[0].from_value, steps.integer_range[0].to_value) == (1, 1000)
        assert gains.type == ParameterType.PARAMETER_DOUBLE_ARRAY
        # Read once at start-up: a later change could not reach the core object, so it is refused.
        result = node.set_parameters([Parameter("vehicle.m_s", value=1.0)])[0]
        assert not result.successful and "read-only" in result.reason
    finally:
        node.destroy_node()


def test_validation_error_names_the_dotted_parameter(rclpy_context) -> None:
    node = make_node(rclpy_context, **{"vehicle.m_s": 0.0})
    try:
        declare_dataclass_parameters(node, DemoParams)
        with pytest.raises(ParameterError) as info:
            read_dataclass_parameters(node, DemoParams)
        assert info.value.field == "vehicle.m_s" and "must be > 0 kg" in str(info.value)
    finally:
        node.destroy_node()


class Color(enum.Enum):
    RED = "red"


@dataclass(frozen=True)
class Required:
    gain: float = field(metadata={"unit": "1/s"})
    color: Color = Color.RED


@dataclass(frozen=True)
class Unsupported:
    table: dict = field(default_factory=dict)


def test_required_field_without_default(rclpy_context) -> None:
    node = make_node(rclpy_context)
    try:
        declare_dataclass_parameters(node, Required)
        with pytest.raises(ParameterError, match="gain: is required"):
            read_dataclass_parameters(node, Required)
    finally:
        node.destroy_node()
    node = make_node(rclpy_context, "t2", gain=2.0)
    try:
        declare_dataclass_parameters(node, Required)
        assert read_dataclass_parameters(node, Required) == Required(gain=2.0)
    finally:
        node.destroy_node()


def test_unsupported_field_type_is_the_authors_bug(rclpy_context) -> None:
    node = make_node(rclpy_context)
    try:
        with pytest.raises(TypeError, match="table"):
            declare_dataclass_parameters(node, Unsupported)
    finally:
        node.destroy_node()
