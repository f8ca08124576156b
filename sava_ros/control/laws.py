"""Compiled control laws: memoryless state feedback, valve areas out.

Every controller class in this package evaluates one of these functions, and the offline simulator runs
the same function inside its compiled loop, so the two paths give bit-identical commands. A law reads
``x`` (the plant state, see :mod:`sava_ros.models.layout`), ``vel`` = absolute velocities of
(seat, sprung, unsprung) and a packed gain vector ``g``; it writes the two areas into ``out``.

Gain vector layout shared by all laws (``G_*`` indices):
``[law, ctrl1, ctrl2, fixed1, fixed2, amin1, amax1, amin2, amax2, law-specific ...]`` where ``ctrl_i``
says whether valve i is controlled (else held at ``fixed_i``, the passive opening), which is how the
paper's cases 2 and 3 control one SAVA and hold the other.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

LAW_FIXED, LAW_LYAPUNOV, LAW_SKYHOOK, LAW_GROUNDHOOK, LAW_SKYHOOK_CONTINUOUS = range(5)

G_LAW, G_CTRL1, G_CTRL2, G_FIX1, G_FIX2, G_AMIN1, G_AMAX1, G_AMIN2, G_AMAX2 = range(9)
G_EXTRA = 9
# Lyapunov: G_EXTRA + [n, q7 (n values), q8 (n values), i_dP1, i_dP2]
# Skyhook continuous: G_EXTRA + [c_sky1, c_sky2, kq_per_area1, kq_per_area2]
#   (kq_per_area_i = rho A_p^3 / (2 C_d^2): the SAVA force is kq_per_area / A_v^2 * V|V|)


@njit(cache=True, inline="always")
def _bistate(select_max: bool, amin: float, amax: float) -> float:
    return amax if select_max else amin


@njit(cache=True)
def lyapunov_switch(x: np.ndarray, g: np.ndarray, valve: int) -> float:
    """Switching function X^T q_hat_i sgn(dP_i) of Eqs. (11)-(12) for valve 0 (seat) or 1 (suspension)."""
    n = int(g[G_EXTRA])
    base = G_EXTRA + 1 + valve * n
    s = 0.0
    for k in range(n):
        s += x[k] * g[base + k]
    dp = x[int(g[G_EXTRA + 1 + 2 * n + valve])]
    sgn = 1.0 if dp > 0.0 else (-1.0 if dp < 0.0 else 0.0)
    return s * sgn


@njit(cache=True)
def _skyhook_area(v_body: float, v_rel: float, c_sky: float, kq: float, amin: float, amax: float) -> float:
    """Clipped continuous skyhook: the area whose quadratic force equals c_sky v_body when dissipative."""
    if v_body * v_rel <= 0.0 or v_rel == 0.0:
        return amax
    force = c_sky * abs(v_body)
    # kq / A^2 * v_rel^2 = force  ->  A = v_rel sqrt(kq / force)
    area = abs(v_rel) * math.sqrt(kq / force) if force > 0.0 else amax
    return min(max(area, amin), amax)


@njit(cache=True)
def evaluate_law(x: np.ndarray, vel: np.ndarray, g: np.ndarray, out: np.ndarray) -> None:
    """Valve areas [m^2] for state ``x`` into ``out`` (length 2), always within [A_vmin, A_vmax]."""
    law = int(g[G_LAW])
    v_rel = (vel[0] - vel[1], vel[1] - vel[2])
    for i in range(2):
        amin = g[G_AMIN1 + 2 * i]
        amax = g[G_AMAX1 + 2 * i]
        if g[G_CTRL1 + i] < 0.5 or law == LAW_FIXED:
            a = g[G_FIX1 + i]
        elif law == LAW_LYAPUNOV:
            a = _bistate(lyapunov_switch(x, g, i) >= 0.0, amin, amax)
        elif law == LAW_SKYHOOK:
            # body above the SAVA moving with the stroke rate: damp hard (small opening)
            a = _bistate(not vel[i] * v_rel[i] > 0.0, amin, amax)
        elif law == LAW_GROUNDHOOK:
            a = _bistate(not -vel[i + 1] * v_rel[i] > 0.0, amin, amax)
        else:  # LAW_SKYHOOK_CONTINUOUS
            a = _skyhook_area(vel[i], v_rel[i], g[G_EXTRA + i], g[G_EXTRA + 2 + i], amin, amax)
        out[i] = min(max(a, amin), amax)
