"""Baseline semi-active laws practitioners compare against (each a compiled law, same interface).

For valve i the body above it has velocity ``v_up`` (seat: the seat/occupant; suspension: the sprung
mass), the body below ``v_low``, and the stroke rate is ``v_rel = v_up - v_low``. A small opening means
a large damping force.
"""

from __future__ import annotations

import math

import numpy as np

from sava_ros.control import laws as L
from sava_ros.control.base import Case, LawController
from sava_ros.errors import ControlError
from sava_ros.files import quote
from sava_ros.models.params import PlantParams
from sava_ros.models.sava import supported_body


class OnOffSkyhook(LawController):
    """Damp hard (A_vmin) when v_up * v_rel > 0, i.e. when a damper to the sky would pull the same way."""

    name = "skyhook"
    law = L.LAW_SKYHOOK


class OnOffGroundhook(LawController):
    """Damp hard when -v_low * v_rel > 0: a damper to the ground under the lower body (tyre-force oriented)."""

    name = "groundhook"
    law = L.LAW_GROUNDHOOK


class ClippedSkyhook(LawController):
    """Continuous skyhook: the area whose quadratic SAVA force best matches c_sky * v_up, clipped.

    ``c_sky`` defaults to twice the critical damping of the supported body (seat: m_a on k_a; suspension:
    m_s on k_s), a common skyhook gain.
    """

    name = "skyhook-continuous"
    law = L.LAW_SKYHOOK_CONTINUOUS

    def __init__(
        self, params: PlantParams, case: Case | str | int = Case.BOTH, *, c_sky: tuple[float, float] | None = None
    ) -> None:
        gains = [2.0 * 2.0 * math.sqrt(m * k) for m, k in supported_body(params)] if c_sky is None else list(c_sky)
        if len(gains) != 2 or not all(math.isfinite(c) and c > 0 for c in gains):
            raise ControlError(f"c_sky must be two positive damping values [N s/m], got {quote(c_sky)}")
        self.c_sky = (float(gains[0]), float(gains[1]))
        super().__init__(params, case)

    def _extra_gains(self) -> np.ndarray:
        kq = [self.params.fluid.rho * sv.A_p**3 / (2.0 * sv.C_d**2) for sv in self.params.savas]
        return np.array([*self.c_sky, *kq])
