"""Compiled (numba) stepping kernels: the one integration scheme of the plant.

Scheme, per internal step h (first order, stable for the stiff pressure states):

1. valve lag (exact first-order update, when on);
2. pressures by a backward-Euler step of Eq. (4) with the current relative velocity. The implicit
   equation ``P + c sgn(P) sqrt|P| = b`` has the closed-form root
   ``P = sgn(b) y^2, y = 2|b| / (c + sqrt(c^2 + 4|b|))``, so the non-Lipschitz orifice term at dP = 0
   and the high hydraulic stiffness cost no iteration and no stability limit;
3. velocities from the forces at the current positions and the new pressures (symplectic Euler);
4. positions from the new velocities.

TEST 2's seat node is massless (Eq. 15): its velocity is algebraic. Substituting it into the seat SAVA's
pressure equation keeps the same closed form, with the cushion's damping folded into the implicit term.

``P_CQ`` is the flow per unit area and per unit g(P): C_d sqrt(2 / rho) for the turbulent law, a
conductance per unit area for the laminar one.

Parameters travel as one float64 vector packed by :func:`sava_ros.plant.step.pack` with the indices below.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Indices into the packed parameter vector.
(
    P_MA,
    P_MS,
    P_MU,
    P_KA,
    P_CA,
    P_KS,
    P_KU,
    P_MH,
    P_KH,
    P_CH,
    P_MB,
    P_KB,
    P_CB,
    P_AP1,
    P_AP2,
    P_AL1,
    P_AL2,
    P_CQ1,
    P_CQ2,
    P_AMIN1,
    P_AMAX1,
    P_AMIN2,
    P_AMAX2,
    P_HALF1,
    P_HALF2,
    P_KES1,
    P_KES2,
    P_H,
    P_NSUB,
    P_LAG,
    P_LAMINAR,
) = range(31)
N_PARAMS = 31

# TEST 1 state indices (layout.LUMPED)
L_XA, L_XS, L_XU, L_VA, L_VS, L_VU, L_P1, L_P2, L_A1, L_A2 = range(10)
# TEST 2 state indices (layout.ISO)
I_XH, I_XB, I_XA, I_XS, I_XU, I_VH, I_VB, I_VS, I_VU, I_P1, I_P2, I_A1, I_A2 = range(13)


@njit(cache=True, inline="always")
def _pressure_root(b: float, c: float, laminar: float) -> float:
    """Root of P + c g(P) = b with g(P) = sgn(P) sqrt|P| (turbulent) or g(P) = P (laminar)."""
    if laminar > 0.5:
        return b / (1.0 + c)
    ab = abs(b)
    y = 2.0 * ab / (c + math.sqrt(c * c + 4.0 * ab)) if ab > 0.0 else 0.0
    return math.copysign(y * y, b)


@njit(cache=True, inline="always")
def _end_stop(stroke: float, half: float, k: float) -> float:
    """Extra force [N] resisting a stroke beyond +-half (0 when k = 0)."""
    if stroke > half:
        return k * (stroke - half)
    if stroke < -half:
        return k * (stroke + half)
    return 0.0


@njit(cache=True)
def iso_seat_velocity(x: np.ndarray, p: np.ndarray) -> float:
    """Velocity of the massless seat node, Eq. (15) corrected (c_h x'_h, k_a x_s)."""
    c_sum = p[P_CH] + p[P_CB] + p[P_CA]
    f = (
        p[P_KB] * x[I_XB]
        - (p[P_KH] + p[P_KB] + p[P_KA]) * x[I_XA]
        + p[P_KH] * x[I_XH]
        + p[P_CB] * x[I_VB]
        + p[P_CH] * x[I_VH]
        + p[P_KA] * x[I_XS]
        + p[P_CA] * x[I_VS]
        - _end_stop(x[I_XA] - x[I_XS], p[P_HALF1], p[P_KES1])
        - p[P_AP1] * x[I_P1]
    )
    return f / c_sum


@njit(cache=True)
def lumped_accelerations(x: np.ndarray, xd: float, p: np.ndarray, acc: np.ndarray) -> None:
    """Absolute accelerations (a_a, a_s, a_u) of TEST 1, Eqs. (1)-(3), into ``acc``."""
    s1 = x[L_XA] - x[L_XS]
    s2 = x[L_XS] - x[L_XU]
    f_seat = p[P_KA] * s1 + p[P_CA] * (x[L_VA] - x[L_VS]) + p[P_AP1] * x[L_P1] + _end_stop(s1, p[P_HALF1], p[P_KES1])
    f_susp = p[P_KS] * s2 + p[P_AP2] * x[L_P2] + _end_stop(s2, p[P_HALF2], p[P_KES2])
    f_tire = p[P_KU] * (x[L_XU] - xd)
    acc[0] = -f_seat / p[P_MA]
    acc[1] = (f_seat - f_susp) / p[P_MS]
    acc[2] = (f_susp - f_tire) / p[P_MU]


@njit(cache=True)
def iso_accelerations(x: np.ndarray, xd: float, p: np.ndarray, acc: np.ndarray) -> None:
    """Absolute accelerations (a_h, a_b, a_s, a_u) of TEST 2, Eqs. (13), (14), (2), (3), into ``acc``."""
    va = iso_seat_velocity(x, p)
    s1 = x[I_XA] - x[I_XS]
    s2 = x[I_XS] - x[I_XU]
    f_seat = p[P_KA] * s1 + p[P_CA] * (va - x[I_VS]) + p[P_AP1] * x[I_P1] + _end_stop(s1, p[P_HALF1], p[P_KES1])
    f_susp = p[P_KS] * s2 + p[P_AP2] * x[I_P2] + _end_stop(s2, p[P_HALF2], p[P_KES2])
    f_tire = p[P_KU] * (x[I_XU] - xd)
    acc[0] = (-p[P_KH] * (x[I_XH] - x[I_XA]) - p[P_CH] * (x[I_VH] - va)) / p[P_MH]
    acc[1] = (-p[P_KB] * (x[I_XB] - x[I_XA]) - p[P_CB] * (x[I_VB] - va)) / p[P_MB]
    acc[2] = (f_seat - f_susp) / p[P_MS]
    acc[3] = (f_susp - f_tire) / p[P_MU]


@njit(cache=True, inline="always")
def _valves(x: np.ndarray, i1: int, cmd1: float, cmd2: float, p: np.ndarray) -> None:
    lag = p[P_LAG]  # 1 - exp(-h / tau), or 1 for an ideal valve
    x[i1] += lag * (cmd1 - x[i1])
    x[i1 + 1] += lag * (cmd2 - x[i1 + 1])


@njit(cache=True)
def advance_lumped(x: np.ndarray, cmd1: float, cmd2: float, xd0: float, vd0: float, p: np.ndarray) -> None:
    """Advance TEST 1 in place by one control period (``P_NSUB`` steps of ``P_H``).

    The road within the period is ``xd0 + vd0 * tau`` (the sample at the period start, first-order hold).
    """
    h = p[P_H]
    n = int(p[P_NSUB])
    acc = np.empty(3)
    for j in range(n):
        xd = xd0 + vd0 * (j * h)
        _valves(x, L_A1, cmd1, cmd2, p)
        c1 = h * p[P_AL1] * p[P_CQ1] * x[L_A1]
        c2 = h * p[P_AL2] * p[P_CQ2] * x[L_A2]
        x[L_P1] = _pressure_root(x[L_P1] + h * p[P_AL1] * p[P_AP1] * (x[L_VA] - x[L_VS]), c1, p[P_LAMINAR])
        x[L_P2] = _pressure_root(x[L_P2] + h * p[P_AL2] * p[P_AP2] * (x[L_VS] - x[L_VU]), c2, p[P_LAMINAR])
        lumped_accelerations(x, xd, p, acc)
        x[L_VA] += h * acc[0]
        x[L_VS] += h * acc[1]
        x[L_VU] += h * acc[2]
        x[L_XA] += h * x[L_VA]
        x[L_XS] += h * x[L_VS]
        x[L_XU] += h * x[L_VU]


@njit(cache=True)
def advance_iso(x: np.ndarray, cmd1: float, cmd2: float, xd0: float, vd0: float, p: np.ndarray) -> None:
    """Advance TEST 2 in place by one control period (see :func:`advance_lumped`)."""
    h = p[P_H]
    n = int(p[P_NSUB])
    acc = np.empty(4)
    c_sum = p[P_CH] + p[P_CB] + p[P_CA]
    for j in range(n):
        xd = xd0 + vd0 * (j * h)
        _valves(x, I_A1, cmd1, cmd2, p)
        # Seat SAVA with the node velocity substituted: v_a = (f_rest - A_p1 P1) / c_sum.
        p1_old = x[I_P1]
        x[I_P1] = 0.0
        va_rest = iso_seat_velocity(x, p)  # node velocity with P1 = 0
        d = 1.0 + h * p[P_AL1] * p[P_AP1] * p[P_AP1] / c_sum
        b1 = (p1_old + h * p[P_AL1] * p[P_AP1] * (va_rest - x[I_VS])) / d
        c1 = h * p[P_AL1] * p[P_CQ1] * x[I_A1] / d
        x[I_P1] = _pressure_root(b1, c1, p[P_LAMINAR])
        c2 = h * p[P_AL2] * p[P_CQ2] * x[I_A2]
        x[I_P2] = _pressure_root(x[I_P2] + h * p[P_AL2] * p[P_AP2] * (x[I_VS] - x[I_VU]), c2, p[P_LAMINAR])
        va = iso_seat_velocity(x, p)
        iso_accelerations(x, xd, p, acc)
        x[I_VH] += h * acc[0]
        x[I_VB] += h * acc[1]
        x[I_VS] += h * acc[2]
        x[I_VU] += h * acc[3]
        x[I_XH] += h * x[I_VH]
        x[I_XB] += h * x[I_VB]
        x[I_XA] += h * va
        x[I_XS] += h * x[I_VS]
        x[I_XU] += h * x[I_VU]


@njit(cache=True)
def body_kinematics(
    x: np.ndarray, xd: float, p: np.ndarray, iso: bool, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray
) -> None:
    """Position, velocity and absolute acceleration of every body in layout order into the arrays
    (TEST 1: seat, sprung, unsprung; TEST 2: human_upper, human_lower, seat, sprung, unsprung).

    TEST 2's seat node is massless: its acceleration is NaN. (Differentiating Eq. 15 would need the
    pressure rate, which evaluated on the stiff numerical state is dominated by integration error.)
    """
    a = np.empty(4)
    if iso:
        iso_accelerations(x, xd, p, a)
        pos[0], pos[1], pos[2], pos[3], pos[4] = x[I_XH], x[I_XB], x[I_XA], x[I_XS], x[I_XU]
        vel[0], vel[1], vel[2], vel[3], vel[4] = x[I_VH], x[I_VB], iso_seat_velocity(x, p), x[I_VS], x[I_VU]
        acc[0], acc[1], acc[3], acc[4] = a[0], a[1], a[2], a[3]
        acc[2] = np.nan
    else:
        lumped_accelerations(x, xd, p, a)
        pos[0], pos[1], pos[2] = x[L_XA], x[L_XS], x[L_XU]
        vel[0], vel[1], vel[2] = x[L_VA], x[L_VS], x[L_VU]
        acc[0], acc[1], acc[2] = a[0], a[1], a[2]
