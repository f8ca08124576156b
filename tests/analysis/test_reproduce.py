"""``sava reproduce``: every file, results.json's exact shape and bytes, a bad --out, the full run."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from sava_ros.analysis.experiments import PAPER_CONTROLLER, ExperimentConfig, plan, run_experiments
from sava_ros.analysis.metrics import compute_table
from sava_ros.analysis.paper import TABLES, Kind, Road
from sava_ros.analysis.pipeline import reproduce
from sava_ros.analysis.report import FIGURES
from sava_ros.cli.main import main

#: The paper's Tables 2-9, copied again here from the paper (not from the package) so a typo in either
#: copy fails: table -> case -> (peak %, RMS %).
PAPER = {
    "2": {"2": [23, 18], "3": [19, 20], "4": [38, 36]},
    "3": {"2": [26, 22], "3": [20, 21], "4": [42, 41]},
    "4": {"2": [31, 24], "3": [33, 33], "4": [45, 41]},
    "5": {"2": [27, 23], "3": [23, 27], "4": [39, 41]},
    "6": {"2": [20, 15], "3": [26, 23], "4": [40, 35]},
    "7": {"2": [17, 16], "3": [22, 22], "4": [36, 35]},
    "8": {"2": [17, 11], "3": [20, 18], "4": [32, 24]},
    "9": {"2": [17, 15], "3": [20, 16], "4": [33, 30]},
}
FILES = ["report.md", "results.json", *FIGURES]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: The brief's limit for the full reproduction on the 2-core machine [s].
FULL_RUN_LIMIT_S = 120.0
#: The RMS columns of the transfer tables from the 120 s record and from a 240 s record of the same seed
#: agree within this [points]: the record is long enough for the band RMS of H1 to have converged
#: (measured <= 0.8 for seeds 0-2). The peak of |H| is not held to this: it is the maximum over a broad
#: plateau and moves up to ~7 points with the record length, which the report's seed+1 variant shows.
LENGTH_RMS_POINTS = 2.0
LONG_NOISE = 240.0


@pytest.fixture(scope="module")
def quick_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("quick")
    assert main(["reproduce", "--out", str(out), "--quick", "--no-progress"]) == 0
    return out


def check_shape(data: dict) -> None:
    assert list(data) == ["tables", "comfort", "controllers"]
    assert list(data["tables"]) == [str(n) for n in range(2, 10)]
    for number, table in data["tables"].items():
        assert list(table) == ["paper", "ours"], number
        assert table["paper"] == PAPER[number]
        assert list(table["ours"]) == ["2", "3", "4"]
        for pair in table["ours"].values():
            assert len(pair) == 2
            assert all(isinstance(v, float) and round(v, 1) == v for v in pair)


def test_cli_writes_every_file(quick_out: Path, capsys) -> None:
    for name in FILES:
        path = quick_out / name
        assert path.is_file() and path.stat().st_size > 0, name
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == PNG_MAGIC, name
    md = (quick_out / "report.md").read_text()
    for n in range(2, 10):
        assert f"### Table {n}:" in md
    for section in (
        "## Ride comfort",
        "## Controller comparison",
        "## Assumptions",
        "## Analysis band",
        "## Sensitivity",
        "docs/model.md",
    ):
        assert section in md


def test_results_json_has_exactly_the_shape(quick_out: Path) -> None:
    data = json.loads((quick_out / "results.json").read_text())
    check_shape(data)
    assert set(data["comfort"]) == {"lumped", "iso"}
    assert set(data["comfort"]["iso"]["swell"]) == {"a_h", "a_b"}
    assert set(data["controllers"]["lumped"]["white-noise"]) >= {PAPER_CONTROLLER}
    for model in data["controllers"].values():
        for road in model.values():
            for ctrl in road.values():
                assert list(ctrl) == ["2", "3", "4"]


def test_same_seed_gives_identical_results_json(quick_out: Path, tmp_path: Path) -> None:
    reproduce(tmp_path, ExperimentConfig.quick(), sensitivity=False)
    assert (tmp_path / "results.json").read_bytes() == (quick_out / "results.json").read_bytes()


def test_other_seed_changes_white_noise_only(quick_out: Path, tmp_path: Path) -> None:
    reproduce(tmp_path, ExperimentConfig.quick(seed=7), sensitivity=False)
    a = json.loads((quick_out / "results.json").read_text())["tables"]
    b = json.loads((tmp_path / "results.json").read_text())["tables"]
    for spec in TABLES:
        same = a[str(spec.number)] == b[str(spec.number)]
        assert same == (spec.kind is Kind.TIME), spec.number


def test_bad_out_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    f = tmp_path / "a_file"
    f.write_text("x")
    assert main(["reproduce", "--out", str(f), "--quick", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a file" in err[0]


@pytest.mark.slow
def test_full_reproduce(tmp_path: Path, capsys) -> None:
    start = time.perf_counter()
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    elapsed = time.perf_counter() - start
    assert elapsed < FULL_RUN_LIMIT_S
    assert "in " in capsys.readouterr().out
    for name in FILES:
        assert (tmp_path / name).is_file(), name
    data = json.loads((tmp_path / "results.json").read_text())
    check_shape(data)
    # The band RMS of H1 has converged at 120 s: a 240 s record of the same seed gives the same RMS columns.
    cfg = ExperimentConfig(noise_duration=LONG_NOISE, controllers=(PAPER_CONTROLLER,))
    res = run_experiments(cfg, [k for k in plan(cfg.controllers) if k.road is Road.WHITE_NOISE])
    for spec in TABLES:
        if spec.kind is not Kind.TRANSFER:
            continue
        longer = compute_table(spec, res.cases(spec.model, spec.road), cfg.metrics).reductions()
        for case, (_, rms) in data["tables"][str(spec.number)]["ours"].items():
            assert abs(rms - longer[int(case)][1]) < LENGTH_RMS_POINTS, (spec.number, case)


def test_estimator_column_is_written_beside_results_json(quick_out: Path) -> None:
    """Tables 2 and 4 with the Kalman filter in the loop: their own files, results.json untouched."""
    data = json.loads((quick_out / "estimator.json").read_text())
    assert set(data) == {"2", "4"} and set(data["2"]) == {"full_state", "estimated", "error_rms_ratio"}
    check_shape(json.loads((quick_out / "results.json").read_text()))  # no new key in results.json
    assert "| 2 |" in (quick_out / "estimator.md").read_text()
