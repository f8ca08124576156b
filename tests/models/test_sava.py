from __future__ import annotations

import math

import numpy as np
import pytest

from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams

REL = 1e-12  # algebraic identities: only rounding


def test_passive_opening_gives_target_damping() -> None:
    p = PlantParams()
    V0 = p.integration.linearisation_velocity
    for sv, area, (m, k) in zip(p.savas, hyd.passive_areas(p), hyd.supported_body(p), strict=True):
        c = hyd.equivalent_damping(sv, p.fluid, area, V0)
        assert c / (2 * math.sqrt(k * m)) == pytest.approx(0.22, rel=REL)
        assert sv.A_vmin < area < sv.A_vmax


def test_quadratic_equivalence_is_energy_per_cycle() -> None:
    """c_eq dissipates what k_q V|V| dissipates over one cycle of V0 sin(wt)."""
    p = PlantParams()
    sv = p.sava_seat
    area, V0 = 6e-6, 0.13
    th = np.linspace(0, 2 * np.pi, 200_001)
    v = V0 * np.sin(th)
    kq = hyd.quadratic_coefficient(sv, p.fluid, area)
    e_quad = np.trapezoid(kq * np.abs(v) ** 3, th)
    e_lin = np.trapezoid(hyd.equivalent_damping(sv, p.fluid, area, V0) * v**2, th)
    assert e_lin == pytest.approx(e_quad, rel=1e-9)


def test_orifice_flow_balances_quasi_static_pressure() -> None:
    p = PlantParams()
    sv = p.sava_suspension
    V, area = 0.2, 1e-5
    dP = hyd.quadratic_coefficient(sv, p.fluid, area) * V * abs(V) / sv.A_p
    assert float(hyd.orifice_flow(dP, area, sv, p.fluid)) == pytest.approx(sv.A_p * V, rel=REL)
    assert float(hyd.orifice_flow(-dP, area, sv, p.fluid)) == pytest.approx(-sv.A_p * V, rel=REL)


def test_hydraulic_stiffness() -> None:
    p = PlantParams()
    sv = p.sava_seat
    assert hyd.alpha(sv, p.fluid) == pytest.approx(p.fluid.beta * (sv.V1 + sv.V2) / (sv.V1 * sv.V2))
    assert hyd.hydraulic_stiffness(sv, p.fluid) == pytest.approx(hyd.alpha(sv, p.fluid) * sv.A_p**2)
