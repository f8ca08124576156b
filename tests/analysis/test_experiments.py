"""The experiment grid: the swell results the paper's design must give, command limits, rattle space.

The white-noise runs are shortened to 20 s here (these tests are about behaviour, not smooth spectra);
the swell runs are full length, so the swell assertions test the same numbers ``sava reproduce`` reports.
"""

from __future__ import annotations

import pytest

from sava_ros.analysis.experiments import (
    BASELINE,
    CONTROLLED_CASES,
    PAPER_CONTROLLER,
    ExperimentConfig,
    ExperimentResults,
    plan,
    run_experiments,
)
from sava_ros.analysis.metrics import command_excess, compute_table
from sava_ros.analysis.paper import TABLES, Road
from sava_ros.analysis.report import report_markdown
from sava_ros.analysis.reproduction import summarise
from sava_ros.control.base import Case
from sava_ros.control.registry import CONTROLLERS
from sava_ros.errors import ParameterError
from sava_ros.models.layout import ModelKind

from .conftest import SHORT_NOISE

SWELL_TABLES = [t for t in TABLES if t.road is Road.SWELL]
#: A reduction must exceed this to count as a reduction (percent): rounding of the reported 0.1 %.
REDUCES = 0.05


@pytest.fixture(scope="module")
def grid(short_grid: ExperimentResults) -> ExperimentResults:
    return short_grid


def test_plan_covers_the_grid_once() -> None:
    keys = plan(tuple(CONTROLLERS))
    assert len(keys) == len(set(keys))
    n_ctrl = len(dict.fromkeys([PAPER_CONTROLLER, *CONTROLLERS]))
    assert len(keys) == 2 * 2 * (1 + n_ctrl * len(CONTROLLED_CASES))
    assert sum(k.controller == BASELINE for k in keys) == 4


def test_grid_has_every_run(grid: ExperimentResults) -> None:
    for model in (ModelKind.LUMPED, ModelKind.ISO):
        for road in (Road.SWELL, Road.WHITE_NOISE):
            for name in CONTROLLERS:
                runs = grid.cases(model, road, name)
                assert set(runs) == set(Case)
                assert runs[Case.PASSIVE] is grid.get(model, road, PAPER_CONTROLLER, Case.PASSIVE)
                assert runs[Case.BOTH].params.model is model
    assert grid.get(ModelKind.LUMPED, Road.WHITE_NOISE, PAPER_CONTROLLER, Case.BOTH).t[-1] == pytest.approx(
        SHORT_NOISE - 1e-3
    )


@pytest.mark.parametrize("spec", SWELL_TABLES, ids=lambda s: f"table{s.number}")
@pytest.mark.parametrize("column", [0, 1], ids=["peak", "rms"])
def test_swell_cases_2_3_reduce_and_case_4_reduces_most(grid: ExperimentResults, spec, column: int) -> None:
    """The paper's swell tables (2, 3, 6, 7): SAVA seat and SAVA suspension each reduce, both reduce most."""
    table = compute_table(spec, grid.cases(spec.model, spec.road), grid.config.metrics)
    red = {c: v[column] for c, v in table.reductions().items()}
    assert red[2] > REDUCES, f"table {spec.number}: case 2 does not reduce: {red}"
    assert red[3] > REDUCES, f"table {spec.number}: case 3 does not reduce: {red}"
    assert red[4] > max(red[2], red[3]), f"table {spec.number}: case 4 is not the largest reduction: {red}"


def test_commands_stay_within_valve_limits(grid: ExperimentResults) -> None:
    for key, run in grid.runs.items():
        assert command_excess(run) == 0.0, key


def test_rattle_space_excess_is_flagged_in_the_report(tmp_path) -> None:
    """An 8 cm swell drives a SAVA beyond its half stroke; the summary and the report must say so."""
    cfg = ExperimentConfig(
        noise_duration=SHORT_NOISE, controllers=(PAPER_CONTROLLER,), swell_options=(("height", 0.08),)
    )
    res = run_experiments(cfg)
    rep = summarise(res)
    exceeded = {k for k, r in res.runs.items() if max(r.stroke_usage()) > 1.0}
    assert exceeded, "the 8 cm swell was expected to exceed the rattle space"
    assert {k for k, _ in rep.rattle} == exceeded
    md = report_markdown(rep, tmp_path)
    assert md.count("RATTLE SPACE EXCEEDED") == len(exceeded)


def test_no_rattle_flag_when_within_stroke(grid: ExperimentResults, tmp_path) -> None:
    rep = summarise(grid)
    within = all(max(r.stroke_usage()) <= 1.0 for r in grid.runs.values())
    assert (len(rep.rattle) == 0) == within
    md = report_markdown(rep, tmp_path)
    assert ("RATTLE SPACE EXCEEDED" in md) == (not within)


def test_config_rejects_bad_values() -> None:
    with pytest.raises(ParameterError):
        ExperimentConfig(noise_duration=0.0)
    with pytest.raises(ParameterError):
        ExperimentConfig(swell_duration=1.0)  # shorter than the 0-4 s window
    with pytest.raises(ParameterError):
        ExperimentConfig(controllers=("no-such",))


@pytest.mark.parametrize("spec", TABLES, ids=lambda s: f"table{s.number}")
def test_case_1_against_itself_reduces_nothing(grid: ExperimentResults, spec) -> None:
    base = grid.get(spec.model, spec.road, PAPER_CONTROLLER, Case.PASSIVE)
    table = compute_table(spec, dict.fromkeys(Case, base), grid.config.metrics)
    assert all(red == (0.0, 0.0) for red in table.reductions().values())
