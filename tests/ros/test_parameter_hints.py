"""What a node says about a bad ``-p`` (issue 15): the parameter the user types, the range as a user reads
it, a number expected where a number is expected, the given value truncated; partial overrides keep the
defaults of their own section."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from sava_ros.errors import ParameterError
from sava_ros.files import QUOTE_LIMIT
from sava_ros.models.params import PlantParams
from sava_ros.nodes.params import declare_dataclass_parameters, error_line, read_dataclass_parameters
from sava_ros.runconfig import RoadRunConfig
from tests.reliability.test_careless_input import ALIAS_BOMB

pytestmark = pytest.mark.ros


def declared(ctx: object, cls: type, **overrides: object) -> object:
    node = Node("hints", context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
    try:
        declare_dataclass_parameters(node, cls)
        return read_dataclass_parameters(node, cls)
    finally:
        node.destroy_node()


def test_a_string_for_a_number_says_a_number_is_expected(rclpy_context: object) -> None:
    with pytest.raises(ParameterError) as info:
        declared(rclpy_context, PlantParams, **{"vehicle.m_s": "abc" + "x" * 500})
    message = str(info.value)
    assert message.startswith("vehicle.m_s: expects a number") and "write 5.0" not in message  # was the hint
    assert "'abcxxx" in message and len(message) < QUOTE_LIMIT + 100


def test_an_integer_for_a_double_says_how_to_write_it(rclpy_context: object) -> None:
    with pytest.raises(ParameterError, match=r"vehicle.m_s: expects a floating-point value: write 270.0, not 270"):
        declared(rclpy_context, PlantParams, **{"vehicle.m_s": 270})


def test_a_range_violation_prints_the_range_as_a_user_reads_it(rclpy_context: object) -> None:
    with pytest.raises(ParameterError) as info:
        declared(rclpy_context, PlantParams, **{"vehicle.m_s": -1.0})
    assert str(info.value) == "vehicle.m_s: must be > 0, got -1.0"  # was "must lie in [0, None]"


def test_the_fix_hint_names_the_parameter_the_user_types(rclpy_context: object) -> None:
    with pytest.raises(ParameterError) as info:
        declared(rclpy_context, RoadRunConfig, speed_kmh=0.0)  # inside the ROS range [0, 300], not > 0
    assert info.value.field == "speed_kmh"  # was RoadRunConfig.speed_kmh
    assert "-p speed_kmh:=VALUE" in error_line(info.value)


def test_a_partial_override_keeps_the_defaults_of_its_section(rclpy_context: object) -> None:
    assert declared(rclpy_context, PlantParams, **{"sava_suspension.stroke": 0.0762}) == PlantParams()


@pytest.mark.parametrize("hostile", ["bomb", "/dev/zero"])
def test_a_hostile_params_file_is_refused_before_rcl_reads_it(tmp_path: Path, hostile: str) -> None:
    """rcl reads a --params-file without a size or alias limit; the node reads it through the bounded
    loader first (issue 15, class 4)."""
    path = tmp_path / "bomb.yaml"
    path.write_text(ALIAS_BOMB)
    target = str(path) if hostile == "bomb" else hostile
    proc = subprocess.run(
        [sys.executable, "-m", "sava_ros.nodes.road", "--ros-args", "--params-file", target],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith("[ERROR] [RoadNode]: ") and ("alias" in line or "larger than 4 MiB" in line)
