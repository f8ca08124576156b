"""The road-leak sensitivity table of docs/estimation.md section 6 (``--road-leak-time``)."""

from __future__ import annotations

import re

import pytest

from sava_ros.analysis.estimation import estimator_rows, main
from sava_ros.analysis.experiments import ExperimentConfig


def test_the_default_leak_row_is_the_default_filter(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--quick", "--road-leak-time", "0.3", "3"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if re.match(r"\| [0-9.]+ \|", line)]
    assert [r.split("|")[1].strip() for r in rows] == ["0.3", "3"]
    default = next(r for r in estimator_rows(ExperimentConfig.quick()) if r.table == 4)
    assert f"| {default.estimated[0]:.1f} / {default.estimated[1]:.1f} |" in rows[0]
    # a long leak feeds the law slowly drifting positions: a different result, not a copy of the default
    assert f"| {default.estimated[0]:.1f} / {default.estimated[1]:.1f} |" not in rows[1]


def test_a_bad_leak_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--quick", "--road-leak-time", "-1"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "road_leak_time" in err and "Traceback" not in err
