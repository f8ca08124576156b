from __future__ import annotations

from pathlib import Path

import pytest

from tests.bag.bagdata import Sample, samples, write_samples


@pytest.fixture(scope="session")
def sample_messages() -> list[Sample]:
    """1200 real CDR messages over four topics (300 per topic), 1 ms apart."""
    return samples(1200)


@pytest.fixture
def sample_bag(tmp_path: Path, sample_messages: list[Sample]) -> Path:
    """A closed bag of the sample messages with default writer options."""
    return write_samples(tmp_path / "sample", sample_messages)
