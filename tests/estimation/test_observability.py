"""The observability ranks: the common translation is the one direction no rig sees; the doc table is current."""

from __future__ import annotations

from pathlib import Path

from sava_ros.estimation.model import MEASURED
from sava_ros.estimation.observability import markdown_table, observability_rank
from sava_ros.models.layout import layout_for
from sava_ros.models.params import PlantParams

DOC = Path(__file__).resolve().parents[2] / "docs" / "estimation.md"


def test_every_rig_misses_exactly_the_common_translation() -> None:
    for kind in ("lumped", "iso"):
        params = PlantParams.default(kind)
        assert observability_rank(params, MEASURED) == layout_for(kind).n_paper
        assert observability_rank(params, ()) == 0


def test_doc_table_is_current() -> None:
    text = DOC.read_text()
    start, end = "<!-- observability-table -->\n", "\n<!-- /observability-table -->"
    table = text[text.index(start) + len(start) : text.index(end)]
    assert table == markdown_table(), (
        "docs/estimation.md is stale: run .venv/bin/python -m sava_ros.estimation.observability"
    )
