"""Every figure of the report: labelled axes with units, a legend naming the four cases, the paper's
figure number in the title."""

from __future__ import annotations

import pytest

from sava_ros.analysis.experiments import ExperimentResults
from sava_ros.analysis.report import FIGURES
from sava_ros.analysis.reproduction import Reproduction, summarise


@pytest.fixture(scope="module")
def rep(short_grid: ExperimentResults) -> Reproduction:
    return summarise(short_grid)


@pytest.mark.parametrize("name", list(FIGURES))
def test_figure_is_labelled(rep: Reproduction, name: str) -> None:
    fig = FIGURES[name](rep)
    (ax,) = fig.axes
    number = int(name[3:5])
    assert ax.get_title().startswith(f"Fig. {number}:")
    assert "[" in ax.get_xlabel() and "[" in ax.get_ylabel()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    if number == 7:
        assert any("road velocity" in t for t in labels)
    else:
        assert sum(t[:1] in "1234" for t in labels) == 4
        assert all(line.get_xdata().size > 10 for line in ax.get_lines())
