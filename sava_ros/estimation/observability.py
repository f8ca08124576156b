"""What the rig's channels can observe: the observability rank of (F, H_channels) per channel subset.

Computed on the augmented model with a pure random-walk road (no leak: the leak is an assumption of the
filter, not information from a sensor), at the passive valve openings, by the Popov-Belevitch-Hautus
test in coordinates scaled by each state's stationary std (the raw states span 1e-3 m .. 1e5 Pa): a mode
with eigenvalue lambda is unobservable when ``[lambda I - F; H]`` loses rank. The largest rank any rig
can reach is ``n_paper`` of the ``n_paper + 1`` states: the common translation of every body *and* the
road changes no stroke, no dP and no acceleration.

``sava estimation-table`` is not a command; the table in docs/estimation.md is :func:`markdown_table`'s
output (``python -m sava_ros.estimation.observability``), and ``tests/estimation`` checks that they agree.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from sava_ros.estimation.model import MEASURED, AugmentedModel, augmented_model
from sava_ros.models import sava as hyd
from sava_ros.models.layout import ModelKind, layout_for
from sava_ros.models.params import PlantParams
from sava_ros.road.random_road import DEFAULT_G_V

#: Smallest singular value (of the scaled, row-normalised PBH matrix) still counted as rank.
RANK_TOL = 1e-7

#: Channel groups of the table (what a rig has or lacks as a unit).
GROUPS: dict[str, tuple[str, ...]] = {
    "strokes": ("stroke_seat", "stroke_suspension"),
    "rates": ("stroke_rate_seat", "stroke_rate_suspension"),
    "dP": ("dp_seat", "dp_suspension"),
    "acc": ("acc_seat", "acc_sprung", "acc_unsprung"),
}

#: The subsets the documented table lists.
TABLE_SUBSETS: tuple[tuple[str, ...], ...] = (
    ("strokes", "rates", "dP", "acc"),
    ("strokes", "rates", "dP"),
    ("strokes", "dP", "acc"),
    ("dP", "acc"),
    ("strokes",),
    ("dP",),
    ("acc",),
    ("acc_sprung",),
    ("acc_unsprung",),
    ("dp_seat", "acc_sprung"),
)


def expand(subset: tuple[str, ...]) -> tuple[str, ...]:
    """Channel names of a subset of group and channel names."""
    out: list[str] = []
    for name in subset:
        out.extend(GROUPS.get(name, (name,)))
    return tuple(c for c in MEASURED if c in out)


def observability_rank(params: PlantParams, channels: tuple[str, ...]) -> int:
    """Rank of the observable subspace of the random-walk-road model seen through ``channels``."""
    areas = hyd.passive_areas(params)

    def model(leak: float) -> AugmentedModel:
        return augmented_model(
            params,
            areas,
            road_velocity_psd=DEFAULT_G_V,
            road_leak_time=leak,
            flow_error_psd=(1e-12, 1e-12),
            accel_error_psd=1e-2,
        )

    scale = np.sqrt(np.diag(model(1.0).stationary_covariance()))  # any leak: only for the scaling
    am = model(math.inf)
    F = am.F * scale[None, :] / scale[:, None]
    rows = [MEASURED.index(c) for c in channels]
    m = F.shape[0]
    if not rows:
        return 0
    H = am.H[rows] * scale[None, :]
    H = H / np.linalg.norm(H, axis=1, keepdims=True)
    lost = 0
    for lam in np.unique(np.round(np.linalg.eigvals(F), 9)):
        pbh = np.vstack([(lam * np.eye(m) - F) / (1.0 + abs(lam)), H])
        s = np.linalg.svd(pbh, compute_uv=False)
        lost += int(np.sum(s < RANK_TOL))
    return m - lost


def rank_table(kinds: tuple[ModelKind, ...] = (ModelKind.LUMPED, ModelKind.ISO)) -> list[tuple[str, list[int]]]:
    """(subset label, rank per model) for :data:`TABLE_SUBSETS`."""
    params = {k: PlantParams.default(k) for k in kinds}
    out = []
    for subset in TABLE_SUBSETS:
        out.append((" + ".join(subset), [observability_rank(params[k], expand(subset)) for k in kinds]))
    return out


def markdown_table() -> str:
    """The observability table of docs/estimation.md."""
    kinds = (ModelKind.LUMPED, ModelKind.ISO)
    sizes = [layout_for(k).n_paper + 1 for k in kinds]
    lines = [
        "| channels | TEST 1 rank (of " + str(sizes[0]) + ") | TEST 2 rank (of " + str(sizes[1]) + ") |",
        "|---|---|---|",
    ]
    for label, ranks in rank_table(kinds):
        lines.append(f"| {label} | {ranks[0]} | {ranks[1]} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(markdown_table() + "\n")
