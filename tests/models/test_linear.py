from __future__ import annotations

import numpy as np
import pytest

from sava_ros.models import sava as hyd
from sava_ros.models.linear import linear_model
from sava_ros.models.params import PlantParams


def paper_A_corrected(p: PlantParams) -> np.ndarray:
    """Eq. (5)'s A written out by hand from Eqs. (1)-(4), with the printed typos corrected."""
    v, s = p.vehicle, p.seat
    ka, ca, ma, ks, ms, ku, mu = s.k_a, s.c_a, s.m_a, v.k_s, v.m_s, v.k_u, v.m_u
    A1, A2 = p.sava_seat.A_p, p.sava_suspension.A_p
    a1, a2 = hyd.alpha(p.sava_seat, p.fluid), hyd.alpha(p.sava_suspension, p.fluid)
    return np.array(
        [
            [0, 0, 0, 1, 0, 0, 0, 0],
            [0, 0, 0, 0, 1, 0, 0, 0],
            [0, 0, 0, 0, 0, 1, 0, 0],
            [-ka / ma, ka / ma, 0, -ca / ma, ca / ma, 0, -A1 / ma, 0],
            [ka / ms, -(ka + ks) / ms, ks / ms, ca / ms, -ca / ms, 0, A1 / ms, -A2 / ms],
            [0, ks / mu, -(ks + ku) / mu, 0, 0, 0, 0, A2 / mu],
            [0, 0, 0, a1 * A1, -a1 * A1, 0, 0, 0],
            [0, 0, 0, 0, a2 * A2, -a2 * A2, 0, 0],
        ]
    )


def test_lumped_A_is_the_corrected_paper_matrix() -> None:
    p = PlantParams()
    lm = linear_model(p, (0.0, 0.0))
    np.testing.assert_allclose(lm.A, paper_A_corrected(p), rtol=1e-14, atol=0)
    assert lm.E[5] == pytest.approx(p.vehicle.k_u / p.vehicle.m_u)
    assert np.count_nonzero(lm.E) == 1


@pytest.mark.parametrize("model", ["lumped", "iso"])
def test_A_without_orifice_has_two_zero_eigenvalues(model: str) -> None:
    """dP_i - alpha_i A_pi * stroke_i is conserved by A (the paper says one zero eigenvalue: it is two)."""
    lm = linear_model(PlantParams.default(model), (0.0, 0.0))
    ev = np.linalg.eigvals(lm.A)
    scale = np.max(np.abs(ev))
    assert np.sum(np.abs(ev) < 1e-9 * scale) == 2


@pytest.mark.parametrize("model", ["lumped", "iso"])
def test_passive_linearisation_is_hurwitz(model: str) -> None:
    lm = linear_model(PlantParams.default(model))
    assert np.max(np.linalg.eigvals(lm.A).real) < -0.5


def test_iso_seat_node_is_eq15_corrected() -> None:
    """Eq. (15) with c_h x'_h (printed k_h) and k_a x_s (printed k_a x'_s)."""
    p = PlantParams.default("iso")
    lm = linear_model(p, (0.0, 0.0))
    h, s = p.human, p.seat
    c_sum = h.c_h + h.c_b + s.c_a
    row = lm.A[lm.layout.index("x_a")] * c_sum
    ix = lm.layout.index
    expect = {
        "x_b": h.k_b,
        "x_a": -(h.k_h + h.k_b + s.k_a),
        "x_h": h.k_h,
        "v_b": h.c_b,
        "v_h": h.c_h,
        "x_s": s.k_a,
        "v_s": s.c_a,
        "dP1": -p.sava_seat.A_p,
    }
    for name, value in expect.items():
        assert row[ix(name)] == pytest.approx(value, rel=1e-12), name
    others = [k for k in range(lm.A.shape[0]) if lm.layout.names[k] not in expect]
    assert np.all(row[others] == 0.0)


def test_static_gain_tire_force() -> None:
    """A slow road displacement moves everything rigidly: zero dynamic tyre force, unit seat motion."""
    for model in ("lumped", "iso"):
        lm = linear_model(PlantParams.default(model))
        H = lm.frequency_response("F_tire", np.array([1e-4]), input="displacement")
        assert abs(H[0]) < 1e-3 * PlantParams().vehicle.k_u * 1e-2
        X = np.linalg.solve(-lm.A, lm.E)  # static response to unit x_d
        np.testing.assert_allclose(X[[lm.layout.index(n) for n in ("x_a", "x_s", "x_u")]], 1.0, rtol=1e-9)
