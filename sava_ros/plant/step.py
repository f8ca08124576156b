"""The one stepping function of the plant, shared by the offline simulator and the plant node.

``advance(x, valve_areas, road, params)`` moves the state one control period with the valve areas held
(zero-order hold, as a digital controller would) and the road sample of the period start. The scheme is
described in :mod:`sava_ros.plant.kernels`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numba import njit

from sava_ros.errors import CommandRejectedError, SimulationError
from sava_ros.models import sava as hyd
from sava_ros.models.layout import ModelKind, StateLayout, layout_for
from sava_ros.models.params import OrificeLaw, PlantParams
from sava_ros.plant import kernels as K

#: Largest omega*h of the shut-valve hydraulic mode for which the explicit velocity update is accurate
#: (stable below 2; 0.5 keeps the phase error of that mode under 1 %).
MAX_OMEGA_H = 0.5


@lru_cache(maxsize=64)
def pack(params: PlantParams) -> np.ndarray:
    """Packed parameter vector of the kernels (read-only; cached per parameter set)."""
    v, s, h_ = params.vehicle, params.seat, params.human
    sv1, sv2 = params.savas
    fl, it = params.fluid, params.integration
    p = np.zeros(K.N_PARAMS)
    p[K.P_MA], p[K.P_MS], p[K.P_MU] = s.m_a, v.m_s, v.m_u
    p[K.P_KA], p[K.P_CA], p[K.P_KS], p[K.P_KU] = s.k_a, s.c_a, v.k_s, v.k_u
    p[K.P_MH], p[K.P_KH], p[K.P_CH] = h_.m_h, h_.k_h, h_.c_h
    p[K.P_MB], p[K.P_KB], p[K.P_CB] = h_.m_b, h_.k_b, h_.c_b
    p[K.P_AP1], p[K.P_AP2] = sv1.A_p, sv2.A_p
    p[K.P_AL1], p[K.P_AL2] = hyd.alpha(sv1, fl), hyd.alpha(sv2, fl)
    if it.orifice_law is OrificeLaw.LAMINAR:
        # Conductance per unit area equal to the equivalent linearisation at the passive opening.
        for idx, sv, area in zip((K.P_CQ1, K.P_CQ2), (sv1, sv2), hyd.passive_areas(params), strict=True):
            p[idx] = hyd.equivalent_conductance(sv, fl, area, it.linearisation_velocity) / area
        p[K.P_LAMINAR] = 1.0
    else:
        p[K.P_CQ1] = sv1.C_d * math.sqrt(2.0 / fl.rho)
        p[K.P_CQ2] = sv2.C_d * math.sqrt(2.0 / fl.rho)
    p[K.P_AMIN1], p[K.P_AMAX1] = sv1.A_vmin, sv1.A_vmax
    p[K.P_AMIN2], p[K.P_AMAX2] = sv2.A_vmin, sv2.A_vmax
    p[K.P_HALF1], p[K.P_HALF2] = sv1.stroke / 2.0, sv2.stroke / 2.0
    p[K.P_KES1], p[K.P_KES2] = sv1.end_stop_stiffness, sv2.end_stop_stiffness
    p[K.P_H] = it.h
    p[K.P_NSUB] = it.substeps
    p[K.P_LAG] = 1.0 if it.valve_lag_s == 0.0 else 1.0 - math.exp(-it.h / it.valve_lag_s)
    _check_step(params)
    p.setflags(write=False)
    return p


def _check_step(params: PlantParams) -> None:
    """Refuse an internal step too coarse for the stiffest (shut-valve) hydraulic mode."""
    masses = [(params.seat.m_a, params.vehicle.m_s), (params.vehicle.m_s, params.vehicle.m_u)]
    for sv, (m1, m2), name in zip(params.savas, masses, ("seat", "suspension"), strict=True):
        omega = math.sqrt(hyd.hydraulic_stiffness(sv, params.fluid) * (1.0 / m1 + 1.0 / m2))
        if omega * params.integration.h > MAX_OMEGA_H:
            need = math.ceil(omega * params.integration.dt / MAX_OMEGA_H)
            raise SimulationError(
                f"internal step {params.integration.h:.2e} s is too coarse for the {name} SAVA's "
                f"hydraulic mode ({omega / (2 * math.pi):.0f} Hz); use integration.substeps >= {need}"
            )


def _advance_kernel(kind: ModelKind):
    return K.advance_iso if kind is ModelKind.ISO else K.advance_lumped


def initial_state(params: PlantParams) -> np.ndarray:
    """At rest at the static equilibrium (gravity-free coordinates), valves at their passive opening."""
    layout = layout_for(params.model)
    x = np.zeros(layout.size)
    x[layout.av1], x[layout.av2] = hyd.passive_areas(params)
    return x


def validate_command(valve_areas: Sequence[float] | np.ndarray, params: PlantParams) -> np.ndarray:
    """Clamp a valve command to [A_vmin, A_vmax]; reject non-finite or wrong-length commands."""
    a = np.asarray(valve_areas, dtype=float)
    if a.shape != (2,):
        raise CommandRejectedError(
            f"valve command must have 2 areas (seat, suspension), got shape {a.shape}", reason="wrong length"
        )
    if not np.all(np.isfinite(a)):
        raise CommandRejectedError(f"valve command has a non-finite area: {a.tolist()}", reason="non-finite")
    lim = hyd.area_limits(params)
    return np.clip(a, lim[:, 0], lim[:, 1])


def advance(
    x: np.ndarray, valve_areas: Sequence[float] | np.ndarray, road: tuple[float, float], params: PlantParams
) -> np.ndarray:
    """State after one control period (a new array); ``road`` = (x_d, x'_d) at the period start."""
    a = validate_command(valve_areas, params)
    out = np.array(x, dtype=float, copy=True)
    _advance_kernel(params.model)(out, a[0], a[1], float(road[0]), float(road[1]), pack(params))
    if not np.all(np.isfinite(out)):
        raise SimulationError("the state became non-finite; check the parameters and the road input")
    return out


@njit(cache=True)
def body_velocities(x: np.ndarray, p: np.ndarray, iso: bool, vel: np.ndarray) -> None:
    """Absolute velocities (seat, sprung, unsprung) into ``vel``; the ISO seat node's from Eq. (15)."""
    if iso:
        vel[0] = K.iso_seat_velocity(x, p)
        vel[1] = x[K.I_VS]
        vel[2] = x[K.I_VU]
    else:
        vel[0] = x[K.L_VA]
        vel[1] = x[K.L_VS]
        vel[2] = x[K.L_VU]


class Plant:
    """Stateful wrapper of :func:`advance` (the role the plant node plays): holds x and the time."""

    def __init__(self, params: PlantParams, x0: np.ndarray | None = None) -> None:
        self.params = params
        self.layout: StateLayout = layout_for(params.model)
        self.x = initial_state(params) if x0 is None else np.array(x0, dtype=float)
        self.step_index = 0

    @property
    def t(self) -> float:
        return self.step_index * self.params.integration.dt

    def advance(self, valve_areas: Sequence[float] | np.ndarray, road: tuple[float, float]) -> np.ndarray:
        self.x = advance(self.x, valve_areas, road, self.params)
        self.step_index += 1
        return self.x


def body_kinematics(params: PlantParams, x: np.ndarray, xd: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions, velocities, absolute accelerations) of the bodies in layout order (see
    ``StateLayout.bodies``); ``xd`` is the road displacement at the same instant."""
    n = len(layout_for(params.model).bodies)
    pos, vel, acc = np.empty(n), np.empty(n), np.empty(n)
    K.body_kinematics(np.asarray(x, dtype=float), float(xd), pack(params), params.model is ModelKind.ISO, pos, vel, acc)
    return pos, vel, acc
