"""``sava tune``'s output file: the working directory by default, never the packaged file unasked, no
overwrite without --force, and a hint on how to use the result."""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace

import pytest

from sava_ros.cli.main import main
from sava_ros.control.lyapunov import DEFAULT_GAINS_FILE, LyapunovGains
from sava_ros.studies.settings import TuneSettings


@dataclasses.dataclass(frozen=True)
class ShortRoads(TuneSettings):
    """The smallest search that still runs every part of the command (with --maxiter 1 --popsize 2)."""

    swell_duration: float = 0.5
    noise_duration: float = 0.5


@pytest.fixture
def tiny_tune(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """Run ``sava tune`` in ``tmp_path`` on short roads, in this process (no Dask cluster to start)."""

    @contextlib.contextmanager
    def in_process(**_: object) -> Iterator[SimpleNamespace]:
        yield SimpleNamespace(map=map)

    monkeypatch.setattr("sava_ros.studies.engine.open_engine", in_process)
    monkeypatch.setattr("sava_ros.cli.tune.TuneSettings", ShortRoads)
    monkeypatch.chdir(tmp_path)
    return tmp_path


ARGS = ["tune", "--model", "lumped", "--maxiter", "1", "--popsize", "2", "--no-progress"]


def test_tune_writes_the_working_directory_and_refuses_to_overwrite(
    tiny_tune: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    packaged = DEFAULT_GAINS_FILE.read_bytes()
    assert main(ARGS) == 0
    out = tiny_tune / "lyapunov_gains.yaml"
    gains = LyapunovGains.load(out)
    assert set(gains.weights) == {"lumped"} and gains.provenance["scores"]["lumped"]["evaluations"] > 0
    assert DEFAULT_GAINS_FILE.read_bytes() == packaged  # the installed package is untouched
    captured = capsys.readouterr()
    assert "wrote lyapunov_gains.yaml" in captured.out
    assert f"gains_file:={out}" in captured.err and f"--gains {out}" in captured.err
    assert f"cp {out} {DEFAULT_GAINS_FILE}" in captured.err

    before = out.read_bytes()
    assert main(ARGS) == 2  # refused before the search starts
    err = capsys.readouterr().err.strip()
    assert err == "sava tune: error: lyapunov_gains.yaml exists; pass --force to replace it, or choose another --out"
    assert out.read_bytes() == before


def test_force_updates_one_model_and_keeps_the_other(tiny_tune: Path) -> None:
    out = tiny_tune / "mine.yaml"
    LyapunovGains(weights={"lumped": (9.0,) * 8, "iso": (7.0,) * 11}, provenance={"method": "by hand"}).save(out)
    old = LyapunovGains.load(out)
    assert main([*ARGS, "--out", str(out), "--force"]) == 0
    new = LyapunovGains.load(out)
    assert new.weights["iso"] == old.weights["iso"]  # --model lumped leaves the iso weights alone
    assert new.weights["lumped"] != old.weights["lumped"]


@pytest.mark.parametrize(
    ("out", "message"),
    [
        ("missing/dir/g.yaml", "directory missing/dir does not exist"),
        (".", "is a directory"),
    ],
)
def test_bad_out_is_one_line(tiny_tune: Path, capsys: pytest.CaptureFixture[str], out: str, message: str) -> None:
    assert main([*ARGS, "--out", out]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_tune_reports_every_generation() -> None:
    from sava_ros.studies.tuning import tune

    calls: list[tuple[str, float]] = []
    gains = tune(("lumped",), ShortRoads(maxiter=2, popsize=2), on_generation=lambda m, j: calls.append((m, j)))
    assert [m for m, _ in calls] == ["lumped", "lumped"]  # one call per generation
    best = [j for _, j in calls]
    assert best[1] <= best[0] and best[-1] == pytest.approx(
        gains.provenance["scores"]["lumped"]["objective_tuned"], abs=1e-4
    )


def test_usage_hint_for_the_packaged_file_says_it_is_in_use(tmp_path: Path) -> None:
    from sava_ros.cli.tune import usage_hint

    assert usage_hint(DEFAULT_GAINS_FILE, DEFAULT_GAINS_FILE).endswith("every command now uses these weights")
    other = usage_hint(tmp_path / "g.yaml", DEFAULT_GAINS_FILE)
    assert f"cp {tmp_path / 'g.yaml'} {DEFAULT_GAINS_FILE}" in other
