"""The Lyapunov bistate law against its own derivation (Eqs. 6-12)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sava_ros.control.base import Case
from sava_ros.control.lyapunov import LyapunovBistate, LyapunovGains, lyapunov_matrix, state_scales
from sava_ros.errors import ConfigFileError, ControlError
from sava_ros.models import sava as hyd
from sava_ros.models.layout import layout_for
from sava_ros.models.linear import linear_model
from sava_ros.models.params import PlantParams

MODELS = ["lumped", "iso"]


def random_states(params: PlantParams, n: int, seed: int = 0) -> np.ndarray:
    """States of ride magnitude (scaled by the design scales), valves at the passive opening."""
    lay = layout_for(params.model)
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, lay.n_paper)) * state_scales(params)
    areas = np.tile(hyd.passive_areas(params), (n, 1))
    return np.hstack([X, areas])


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("seed", [0, 1])
def test_Q_is_symmetric_positive_definite_and_solves_the_equation(model: str, seed: int) -> None:
    p = PlantParams.default(model)
    n = layout_for(model).n_paper
    w = 10.0 ** np.random.default_rng(seed).uniform(-3, 3, n)
    Q = lyapunov_matrix(p, w)
    assert np.array_equal(Q, Q.T)
    assert np.min(np.linalg.eigvalsh(Q * np.outer(state_scales(p), state_scales(p)))) > 0
    A = linear_model(p).A
    S = state_scales(p)
    residual = A.T @ Q + Q @ A + np.diag(w / S**2)
    assert np.max(np.abs(residual * np.outer(S, S))) < 1e-8 * np.max(w)


def nonlinear_xdot(params: PlantParams, x: np.ndarray, areas: np.ndarray) -> np.ndarray:
    """Eq. (5) as it should read: X' = A X + B g(X) u (road at rest), from the corrected A with G = 0."""
    lay = layout_for(params.model)
    n = lay.n_paper
    X = x[:n]
    xdot = linear_model(params, (0.0, 0.0)).A @ X
    for i, (sv, idx) in enumerate(zip(params.savas, (lay.dp1, lay.dp2), strict=True)):
        a = hyd.alpha(sv, params.fluid)
        xdot[idx] -= a * float(hyd.orifice_flow(X[idx], areas[i], sv, params.fluid))
        if params.model.value == "iso" and i == 0:
            pass  # the orifice acts on dP1 only; the node velocity depends on dP1, not on its rate
    return xdot


@pytest.mark.parametrize("model", MODELS)
def test_chosen_areas_make_Vdot_most_negative(model: str) -> None:
    """Eq. (10): among the four bistate combinations the law's choice minimises V' = X^T Q X'."""
    p = PlantParams.default(model)
    ctrl = LyapunovBistate(p, Case.BOTH, weights=np.ones(layout_for(model).n_paper))
    lim = hyd.area_limits(p)
    n = layout_for(model).n_paper
    checked = 0
    for x in random_states(p, 300):
        chosen = ctrl.compute(0.0, x)
        vdot = {}
        for combo in itertools.product((0, 1), repeat=2):
            areas = np.array([lim[0, combo[0]], lim[1, combo[1]]])
            vdot[combo] = float(x[:n] @ ctrl.Q @ nonlinear_xdot(p, x, areas))
        best = min(vdot.values())
        got = vdot[tuple(int(chosen[i] == lim[i, 1]) for i in range(2))]
        assert got <= best + 1e-9 * max(1.0, abs(best))
        checked += 1
    assert checked == 300


@pytest.mark.parametrize("model", MODELS)
def test_switching_rule_is_eq_11_12(model: str) -> None:
    p = PlantParams.default(model)
    lay = layout_for(model)
    ctrl = LyapunovBistate(p, Case.BOTH, weights=np.arange(1, lay.n_paper + 1, dtype=float))
    lim = hyd.area_limits(p)
    for x in random_states(p, 200, seed=3):
        X = x[: lay.n_paper]
        for i, idx in enumerate((lay.dp1, lay.dp2)):
            s = (X @ ctrl.Q[:, idx]) * np.sign(X[idx])
            assert ctrl.compute(0.0, x)[i] == (lim[i, 1] if s >= 0 else lim[i, 0])
            assert ctrl.switching_functions(x)[i] == pytest.approx(s, rel=1e-12, abs=1e-300)
        assert ctrl.lyapunov_value(x) > 0


@pytest.mark.parametrize(("case", "controlled"), [("seat", (True, False)), ("suspension", (False, True))])
def test_uncontrolled_valve_is_held_passive(case: str, controlled: tuple[bool, bool]) -> None:
    p = PlantParams()
    ctrl = LyapunovBistate(p, case, weights=np.ones(8))
    passive = hyd.passive_areas(p)
    for x in random_states(p, 50):
        out = ctrl.compute(0.0, x)
        for i in range(2):
            if not controlled[i]:
                assert out[i] == passive[i]


def test_bad_weights_and_gain_files(tmp_path) -> None:
    p = PlantParams()
    with pytest.raises(ControlError, match="8 positive"):
        LyapunovBistate(p, weights=[1.0] * 7)
    with pytest.raises(ControlError):
        LyapunovBistate(p, weights=[1.0] * 7 + [-1.0])
    with pytest.raises(ConfigFileError, match="not found"):
        LyapunovGains.load(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("weights: 3\n")
    with pytest.raises(ConfigFileError, match="weights"):
        LyapunovGains.load(bad)


def test_gain_file_round_trip(tmp_path) -> None:
    g = LyapunovGains(
        weights={"lumped": tuple(np.linspace(0.5, 4, 8)), "iso": tuple(np.ones(11))}, provenance={"seed": 3}
    )
    path = tmp_path / "g.yaml"
    g.save(path)
    back = LyapunovGains.load(path)
    assert back.weights == g.weights and back.provenance == {"seed": 3}
    c = LyapunovBistate(PlantParams(), gains=back)
    assert c.weights == g.weights["lumped"]


def test_packaged_gains_load_for_both_models() -> None:
    for model in MODELS:
        c = LyapunovBistate(PlantParams.default(model))
        assert len(c.weights) == layout_for(model).n_paper
