"""Sensitivity variants and the >10-point differences they back."""

from __future__ import annotations

from sava_ros.analysis.experiments import ExperimentConfig, ExperimentResults, plan, run_experiments
from sava_ros.analysis.metrics import compute_table
from sava_ros.analysis.paper import TABLES, Road
from sava_ros.analysis.reproduction import DIFFERENCE_POINTS, summarise
from sava_ros.analysis.sensitivity import VARIANTS, count_runs, run_variant, variant_keys
from sava_ros.models.params import PlantParams

BY_NAME = {v.name: v for v in VARIANTS}
QUICK = ExperimentConfig.quick(controllers=("lyapunov",))


def test_infeasible_variant_is_reported_not_raised() -> None:
    calls = []
    res = run_variant(BY_NAME["Avmin 0.5"], QUICK, on_run=calls.append)
    assert res.error is not None and "A_vmin" in res.error
    assert res.tables == {}
    assert len(calls) == len(variant_keys(BY_NAME["Avmin 0.5"]))  # a progress bar still reaches its total


def test_swell_variant_changes_only_swell_tables() -> None:
    res = run_variant(BY_NAME["swell h 2 cm"], QUICK)
    assert res.error is None
    assert set(res.tables) == {t.number for t in TABLES if t.road is Road.SWELL}
    assert all(set(cells) == {2, 3, 4} for cells in res.tables.values())


def test_parameter_variants_change_the_plant_and_road_variants_do_not() -> None:
    p = PlantParams()
    for v in VARIANTS:
        changes_road = bool(v.swell_options) or v.seed_offset != 0
        assert (v.change(p) == p) == changes_road, v.name


def test_count_runs_matches_keys() -> None:
    assert count_runs(VARIANTS) == sum(len(variant_keys(v)) for v in VARIANTS)


def test_every_cell_beyond_threshold_is_explained(short_grid: ExperimentResults) -> None:
    rep = summarise(short_grid)
    listed = {(d.table, d.case, d.column) for d in rep.differences}
    expected = set()
    for n, table in rep.tables.items():
        for case, paper in table.spec.paper.items():
            ours = table.reductions()[case]
            for j, col in enumerate(("peak", "rms")):
                if abs(ours[j] - paper[j]) > DIFFERENCE_POINTS:
                    expected.add((n, case, col))
    assert listed == expected
    for d in rep.differences:  # without variants the spread is the nominal value alone
        assert d.spread == (d.ours, d.ours)
        assert d.closest == ("nominal", d.ours)


def test_seed_variant_runs_only_white_noise_with_another_seed() -> None:
    v = BY_NAME["seed+1"]
    assert v.roads == (Road.WHITE_NOISE,)
    res = run_variant(v, QUICK)
    assert set(res.tables) == {t.number for t in TABLES if t.road is Road.WHITE_NOISE}
    base = run_experiments(QUICK, [k for k in plan(QUICK.controllers) if k.road is Road.WHITE_NOISE])
    nominal = {
        t.number: compute_table(t, base.cases(t.model, t.road), QUICK.metrics).reductions()
        for t in TABLES
        if t.road is Road.WHITE_NOISE
    }
    assert all(res.tables[n] != nominal[n] for n in nominal)
