"""Careless and hostile input, round two (issue 15, classes 1, 4 and 5): partial configuration, unbounded
reads, edge values of time. Each test failed before its fix; test_fuzz.py fuzzes the same classes."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest
import yaml

from sava_ros.bag.errors import BagCorruptError
from sava_ros.bag.metadata import read_metadata_file
from sava_ros.cli.main import main
from sava_ros.control.lyapunov import LyapunovGains
from sava_ros.errors import ConfigFileError, RoadError, StudyError
from sava_ros.files import CONFIG_LIMIT, QUOTE_LIMIT, read_text, shorten
from sava_ros.models.params import SUSPENSION_SAVA, PlantParams, from_dict, load_params, to_dict
from sava_ros.road.measured import read_profile_csv
from sava_ros.runconfig import parameter_rows
from sava_ros.studies.spec import load_spec

# ------------------------------------------------------------------- class 1: partial configuration


def flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= flat(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_one_field_of_the_suspension_sava_keeps_the_other_suspension_values(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("sava_suspension: {stroke: 0.0762}\n")  # repeats the default
    params = load_params(path)
    assert params.sava_suspension == SUSPENSION_SAVA  # was: every other field the seat SAVA's (A_p 6.95e-4)
    assert params == PlantParams()
    path.write_text("sava_suspension: {stroke: 0.1}\n")
    assert load_params(path).sava_suspension == dataclasses.replace(SUSPENSION_SAVA, stroke=0.1)


@pytest.mark.parametrize("model", ["lumped", "iso"])
def test_a_partial_file_merges_onto_the_defaults_of_its_model(tmp_path: Path, model: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(f"model: {model}\nsava_suspension: {{A_p: 0.0012}}\n")
    assert load_params(path) == PlantParams.default(model)
    path.write_text("sava_suspension: {A_p: 0.0012}\n")
    assert load_params(path, base=PlantParams.default(model)) == PlantParams.default(model)


def test_simulate_with_a_file_repeating_a_default_prints_the_same_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("sava_suspension: {stroke: 0.0762}\n")
    args = ["simulate", "--duration", "0.3", "--controller", "passive", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "a.csv")]) == 0
    plain = capsys.readouterr().out.splitlines()[0]
    assert main([*args, "--params", str(path), "--out", str(tmp_path / "b.csv")]) == 0
    assert capsys.readouterr().out.splitlines()[0] == plain  # stroke use was 77 % -> 158 %
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_node_parameter_docs_list_the_defaults_the_nodes_use() -> None:
    rows = {r.name: r.default for r in parameter_rows(PlantParams)}
    expected = flat(to_dict(PlantParams()))
    assert rows == expected
    assert rows["sava_suspension.A_p"] == SUSPENSION_SAVA.A_p  # was the seat's 6.95e-4
    doc = (Path(__file__).resolve().parents[2] / "docs" / "node_parameters.md").read_text()
    assert f"| `sava_suspension.A_vmax` | `{SUSPENSION_SAVA.A_vmax!r}` |" in doc


def test_every_recorded_run_description_rebuilds_its_parameters() -> None:
    """from_dict of a full dict (bags, NPZ results, sweep points) is unchanged by the merge."""
    p = dataclasses.replace(PlantParams.default("iso"), sava_suspension=dataclasses.replace(SUSPENSION_SAVA, V1=1e-4))
    assert from_dict(PlantParams, yaml.safe_load(yaml.safe_dump(to_dict(p)))) == p


# ------------------------------------------------------------------------ class 4: unbounded reads

#: The "billion laughs": 9 levels of 9 aliases, ~700 bytes, ~4e8 strings when expanded.
ALIAS_BOMB = (
    "a: &a ["
    + ", ".join(['"lol"'] * 9)
    + "]\n"
    + "".join(f"{n}: &{n} [" + ", ".join([f"*{p}"] * 9) + "]\n" for p, n in zip("abcdefgh", "bcdefghi", strict=True))
)


def test_alias_bomb_is_refused_by_every_yaml_loader(tmp_path: Path) -> None:
    assert len(ALIAS_BOMB) < 800
    path = tmp_path / "bomb.yaml"
    path.write_text(ALIAS_BOMB)
    with pytest.raises(ConfigFileError, match="alias") as info:
        load_params(path)  # took minutes and gigabytes
    assert "\n" not in str(info.value)
    with pytest.raises(StudyError, match="alias"):
        load_spec(path)
    with pytest.raises(ConfigFileError, match="alias"):
        LyapunovGains.load(path)
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text(ALIAS_BOMB)
    with pytest.raises(BagCorruptError, match="alias"):
        read_metadata_file(bag)


def test_dev_zero_is_refused_by_the_file_loaders() -> None:
    with pytest.raises(ConfigFileError, match="larger than 4 MiB"):
        load_params("/dev/zero")  # read without limit
    with pytest.raises(RoadError, match="larger than 64 MiB"):
        read_profile_csv("/dev/zero")
    with pytest.raises(StudyError, match="larger than"):
        load_spec("/dev/zero")


def test_the_limit_is_one_byte_exact(tmp_path: Path) -> None:
    path = tmp_path / "f.txt"
    path.write_bytes(b"x" * 10)
    assert read_text(path, what="test file", limit=10, error=ConfigFileError) == "x" * 10
    with pytest.raises(ConfigFileError, match="larger than 9 bytes"):
        read_text(path, what="test file", limit=9, error=ConfigFileError)
    assert CONFIG_LIMIT >= 2**20


def test_error_messages_quote_values_truncated(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("vehicle: {m_s: '" + "x" * 100_000 + "'}\n")
    with pytest.raises(Exception) as info:
        load_params(path)
    assert len(str(info.value)) < 200 and "100002 characters" in str(info.value)
    path.write_text("x" * 100_000 + ": 1\n")
    with pytest.raises(ConfigFileError) as info:
        load_params(path)
    assert len(str(info.value)) < 600
    road = tmp_path / "road.csv"
    road.write_text("0,0\n1,0\n" + "y" * 100_000 + "\n")
    with pytest.raises(RoadError) as info:
        read_profile_csv(road)
    assert len(str(info.value)) < 400
    assert shorten("z" * 1000) == repr("z" * 1000)[:QUOTE_LIMIT] + "... (1002 characters)"
