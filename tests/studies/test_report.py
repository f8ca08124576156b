"""The sweep report's computations on hand-made frames, and docs that name every result column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from sava_ros.studies.report import BINS, heat_table, main_effects, pareto_front
from sava_ros.studies.sweep import METRICS

DOCS = Path(__file__).resolve().parents[2] / "docs"


def frame(**columns: list) -> pd.DataFrame:
    n = len(next(iter(columns.values())))
    return pd.DataFrame({"point": range(n), **columns, "error": [""] * n})


def test_main_effects_average_over_the_other_axes_and_skip_failed_points() -> None:
    f = frame(a=[1, 1, 2, 2, 2], b=[10, 20, 10, 20, 30], wk_rms=[1.0, 3.0, 5.0, 7.0, np.nan])
    f.loc[4, "error"] = "SimulationError: boom"
    eff = main_effects(f, "a", "wk_rms")
    assert list(eff["mean"]) == [2.0, 6.0] and list(eff["count"]) == [2, 2]
    assert list(eff["min"]) == [1.0, 5.0] and list(eff["max"]) == [3.0, 7.0]
    heat = heat_table(f, "b", "a", "wk_rms")
    assert heat.loc[2, 20] == 7.0 and heat.loc[1, 10] == 1.0 and 30 not in heat.columns


def test_sampled_axes_are_binned() -> None:
    x = np.linspace(0.0, 1.0, 40)
    eff = main_effects(frame(x=list(x), wk_rms=list(2 * x)), "x", "wk_rms")
    assert len(eff) == BINS and int(eff["count"].sum()) == 40
    assert np.all(np.diff(eff["mean"].to_numpy()) > 0)


def test_pareto_front_is_exactly_the_non_dominated_points() -> None:
    rng = np.random.default_rng(0)
    f = frame(wk_rms=list(rng.random(60)), tyre_rms=list(rng.random(60)))
    front = set(pareto_front(f, "wk_rms")["point"])
    pts = f[["wk_rms", "tyre_rms"]].to_numpy()
    dominated = {i for i in range(60) if any((pts[j] <= pts[i]).all() and (pts[j] < pts[i]).any() for j in range(60))}
    assert front == set(range(60)) - dominated and front


def test_docs_describe_every_result_column() -> None:
    text = (DOCS / "studies.md").read_text()
    missing = [m for m in METRICS if f"`{m}`" not in text]
    assert not missing
