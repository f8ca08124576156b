"""The engine's map is a drop-in for the built-in map: the sensitivity study and the tuner give the same
numbers on it as in one process."""

from __future__ import annotations

import pytest

from sava_ros.analysis.experiments import ExperimentConfig
from sava_ros.analysis.sensitivity import VARIANTS, run_sensitivity, variant_keys
from sava_ros.errors import StudyError
from sava_ros.studies.engine import Engine, open_engine
from sava_ros.studies.tuning import TuneSettings, tune

#: Short runs: the swell must cover the 4 s metric window; 2 s of white noise is enough for equality.
SHORT = ExperimentConfig(noise_duration=2.0, controllers=("lyapunov",))
#: One feasible, one infeasible (reported, not raised) and one road-only variant.
SOME = tuple(v for v in VARIANTS if v.name in ("beta/2", "Avmin 0.5", "seed+1"))


def _square(x: int) -> int:
    return x * x


def test_map_keeps_the_order_of_the_items(engine2: Engine) -> None:
    assert list(engine2.map(_square, range(20))) == [x * x for x in range(20)]


def test_workers_and_scheduler_are_exclusive() -> None:
    with pytest.raises(StudyError, match="not both"), open_engine(workers=2, scheduler="tcp://127.0.0.1:1"):
        pass
    with pytest.raises(StudyError, match=">= 1"), open_engine(workers=0):
        pass


def test_sensitivity_on_the_engine_is_identical(engine2: Engine) -> None:
    ticks: list[object] = []
    serial = run_sensitivity(SHORT, SOME)
    parallel = run_sensitivity(SHORT, SOME, on_run=ticks.append, map_=engine2.map)
    assert len(ticks) == sum(len(variant_keys(v)) for v in SOME)  # the progress bar still counts runs
    assert [s.error is None for s in serial] == [True, False, True]
    for a, b in zip(serial, parallel, strict=True):
        assert (a.variant.name, a.tables, a.max_stroke_usage, a.error) == (
            b.variant.name,
            b.tables,
            b.max_stroke_usage,
            b.error,
        )


def test_tuning_on_the_engine_is_identical(engine2: Engine) -> None:
    settings = TuneSettings(swell_duration=0.5, noise_duration=0.5, maxiter=1, popsize=2)
    serial = tune(("lumped",), settings, workers=map)
    parallel = tune(("lumped",), settings, workers=engine2.map)
    assert serial.weights == parallel.weights
    assert serial.provenance["scores"] == parallel.provenance["scores"]
    assert "deferred" in parallel.provenance["method"]


def test_worker_settings_for_real_clusters_match_the_local_cluster() -> None:
    from pathlib import Path

    import yaml

    from sava_ros.studies.engine import LOCAL_WORKER_CONFIG

    doc = yaml.safe_load((Path(__file__).resolve().parents[2] / "config" / "dask" / "sava.yaml").read_text())
    flat = {
        "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": doc["distributed"]["nanny"]["pre-spawn-environ"][
            "MALLOC_TRIM_THRESHOLD_"
        ],
        "distributed.worker.profile.enabled": doc["distributed"]["worker"]["profile"]["enabled"],
    }
    assert flat == LOCAL_WORKER_CONFIG


def _malloc_env() -> str | None:
    import os

    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


def test_local_workers_run_without_the_trim_threshold(engine2: Engine) -> None:
    assert set(engine2.client.run(_malloc_env).values()) == {None}
