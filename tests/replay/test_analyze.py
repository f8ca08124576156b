"""``sava analyze``: per-run metrics from one bag, the paper's comparison tables from four, the same
numbers as the offline analysis of the same runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sava_ros.analysis.experiments import ExperimentConfig
from sava_ros.analysis.metrics import comfort, compute_table, time_metric
from sava_ros.analysis.paper import TABLES_BY_NUMBER, Road
from sava_ros.analysis.recorded import load_recorded_run
from sava_ros.analysis.replay import analysis_view, analyze, infer_road
from sava_ros.cli.main import main
from sava_ros.control.base import Case
from sava_ros.sim.result import SimResult
from tests.replay.bags import WALL_PERIOD_NS, run, write_run_bag

CASES = ("passive", "seat", "suspension", "both")
#: The swell runs of Tables 2 and 3 [s]: the bump is over by 0.56 s; the 0-4 s window takes what there is.
SWELL_S = 2.0


@pytest.fixture(scope="module")
def swell(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, SimResult], dict[str, Path]]:
    d = tmp_path_factory.mktemp("analyze")
    sims = {c: run(case=c, duration=SWELL_S) for c in CASES}
    return sims, {c: write_run_bag(d / f"swell_{c}", sims[c]) for c in CASES}


def test_one_bag(swell: tuple[dict[str, SimResult], dict[str, Path]], tmp_path: Path) -> None:
    sims, bags = swell
    out = tmp_path / "one"
    assert main(["analyze", str(bags["both"]), "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"report.md", "results.json", "swell_both_a_a.png", "swell_both_stroke1.png"} <= names
    assert not any(n.startswith("fig") for n in names)  # no comparison figures without the four cases
    res = json.loads((out / "results.json").read_text())
    assert set(res) == {"runs"}
    r = res["runs"][0]
    sim = sims["both"]
    window = ExperimentConfig().metrics.window
    seat = time_metric(sim, "a_a", window)
    assert (r["case"], r["road"], r["model"], r["mode"]) == (4, "swell", "lumped", "lockstep")
    assert (r["seat_peak"], r["seat_rms"]) == (seat.peak, seat.rms)
    assert r["wk_rms"] == comfort(sim, "a_a", window).wk_rms
    assert r["stroke_usage"] == list(sim.stroke_usage())
    assert r["timing"]["counts"]["/sava/state"] == len(sim.t)
    assert r["timing"]["rates_hz"]["/sava/state"] == pytest.approx(1e9 / WALL_PERIOD_NS)
    report = (out / "report.md").read_text()
    assert "## Timing" in report and "no comparison for lumped swell: recorded case(s) 4" in report


def test_four_bags_give_the_papers_tables(swell: tuple[dict[str, SimResult], dict[str, Path]], tmp_path: Path) -> None:
    sims, bags = swell
    out = tmp_path / "four"
    assert main(["analyze", *(str(bags[c]) for c in reversed(CASES)), "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"fig05_seat_accel_swell.png", "fig06_seat_deflection_swell.png"} <= names
    res = json.loads((out / "results.json").read_text())
    assert set(res["tables"]) == {"2", "3"} and len(res["runs"]) == 4
    offline = {Case(c): sims[c] for c in CASES}
    for number in (2, 3):
        table = compute_table(TABLES_BY_NUMBER[number], offline, ExperimentConfig().metrics)
        ours = {str(c): [round(p, 1) + 0.0, round(r, 1) + 0.0] for c, (p, r) in table.reductions().items()}
        assert res["tables"][str(number)]["ours"] == ours
    assert "lumped" in res["comfort"] and "lyapunov" in res["controllers"]["lumped"]["swell"]
    report = (out / "report.md").read_text()
    assert "### Table 2" in report and "### Table 3" in report and "Controller comparison" in report


def test_cases_option_and_duplicates(
    swell: tuple[dict[str, SimResult], dict[str, Path]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, bags = swell
    runs = [load_recorded_run(bags[c]) for c in CASES]
    a = analyze(runs, cases=[Case.PASSIVE, Case.SEAT, Case.SUSPENSION, Case.BOTH])
    assert a.reproduction is not None and sorted(a.reproduction.tables) == [2, 3]
    assert (
        main(["analyze", str(bags["seat"]), str(bags["both"]), "--cases", "4", "4", "--out", str(tmp_path / "dup")])
        == 2
    )
    assert "give each bag its case with --cases" in capsys.readouterr().err
    assert main(["analyze", str(bags["seat"]), "--cases", "1", "2", "--out", str(tmp_path / "n")]) == 2


def test_damaged_bag_is_analysed_with_a_warning(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_run_bag(tmp_path / "cut", run(duration=2.0), chunk_size=32 * 1024)
    mcap = bag / "cut_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: 2 * mcap.stat().st_size // 3])
    assert main(["analyze", str(bag), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "sava analyze: warning:" in err and "sava bag repair" in err
    assert "## Warnings" in (tmp_path / "out" / "report.md").read_text()


def test_realtime_run_is_analysed_on_its_period_grid(tmp_path: Path) -> None:
    sim = run(road="white-noise", duration=1.0)
    rec = load_recorded_run(write_run_bag(tmp_path / "rt", sim, realtime=True, wall_period_ns=1_000_000))
    assert rec.timing.mode == "realtime" and "stamp" in rec.timing.latency
    assert rec.result.road.tobytes() == sim.road.tobytes()  # the newest road sample sent before each state
    assert rec.timing.road_fallbacks == len(sim.t)
    view = analysis_view(rec)
    np.testing.assert_allclose(view.t, sim.t, rtol=0, atol=1e-12)
    assert view.x.tobytes() == sim.x.tobytes() and infer_road(view) is Road.WHITE_NOISE
    assert comfort(view, "a_a").wk_rms == pytest.approx(comfort(sim, "a_a").wk_rms, rel=1e-12)
