"""The Lyapunov bistate controller of the paper (Eqs. 6-12).

V = 1/2 X^T Q X. Eq. (10) shows that valve i enters V' only through
``-alpha_i C_di sqrt(2|dP_i|/rho) (X^T q_i) sgn(dP_i) A_vi``, so V' is most negative with
``A_vi = A_vmax`` when ``X^T q_i sgn(dP_i) >= 0`` and ``A_vmin`` otherwise (Eqs. 11-12), where q_i is the
column of Q of the pressure dP_i (q_7, q_8 in TEST 1).

Choosing Q. Eq. (9) asks for ``A^T Q + Q A = P < 0``, but the paper's A (no orifice flow) has two zero
eigenvalues (one conserved quantity ``dP_i - alpha_i A_pi * stroke_i`` per SAVA; the paper says one),
so that equation has no unique solution. We design on the model linearised with the valves at their
passive opening (each orifice replaced by its equivalent linear conductance), whose A is Hurwitz, so
``A^T Q + Q A = -W`` has a unique symmetric positive-definite solution for every W > 0.
The equation is solved in scaled coordinates ``X = S Z`` (positions / 1 cm, velocities / 0.1 m/s,
pressures / the passive SAVA's pressure at V0), where W = diag(w) is a meaningful weighting; the
weights w are the tuning knobs (the paper's 'heuristic iterative procedure'; ``sava tune`` automates it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
import yaml

from sava_ros.control import laws as L
from sava_ros.control.base import Case, LawController
from sava_ros.errors import ConfigFileError, ControlError
from sava_ros.files import read_yaml
from sava_ros.models import sava as hyd
from sava_ros.models.layout import StateLayout, layout_for
from sava_ros.models.linear import linear_model
from sava_ros.models.params import PlantParams

#: Scales of the design coordinates: a typical ride motion.
POSITION_SCALE = 0.01  # m
VELOCITY_SCALE = 0.1  # m/s

#: The tuned gains shipped with the package (written by ``sava tune``).
DEFAULT_GAINS_FILE = Path(__file__).resolve().parent.parent / "data" / "lyapunov_gains.yaml"


def state_scales(params: PlantParams) -> np.ndarray:
    """Diagonal of S (X = S Z) for the paper's state vector of ``params.model``."""
    lay = layout_for(params.model)
    V0 = params.integration.linearisation_velocity
    s = np.empty(lay.n_paper)
    for k, name in enumerate(lay.names[: lay.n_paper]):
        if name.startswith("x_"):
            s[k] = POSITION_SCALE
        elif name.startswith("v_"):
            s[k] = VELOCITY_SCALE
    for i, (sv, area) in enumerate(zip(params.savas, hyd.passive_areas(params), strict=True), start=1):
        s[lay.index(f"dP{i}")] = hyd.equivalent_damping(sv, params.fluid, area, V0) * V0 / sv.A_p
    return s


def lyapunov_matrix(params: PlantParams, weights: Sequence[float] | np.ndarray) -> np.ndarray:
    """Q (unscaled, n_paper x n_paper), SPD, solving A^T Q + Q A = -S^-1 diag(w) S^-1 of the passive
    linearisation."""
    lay = layout_for(params.model)
    w = np.asarray(weights, dtype=float)
    if w.shape != (lay.n_paper,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ControlError(
            f"Lyapunov weights must be {lay.n_paper} positive numbers for the "
            f"{lay.kind.value} model ({', '.join(lay.names[: lay.n_paper])}), got {list(w)}"
        )
    A = linear_model(params).A
    S = state_scales(params)
    Az = A * S[None, :] / S[:, None]  # S^-1 A S
    Qz = scipy.linalg.solve_continuous_lyapunov(Az.T, -np.diag(w))
    Q = Qz / np.outer(S, S)
    return 0.5 * (Q + Q.T)  # exactly symmetric despite rounding


@dataclass(frozen=True)
class LyapunovGains:
    """Design weights of each model plus how they were obtained (written by ``sava tune``)."""

    weights: dict[str, tuple[float, ...]]
    provenance: dict[str, Any] = field(default_factory=dict)

    def for_layout(self, layout: StateLayout) -> tuple[float, ...]:
        try:
            w = self.weights[layout.kind.value]
        except KeyError:
            raise ControlError(f"the gains have no weights for the {layout.kind.value} model") from None
        if len(w) != layout.n_paper:
            raise ControlError(f"{layout.kind.value} weights need {layout.n_paper} values, got {len(w)}")
        return tuple(w)

    def save(self, path: str | Path) -> None:
        data = {
            "weights": {k: [float(x) for x in v] for k, v in self.weights.items()},
            "state_order": {k: list(layout_for(k).names[: layout_for(k).n_paper]) for k in self.weights},
            "provenance": self.provenance,
        }
        Path(path).write_text(yaml.safe_dump(data, sort_keys=False))

    @classmethod
    def load(cls, path: str | Path = DEFAULT_GAINS_FILE) -> LyapunovGains:
        p = Path(path)
        if not p.exists():
            raise ConfigFileError(f"gain file {p} not found; run 'sava tune' or pass an existing file")
        data = read_yaml(p, what="gain file", error=ConfigFileError)
        if not isinstance(data, dict) or not isinstance(data.get("weights"), dict):
            raise ConfigFileError(f"gain file {p} has no 'weights' mapping")
        try:
            weights = {str(k): tuple(float(x) for x in v) for k, v in data["weights"].items()}
            return cls(weights=weights, provenance=dict(data.get("provenance") or {}))
        except (TypeError, ValueError) as err:
            raise ConfigFileError(
                f"gain file {p}: 'weights' must map a model to a list of numbers, and 'provenance' be a mapping ({err})"
            ) from err

    @classmethod
    def untuned(cls) -> LyapunovGains:
        """Unit weights in the scaled coordinates: the starting point of the tuning."""
        return cls(
            weights={k: (1.0,) * layout_for(k).n_paper for k in ("lumped", "iso")},
            provenance={"method": "unit weights (untuned)"},
        )


def default_gains() -> LyapunovGains:
    return LyapunovGains.load(DEFAULT_GAINS_FILE) if DEFAULT_GAINS_FILE.exists() else LyapunovGains.untuned()


class LyapunovBistate(LawController):
    """Bistate valve law of Eqs. (11)-(12) with Q from the passive linearisation."""

    name = "lyapunov"
    law = L.LAW_LYAPUNOV

    def __init__(
        self,
        params: PlantParams,
        case: Case | str | int = Case.BOTH,
        *,
        weights: Sequence[float] | np.ndarray | None = None,
        gains: LyapunovGains | None = None,
    ) -> None:
        lay = layout_for(params.model)
        if weights is None:
            weights = (gains or default_gains()).for_layout(lay)
        self.weights = tuple(float(w) for w in weights)
        self.Q = lyapunov_matrix(params, self.weights)
        super().__init__(params, case)

    def _extra_gains(self) -> np.ndarray:
        lay = layout_for(self.params.model)
        n = lay.n_paper
        q1 = self.Q[:, lay.dp1]
        q2 = self.Q[:, lay.dp2]
        return np.concatenate([[n], q1, q2, [lay.dp1, lay.dp2]])

    def switching_functions(self, x: np.ndarray) -> tuple[float, float]:
        """X^T q_i sgn(dP_i) for both valves (Eqs. 11-12), for inspection and tests."""
        x = np.asarray(x, dtype=float)
        return (L.lyapunov_switch(x, self.gains, 0), L.lyapunov_switch(x, self.gains, 1))

    def lyapunov_value(self, x: np.ndarray) -> float:
        """V = 1/2 X^T Q X (Eq. 6)."""
        X = np.asarray(x, dtype=float)[: self.Q.shape[0]]
        return float(0.5 * X @ self.Q @ X)
