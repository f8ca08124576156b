"""``sava bag verify-controller``: a correct bag passes, an altered command or another controller's bag
reports the first mismatch with exit 1, user errors exit 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sava_ros.analysis.recorded import load_recorded_run
from sava_ros.analysis.verify import matching_controllers, verify_controller
from sava_ros.cli.main import main
from sava_ros.contract import ns_from_s
from sava_ros.control.base import Case
from tests.replay.bags import run, write_run_bag

#: The command altered in the regression bag, and by how little (one ulp is a mismatch).
ALTERED = 137


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("verify")
    lyapunov = run(duration=0.4)
    skyhook = run(controller="skyhook", road="white-noise", duration=1.0)

    def nudge(k: int, areas: np.ndarray) -> np.ndarray:
        if k == ALTERED:
            areas[1] = np.nextafter(areas[1], np.inf)
        return areas

    return {
        "good": write_run_bag(d / "good", lyapunov),
        "altered": write_run_bag(d / "altered", lyapunov, edit=nudge),
        "skyhook": write_run_bag(d / "skyhook", skyhook),
        "sim": d,
    }


def test_correct_bag_reproduces_every_command(bags: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    result = verify_controller(load_recorded_run(bags["good"]))
    assert result.ok and result.compared == 400 and result.case is Case.BOTH
    assert main(["bag", "verify-controller", str(bags["good"])]) == 0
    assert "all 400 recorded commands reproduced bit for bit" in capsys.readouterr().out


def test_altered_command_is_the_first_mismatch(bags: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    rec = load_recorded_run(bags["altered"])
    result = verify_controller(rec)
    assert not result.ok and result.mismatches == 1
    m = result.mismatch
    assert m is not None and m.index == ALTERED and m.stamp_ns == ns_from_s(ALTERED * 1e-3)
    assert m.expected is not None and m.got is not None
    assert m.expected[0] == m.got[0] and m.expected[1] == np.nextafter(m.got[1], np.inf)
    assert main(["bag", "verify-controller", str(bags["altered"])]) == 1
    out = capsys.readouterr().out
    assert f"first at state {ALTERED} (stamp {m.stamp_ns} ns" in out and repr(m.expected[1]) in out


def test_bag_of_another_controller(bags: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    rec = load_recorded_run(bags["skyhook"])
    result = verify_controller(rec, "lyapunov")
    assert not result.ok and result.mismatch is not None and result.mismatch.index > 0
    assert verify_controller(rec, "skyhook").ok
    assert matching_controllers(rec, exclude="lyapunov") == ["skyhook"]
    assert main(["bag", "verify-controller", str(bags["skyhook"])]) == 1
    assert "the recorded commands are those of: skyhook" in capsys.readouterr().out
    assert main(["bag", "verify-controller", str(bags["skyhook"]), "--controller", "skyhook"]) == 0


def test_explicit_case_changes_the_verdict(bags: dict[str, Path]) -> None:
    assert main(["bag", "verify-controller", str(bags["good"]), "--case", "seat"]) == 1
    assert main(["bag", "verify-controller", str(bags["good"]), "--case", "4"]) == 0


def test_user_errors_exit_2(bags: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bag", "verify-controller", str(tmp_path / "missing")]) == 2
    assert main(["bag", "verify-controller", str(bags["good"]), "--controller", "nope"]) == 2
    assert main(["bag", "verify-controller", str(bags["good"]), "--case", "sideways"]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and "unknown controller 'nope'" in err and "unknown case" in err
