"""Hydraulic SAVA (Eq. 4) quantities that are not part of the step: stiffness, flow, passive opening.

Eq. (4), for actuator i (1 = seat, 2 = suspension), with the subscripts the paper misprints corrected::

    dP_i' = alpha_i (A_pi V_rel,i - C_di A_vi sgn(dP_i) sqrt(2 |dP_i| / rho)),
    alpha_i = beta (V_i1 + V_i2) / (V_i1 V_i2)

With the pressure in quasi-static balance (the hydraulic stiffness is high) the SAVA is a quadratic
damper ``F = k_q V|V|`` with ``k_q = rho A_p^3 / (2 C_d^2 A_v^2)``. Its equivalent linear damping for a
sinusoidal relative velocity of amplitude ``V0`` (equal dissipated energy per cycle) is
``c_eq = (8 / (3 pi)) k_q V0``. The passive opening is the area that makes ``c_eq`` equal to the target
fraction of critical damping of the body the SAVA supports.
"""

from __future__ import annotations

import math

import numpy as np

from sava_ros.errors import ParameterError
from sava_ros.models.params import FluidParams, PlantParams, SavaParams

#: Energy-equivalent linearisation factor of a quadratic damper under a sine, 8 / (3 pi).
QUADRATIC_EQUIVALENT = 8.0 / (3.0 * math.pi)


def alpha(sava: SavaParams, fluid: FluidParams) -> float:
    """alpha = beta (V1 + V2) / (V1 V2) [Pa/m^3] of Eq. (4)."""
    return fluid.beta * (sava.V1 + sava.V2) / (sava.V1 * sava.V2)


def hydraulic_stiffness(sava: SavaParams, fluid: FluidParams) -> float:
    """Stiffness of the trapped oil with the valve shut, alpha A_p^2 [N/m]."""
    return alpha(sava, fluid) * sava.A_p**2


def orifice_flow(dP: np.ndarray | float, area: np.ndarray | float, sava: SavaParams, fluid: FluidParams) -> np.ndarray:
    """Turbulent orifice flow C_d A_v sgn(dP) sqrt(2|dP|/rho) [m^3/s]."""
    dP = np.asarray(dP, dtype=float)
    return sava.C_d * np.asarray(area) * np.sign(dP) * np.sqrt(2.0 * np.abs(dP) / fluid.rho)


def quadratic_coefficient(sava: SavaParams, fluid: FluidParams, area: float) -> float:
    """k_q of the quasi-static SAVA force F = k_q V|V| [N s^2/m^2]."""
    return fluid.rho * sava.A_p**3 / (2.0 * sava.C_d**2 * area**2)


def equivalent_damping(sava: SavaParams, fluid: FluidParams, area: float, velocity_amplitude: float) -> float:
    """Equivalent linear damping [N s/m] of the SAVA held at ``area`` for a sine of that amplitude."""
    return QUADRATIC_EQUIVALENT * quadratic_coefficient(sava, fluid, area) * velocity_amplitude


def equivalent_conductance(sava: SavaParams, fluid: FluidParams, area: float, velocity_amplitude: float) -> float:
    """Linear orifice conductance G [m^3/(s Pa)] with the same equivalent damping: c = A_p^2 / G."""
    return sava.A_p**2 / equivalent_damping(sava, fluid, area, velocity_amplitude)


def area_for_damping(sava: SavaParams, fluid: FluidParams, damping: float, velocity_amplitude: float) -> float:
    """Valve area [m^2] whose equivalent damping is ``damping`` [N s/m] (inverse of equivalent_damping)."""
    return math.sqrt(
        QUADRATIC_EQUIVALENT * fluid.rho * sava.A_p**3 * velocity_amplitude / (2.0 * sava.C_d**2 * damping)
    )


def supported_body(params: PlantParams) -> tuple[tuple[float, float], tuple[float, float]]:
    """(mass, stiffness) whose critical damping each SAVA's passive opening refers to (paper §5.1).

    Seat: the occupant m_a on the cushion k_a; suspension: the sprung mass m_s on k_s. Both models use
    the lumped occupant here, so the seat SAVA is the same device in TEST 1 and TEST 2.
    """
    return ((params.seat.m_a, params.seat.k_a), (params.vehicle.m_s, params.vehicle.k_s))


def passive_areas(params: PlantParams) -> tuple[float, float]:
    """The fixed ('passive') opening of each valve [m^2], computed from the target damping ratio.

    Raises ParameterError when the opening falls outside [A_vmin, A_vmax]: the valve could not hold it.
    """
    areas = []
    V0 = params.integration.linearisation_velocity
    for name, sava, (m, k) in zip(("sava_seat", "sava_suspension"), params.savas, supported_body(params), strict=True):
        c_target = sava.target_damping_ratio * 2.0 * math.sqrt(k * m)
        area = area_for_damping(sava, params.fluid, c_target, V0)
        if not sava.A_vmin <= area <= sava.A_vmax:
            raise ParameterError(
                f"{name}.target_damping_ratio",
                f"passive opening {area:.3e} m^2 lies outside [A_vmin, A_vmax] = "
                f"[{sava.A_vmin:.3e}, {sava.A_vmax:.3e}] m^2; change the target damping, the "
                "linearisation velocity or the valve limits",
            )
        areas.append(area)
    return (areas[0], areas[1])


def area_limits(params: PlantParams) -> np.ndarray:
    """[[A_vmin1, A_vmax1], [A_vmin2, A_vmax2]] [m^2]."""
    return np.array([[s.A_vmin, s.A_vmax] for s in params.savas])
