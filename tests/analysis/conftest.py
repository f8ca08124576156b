"""A shortened experiment grid shared by the analysis tests (white noise 20 s; the swell is full length)."""

from __future__ import annotations

import pytest

from sava_ros.analysis.experiments import ExperimentConfig, ExperimentResults, run_experiments

#: White-noise record of the behaviour tests [s].
SHORT_NOISE = 20.0


@pytest.fixture(scope="session")
def short_grid() -> ExperimentResults:
    return run_experiments(ExperimentConfig(noise_duration=SHORT_NOISE))
