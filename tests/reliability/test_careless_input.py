"""Careless and hostile input, round two (issue 15, classes 1, 4 and 5): partial configuration, unbounded
reads, edge values of time. Each test failed before its fix; test_fuzz.py fuzzes the same classes."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from sava_ros.bag.errors import BagCorruptError
from sava_ros.bag.metadata import read_metadata_file
from sava_ros.cli.main import build_parser, main
from sava_ros.contract import pack_command
from sava_ros.control.lyapunov import LyapunovGains
from sava_ros.errors import ConfigFileError, RoadError, StudyError
from sava_ros.files import CONFIG_LIMIT, QUOTE_LIMIT, quote, read_text
from sava_ros.hardware.driver import DriverLoop
from sava_ros.hardware.sim_backend import SimBackend
from sava_ros.models import sava as hyd
from sava_ros.models.params import SUSPENSION_SAVA, PlantParams, from_dict, load_params, to_dict
from sava_ros.road.measured import read_profile_csv
from sava_ros.runconfig import PlayOptions, parameter_rows
from sava_ros.sim.loops import PlantLoop
from sava_ros.studies.spec import load_spec
from sava_ros.timebase import FUTURE_STAMP_TOLERANCE_S, MAX_TIME_S, ns_from_s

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

#: The "billion laughs" in a real section: 9 levels of 9 aliases, ~700 bytes, ~4e8 strings when expanded.
#: The old loader built it (shared references, cheap), then quoted it in its "model: must be one of" error:
#: the repr walked every reference (minutes, gigabytes).
ALIAS_BOMB = (
    "model:\n  - &a ["
    + ", ".join(['"lol"'] * 9)
    + "]\n"
    + "".join(f"  - &{n} [" + ", ".join([f"*{p}"] * 9) + "]\n" for p, n in zip("abcdefgh", "bcdefghi", strict=True))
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
    assert len(str(info.value)) < QUOTE_LIMIT + 150 and f"{100_002 - QUOTE_LIMIT} more characters" in str(info.value)
    path.write_text("x" * 100_000 + ": 1\n")
    with pytest.raises(ConfigFileError) as info:
        load_params(path)
    assert len(str(info.value)) < QUOTE_LIMIT + 400
    road = tmp_path / "road.csv"
    road.write_text("0,0\n1,0\n" + "y" * 100_000 + "\n")
    with pytest.raises(RoadError) as info:
        read_profile_csv(road)
    assert len(str(info.value)) < QUOTE_LIMIT + 300
    assert quote("z" * 1000) == repr("z" * 1000)[:QUOTE_LIMIT] + f"... ({1002 - QUOTE_LIMIT} more characters)"


# ----------------------------------------------------------------------- class 5: edge values of time

TIME_WORDS = ("duration", "timeout", "rate", "clock", "offset", "period", "speed", "age", "lag")


def cli_actions() -> list[tuple[str, argparse.Action]]:
    """(subcommand path, option) of every option of every ``sava`` subcommand."""
    out: list[tuple[str, argparse.Action]] = []

    def walk(parser: argparse.ArgumentParser, path: str) -> None:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, f"{path} {name}".strip())
            elif action.option_strings:
                out.append((path, action))

    walk(build_parser(), "")
    return out


def test_every_time_like_cli_option_is_checked_against_its_field() -> None:
    timed = [(cmd, a) for cmd, a in cli_actions() if any(w in a.dest for w in TIME_WORDS)]
    assert {a.option_strings[0] for _, a in timed} >= {"--duration", "--clock", "--rate", "--command-timeout"}
    unchecked = [f"{cmd} {a.option_strings[0]}" for cmd, a in timed if a.type in (float, int)]
    assert unchecked == []  # was: type=float, so 1e308, -1 and nan started a run


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["simulate", "--duration", "0.0001"], "shorter than one control period"),  # tracebacks / a 60 s hang
        (["graph", "--duration", "0.0001"], "shorter than one control period"),
        (["simulate", "--duration", "1e9"], "must be <= 3600 s"),
        (["simulate", "--duration", "1e308"], "must be <= 3600 s"),
        (["simulate", "--duration", "nan"], "finite"),
        (["graph", "--command-timeout", "-1"], "must be >= 1e-06 s"),
        (["bag", "play", "x", "--clock", "1e9"], "must be <= 1000 Hz"),  # played one message in 36 s
        (["bag", "play", "x", "--rate", "0"], "must be > 0"),
        (["bag", "play", "x", "--start-offset", "inf"], "finite"),
        (["bag", "play", "x", "--wait-timeout", "1e308"], "must be <= 3600 s"),
    ],
)
def test_time_values_outside_the_range_are_refused_before_anything_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], words: str
) -> None:
    with pytest.raises(SystemExit) as exited:
        code = main([*argv, "--out", str(tmp_path / "r.csv")] if argv[0] == "simulate" else argv)
        raise SystemExit(code)
    assert exited.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert words in err and "error:" in err
    assert not (tmp_path / "r.csv").exists()


def test_every_time_field_has_a_finite_range() -> None:
    """Every field in seconds or hertz of every parameter dataclass is bounded above (the nodes' ROS
    ranges and the CLI's checks come from these)."""
    from sava_ros.hardware.options import SerialOptions, SimOptions
    from sava_ros.runconfig import node_parameter_classes

    classes = {cls for parts in node_parameter_classes().values() for cls, _ in parts}
    classes |= {PlayOptions, SerialOptions, SimOptions}

    def time_fields(cls: type) -> list[tuple[str, dataclasses.Field[Any]]]:
        out = []
        for f in dataclasses.fields(cls):
            default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
            if dataclasses.is_dataclass(default):
                out += time_fields(type(default))
            elif f.metadata.get("unit") in ("s", "Hz"):
                out.append((f"{cls.__name__}.{f.name}", f))
        return out

    fields = [x for cls in classes for x in time_fields(cls)]
    assert len(fields) > 20
    unbounded = [name for name, f in fields if f.metadata.get("max") is None]
    assert unbounded == []
    for _, f in fields:
        assert f.metadata["max"] <= MAX_TIME_S if f.metadata["unit"] == "s" else f.metadata["max"] <= 1e5


def test_a_command_stamped_in_the_future_is_refused_and_kept_out_of_the_latency() -> None:
    params = PlantParams()
    loop = PlantLoop(params, mode="realtime", duration=1.0, command_timeout=0.05)
    now = 1_000.0
    areas = np.array(hyd.passive_areas(params))
    assert loop.offer_areas(areas, ns_from_s(now - 0.002), now)  # 2 ms old: accepted
    assert not loop.offer_areas(areas, ns_from_s(now + 3600.0), now)  # an hour ahead: refused
    assert not loop.offer_command(pack_command(areas, ns_from_s(now + 1.0)), now)  # the by-name path too
    assert loop.offer_areas(areas, ns_from_s(now + FUTURE_STAMP_TOLERANCE_S / 2), now)  # within tolerance
    status = loop.guard.status(now)
    assert status.rejected == {"future stamp": 2} and status.accepted == 2
    assert "ahead of this clock" in status.last_reason
    assert loop.latency.count == 2  # was 4, with a -3600 s latency
    assert loop.latency.percentiles()["max"] == pytest.approx(0.002)


def test_the_valve_driver_refuses_future_commands_too() -> None:
    params = PlantParams()
    with SimBackend(params) as sim:
        loop = DriverLoop(params, sim, command_timeout=0.05)
        now = 50.0
        assert not loop.offer_command(pack_command(np.array(hyd.passive_areas(params)), ns_from_s(now + 10)), now)
        assert loop.guard.status(now).rejected == {"future stamp": 1} and loop.latency.count == 0
