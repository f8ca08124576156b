"""``sava simulate --estimator kalman``: the offline loop from the command line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sava_ros.cli.main import main
from sava_ros.sim.result import SimResult


def test_simulate_with_the_estimator_writes_the_run_and_reports_the_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run.npz"
    assert main(["simulate", "--estimator", "kalman", "--duration", "1", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "estimation error RMS / state RMS: x_a" in text and "healthy" in text
    r = SimResult.from_npz(out)
    assert r.meta["estimator"] == "kalman" and len(r.t) == 1000 and np.all(np.isfinite(r.x))


def test_dropped_channels_are_reported_when_they_leave_too_little(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    drop = "stroke_rate_seat,stroke_rate_suspension,dp_seat,dp_suspension,acc_seat,acc_sprung,acc_unsprung"
    args = ["simulate", "--estimator", "kalman", "--duration", "0.5", "--out", str(tmp_path / "r.csv")]
    assert main([*args, "--drop-channels", drop]) == 0
    assert "NOT SUPPORTED" in capsys.readouterr().out  # strokes alone: dP is not observed


def test_unknown_channel_is_an_error(tmp_path: Path) -> None:
    args = ["simulate", "--estimator", "kalman", "--drop-channels", "acc_wheel", "--out", str(tmp_path / "x.csv")]
    assert main(args) != 0
