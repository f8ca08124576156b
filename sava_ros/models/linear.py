"""Linear state-space form of both models (the paper's Eq. 5 with its typos corrected).

``X' = A X + E x_d`` with the orifice flow replaced by a linear conductance ``Q_i = G_i dP_i``.
With ``G = 0`` this is the paper's A (Eq. 5) as it should read: row 4 has ``-k_a/m_a, +k_a/m_a,
-c_a/m_a, +c_a/m_a, -A_p1/m_a``; row 5 has ``c_a/m_s`` (printed ``c_s``), ``-(k_a+k_s)/m_s`` and
``-A_p2/m_s``; B has eight rows. With ``G`` from the equivalent linearisation at the passive opening it is
the model the Lyapunov controller is designed on, and with the laminar orifice law it is exactly the
model the plant integrates (the oracle of the frequency-response test).

TEST 2 eliminates the massless seat node with Eq. (15) corrected: ``v_a = w X``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sava_ros.models import sava as hyd
from sava_ros.models.layout import ModelKind, StateLayout, layout_for
from sava_ros.models.params import PlantParams


@dataclass(frozen=True)
class LinearModel:
    """``X' = A X + E x_d``; ``outputs[name] = (C, D)`` give ``y = C X + D x_d`` for named signals."""

    layout: StateLayout
    A: np.ndarray  # (n, n), n = layout.n_paper
    E: np.ndarray  # (n,)
    outputs: dict[str, tuple[np.ndarray, float]]

    def frequency_response(self, name: str, f: np.ndarray, *, input: str = "velocity") -> np.ndarray:
        """Complex response of output ``name`` to road displacement or road velocity at ``f`` [Hz]."""
        C, D = self.outputs[name]
        n = self.A.shape[0]
        H = np.empty(len(f), dtype=complex)
        for k, fk in enumerate(np.asarray(f, dtype=float)):
            s = 2j * np.pi * fk
            H[k] = C @ np.linalg.solve(s * np.eye(n) - self.A, self.E) + D
            if input == "velocity":
                H[k] /= s
        return H


def passive_conductances(params: PlantParams) -> tuple[float, float]:
    """Equivalent linear conductances G_i [m^3/(s Pa)] of the valves at their passive opening."""
    V0 = params.integration.linearisation_velocity
    areas = hyd.passive_areas(params)
    g = [hyd.equivalent_conductance(sv, params.fluid, a, V0) for sv, a in zip(params.savas, areas, strict=True)]
    return (g[0], g[1])


def linear_model(params: PlantParams, conductances: tuple[float, float] | None = None) -> LinearModel:
    """The linear model; ``conductances`` default to the passive equivalent ones, (0, 0) gives Eq. (5)."""
    G1, G2 = passive_conductances(params) if conductances is None else conductances
    lay = layout_for(params.model)
    n = lay.n_paper
    i = {name: lay.index(name) for name in lay.names[:n]}
    v, s = params.vehicle, params.seat
    sv1, sv2 = params.savas
    A1, A2 = sv1.A_p, sv2.A_p
    al1, al2 = hyd.alpha(sv1, params.fluid), hyd.alpha(sv2, params.fluid)

    def row(**coef: float) -> np.ndarray:
        r = np.zeros(n)
        for name, c in coef.items():
            r[i[name]] += c
        return r

    A = np.zeros((n, n))
    E = np.zeros(n)
    if params.model is ModelKind.LUMPED:
        va = row(v_a=1.0)
    else:
        h = params.human
        c_sum = h.c_h + h.c_b + s.c_a
        va = (
            row(x_b=h.k_b, x_a=-(h.k_h + h.k_b + s.k_a), x_h=h.k_h, v_b=h.c_b, v_h=h.c_h, x_s=s.k_a, v_s=s.c_a, dP1=-A1)
            / c_sum
        )
    f_seat = row(x_a=s.k_a, x_s=-s.k_a, v_s=-s.c_a, dP1=A1) + s.c_a * va  # force of the seat on m_s
    f_susp = row(x_s=v.k_s, x_u=-v.k_s, dP2=A2)
    acc_s = (f_seat - f_susp) / v.m_s
    acc_u = (f_susp - row(x_u=v.k_u)) / v.m_u
    if params.model is ModelKind.LUMPED:
        acc_a = -f_seat / s.m_a
        A[i["x_a"], i["v_a"]] = 1.0
        A[i["v_a"]] = acc_a
        seat_out = {"a_a": (acc_a, 0.0)}
    else:
        h = params.human
        acc_h = (row(x_h=-h.k_h, x_a=h.k_h, v_h=-h.c_h) + h.c_h * va) / h.m_h
        acc_b = (row(x_b=-h.k_b, x_a=h.k_b, v_b=-h.c_b) + h.c_b * va) / h.m_b
        A[i["x_h"], i["v_h"]] = 1.0
        A[i["x_b"], i["v_b"]] = 1.0
        A[i["x_a"]] = va
        A[i["v_h"]] = acc_h
        A[i["v_b"]] = acc_b
        seat_out = {"a_h": (acc_h, 0.0), "a_b": (acc_b, 0.0), "v_a": (va, 0.0)}
    A[i["x_s"], i["v_s"]] = 1.0
    A[i["x_u"], i["v_u"]] = 1.0
    A[i["v_s"]] = acc_s
    A[i["v_u"]] = acc_u
    E[i["v_u"]] = v.k_u / v.m_u
    A[i["dP1"]] = al1 * (A1 * (va - row(v_s=1.0)) - row(dP1=G1))
    A[i["dP2"]] = al2 * (A2 * row(v_s=1.0, v_u=-1.0) - row(dP2=G2))
    outputs = {
        **seat_out,
        "a_s": (acc_s, 0.0),
        "a_u": (acc_u, v.k_u / v.m_u),
        "stroke1": (row(x_a=1.0, x_s=-1.0), 0.0),
        "stroke2": (row(x_s=1.0, x_u=-1.0), 0.0),
        "F_tire": (row(x_u=-v.k_u), v.k_u),
    }
    return LinearModel(layout=lay, A=A, E=E, outputs=outputs)
