"""The sweep spec: axis names, designs and the one clear error a bad spec gives before anything runs."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from sava_ros.cli.main import main
from sava_ros.errors import StudyError
from sava_ros.studies.spec import PARAMETERS, load_spec, parse_spec

from .conftest import TINY

DOCS = Path(__file__).resolve().parents[2] / "docs"
CONFIG = Path(__file__).resolve().parents[2] / "config"


def spec(axes: dict, **top: object) -> dict:
    return {"base": {"duration": 0.5}, "axes": axes, **top}


def test_parameter_names_are_the_nodes_dotted_names() -> None:
    documented = set(re.findall(r"^\| `([a-z_]+\.[A-Za-z_0-9]+)` \|", (DOCS / "node_parameters.md").read_text(), re.M))
    assert set(PARAMETERS) <= documented
    assert {"sava_seat.A_vmax", "fluid.beta", "integration.substeps", "vehicle.m_s"} <= set(PARAMETERS)


def test_grid_is_every_combination_first_axis_slowest(tiny_spec) -> None:  # type: ignore[no-untyped-def]
    pts = tiny_spec.points()
    assert [p.index for p in pts] == list(range(6))
    assert [dict(p.inputs)["sava.A_vmin_ratio"] for p in pts] == [0.25] * 3 + [0.4] * 3
    assert [dict(p.inputs)["fluid.beta"] for p in pts[:3]] == [0.5e9, 1.0e9, 2.0e9]  # YAML's "1.0e9" string read
    both = dict(pts[0].parameters)
    assert both["sava_seat.A_vmin_ratio"] == both["sava_suspension.A_vmin_ratio"] == 0.25
    plant = pts[4].plant()
    assert plant.fluid.beta == 1.0e9 and plant.sava_suspension.A_vmin_ratio == 0.4


def test_grid_range_with_levels() -> None:
    s = parse_spec(spec({"fluid.beta": {"min": 0.5e9, "max": 2e9, "num": 3, "log": True}}))
    assert [dict(p.inputs)["fluid.beta"] for p in s.points()] == pytest.approx([0.5e9, 1e9, 2e9], rel=1e-12)


def test_latin_hypercube_puts_one_sample_in_each_stratum() -> None:
    n = 8
    s = parse_spec(
        spec(
            {"fluid.beta": {"min": 1.0e9, "max": 2.0e9}, "speed_kmh": {"min": 20, "max": 100}},
            design="lhs",
            samples=n,
            seed=5,
        )
    )
    pts = s.points()
    beta = np.array([dict(p.inputs)["fluid.beta"] for p in pts])
    speed = np.array([p.speed_kmh for p in pts])
    assert sorted(np.floor((beta - 1e9) / 1e9 * n).astype(int)) == list(range(n))
    assert sorted(np.floor((speed - 20) / 80 * n).astype(int)) == list(range(n))
    assert s.points() == pts  # the seed fixes the design


def test_random_design_is_seeded_and_integer_axes_stay_integers() -> None:
    doc = spec({"seed": {"min": 0, "max": 3}, "road": ["swell", "white-noise"]}, design="random", samples=20, seed=1)
    a, b = parse_spec(doc).points(), parse_spec(doc).points()
    assert a == b
    assert {p.seed for p in a} <= {0, 1, 2, 3} and len({p.seed for p in a}) > 1
    assert all(isinstance(p.seed, int) for p in a)
    assert {p.road for p in a} == {"swell", "white-noise"}
    other = parse_spec({**doc, "seed": 2}).points()
    assert [p.seed for p in other] != [p.seed for p in a]


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        (spec({"fluid.bta": [1.0]}), "unknown parameter 'fluid.bta'; did you mean 'fluid.beta'"),
        (spec({"fluid.beta": []}), "list of values is empty"),
        (spec({"fluid.beta": ["hard"]}), "fluid.beta must be a number"),
        (spec({"fluid.beta": [1.0e9, 1.0e9]}), "appears twice"),
        (spec({"fluid.beta": {"min": 2.0e9, "max": 1.0e9}}, design="lhs", samples=4), "min must be < max"),
        (spec({"fluid.beta": {"min": 0.0, "max": 1.0e9, "log": True}}, design="random", samples=2), "min > 0"),
        (spec({"fluid.beta": {"min": 1.0, "max": 2.0}}), "needs a list of values or a range with num"),
        (spec({"fluid.beta": [1.0e9]}, design="lhs"), "samples: must be an integer >= 1"),
        (spec({"fluid.beta": [1.0e9]}, samples=3), "applies to random and lhs"),
        (spec({"fluid.beta": [1.0e9]}, design="sobol"), "design: must be one of grid, random, lhs"),
        (spec({"integration.substeps": [2.5]}), "must be an integer"),
        (spec({"road": {"min": 1, "max": 2}}, design="random", samples=2), "takes names, not a range"),
        (spec({"sava_seat.A_vmin_ratio": [0.3, 1.5]}), "point 1 (sava_seat.A_vmin_ratio=1.5): SavaParams.A_vmin_ratio"),
        (spec({"road": ["swell", "cobbles"]}), "point 1 (road=cobbles): unknown road spec 'cobbles'"),
        (spec({"controller": ["lqr"]}), "unknown controller 'lqr'"),
        (spec({"case": ["5"]}), "unknown case '5'"),
        (spec({"speed_kmh": [0.0]}), "speed_kmh must be in"),
        (spec({"model": ["bus"]}), "model must be one of lumped, iso"),
        (spec({"seed": [-1]}), "seed must be >= 0"),
        ({"axes": {"fluid.beta": [1.0e9]}, "base": {"duration": 0}}, "base.duration: must be >= 1e-06 s"),
        ({"axes": {"fluid.beta": [1.0e9]}, "base": {"duration": 1e9}}, "base.duration: must be <= 3600 s"),
        ({"axes": {"fluid.beta": [1.0e9]}, "bse": {}}, "unknown key 'bse'"),
        ({"base": {}, "axes": {}}, "axes: give at least one axis"),
        ({"axes": {"fluid.beta": [1.0e9]}, "base": {"parameters": {"road": "swell"}}}, "set it in base.road"),
        (spec({"fluid.beta": [1.0e9]}, report={"metric": "comfort"}), "report.metric: must be one of"),
        (
            spec({"sava.A_vmin_ratio": [0.3], "sava_seat.A_vmin_ratio": [0.4]}),
            "sava.A_vmin_ratio and sava_seat.A_vmin_ratio both set sava_seat.A_vmin_ratio",
        ),
    ],
)
def test_bad_spec_is_one_clear_error(doc: dict, message: str) -> None:
    with pytest.raises(StudyError) as info:
        parse_spec(doc)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_cli_turns_a_bad_spec_into_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**TINY, "axes": {"fluid.bta": [1.0]}}))
    out = tmp_path / "out"
    assert main(["sweep", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("sava sweep: error: ") and "fluid.beta" in err
    assert not out.exists()  # nothing ran, nothing was created


def test_unreadable_spec_files(tmp_path: Path) -> None:
    with pytest.raises(StudyError, match="cannot read"):
        load_spec(tmp_path / "missing.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("axes: [unclosed\n")
    with pytest.raises(StudyError, match="not valid YAML"):
        load_spec(broken)


def test_example_spec_in_config_is_valid() -> None:
    s = load_spec(CONFIG / "sweeps" / "sweep_example.yaml")
    assert len(s.points()) >= 8
