"""The inputs the fuzzers of test_fuzz.py found crashing, pinned: each now gives the loader's own error."""

from __future__ import annotations

from pathlib import Path

import pytest

from sava_ros.errors import ConfigFileError, ParameterError, RoadError
from sava_ros.models.params import load_params
from sava_ros.road.measured import read_profile_csv

BIG_INT = "1" + "0" * 400  # YAML reads it as a Python int beyond the float range


@pytest.mark.parametrize(
    ("text", "error", "words"),
    [
        ("1: 2\n", ConfigFileError, "key 1 is not a parameter name"),  # was TypeError in str.join
        ("A_p: 1\nnull: 2\n", ConfigFileError, "key None is not a parameter name"),  # was TypeError in sorted
        ("fluid:\n  1: null\n", ConfigFileError, "fluid: key 1"),
        (f"vehicle: {{m_s: {BIG_INT}}}\n", ParameterError, "vehicle.m_s: must be a finite number"),  # OverflowError
        (f"integration: {{substeps: {BIG_INT}}}\n", ParameterError, "integration.substeps: must be a finite"),
        ("integration: {substeps: .nan}\n", ParameterError, "must be a finite number"),  # was ValueError in int()
        ("integration: {substeps: .inf}\n", ParameterError, "must be a finite number"),  # was OverflowError
        ("vehicle: {m_s: .nan}\n", ParameterError, "vehicle.m_s"),
        ("vehicle: 2001-02-30\n", ConfigFileError, "not valid YAML: ValueError"),  # yaml's own ValueError
        ("vehicle: {m_s: !!float abc}\n", ConfigFileError, "not valid YAML"),
        ("[" * 2000, ConfigFileError, "not valid YAML"),  # RecursionError inside yaml
    ],
)
def test_yaml_inputs_that_crashed_the_loader(tmp_path: Path, text: str, error: type[Exception], words: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(error) as caught:
        load_params(path)
    assert words in str(caught.value)


def test_non_utf8_parameter_file_is_a_config_file_error(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_bytes(b"\x80vehicle: {}\n")  # was UnicodeDecodeError
    with pytest.raises(ConfigFileError, match="not UTF-8 text"):
        load_params(path)


def test_csv_line_numbers_count_newlines_only(tmp_path: Path) -> None:
    """A form feed or vertical tab inside a row is not a line break (splitlines() made it one, so the
    reported line did not exist in an editor)."""
    path = tmp_path / "road.csv"
    path.write_text("0,0\n1,0\x0c5\n2,1\n", newline="")
    with pytest.raises(RoadError, match=r"road\.csv:2: not a number in '1,0\\x0c5'"):
        read_profile_csv(path)
    path.write_text("\x0c0\n", newline="")
    with pytest.raises(RoadError, match=r"road\.csv:1: 1 columns"):
        read_profile_csv(path)
