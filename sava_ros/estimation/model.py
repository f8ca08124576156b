"""The estimator's model: the passive equivalent linearisation with the road as an augmented state.

State ``z = [X, x_d]`` (n_paper + 1): the paper's X (layout order) and the road displacement. Continuous
time (``sava_ros/models/linear.py`` gives ``X' = A(G) X + E x_d``)::

    X'   = A(G) X + E x_d + w_X          (w_X: model error of the linearised orifice, on the dP rows)
    x_d' = -x_d / tau_road + w_d          (w_d: road velocity, white; a *leaky* random walk)

The road leak is what keeps the absolute positions bounded. Every rig sensor is relative (strokes, rates,
dP) or sees the road only through the tyre force (the unsprung accelerometer sees x_u - x_d), so a common
translation of all bodies *and* the road changes no measurement: with a pure random-walk road
(tau_road = inf) that direction is unobservable and an accelerometer bias integrates into it without
bound. With the leak the model says the road returns to its mean over tau_road, which pins that mode; the
price is that the absolute positions are estimated high-passed (slow road drift below 1/(2 pi tau_road)
is missed), which is also what a high-pass road model would give but with one state instead of two.

The conductances G_i follow the valve areas (``conductances_for``): the orifice's equivalent linear
conductance at area A_v is ``G = A_p^2 / c_eq(A_v)`` (``sava_ros/models/sava.py``), so switching between
A_vmin and A_vmax changes G by (A_vmax / A_vmin)^2 = 9.

Measurement rows (``y = H z``) are built for every channel of :data:`sava_ros.contract.CHANNELS` that
carries state information; the valve-area channels are inputs, not measurements.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from sava_ros.contract import ACCEL_BODIES, CHANNELS
from sava_ros.errors import ParameterError
from sava_ros.models import sava as hyd
from sava_ros.models.layout import ModelKind, StateLayout, layout_for
from sava_ros.models.linear import LinearModel, linear_model
from sava_ros.models.params import PlantParams

#: The channels the filter uses as measurements (CHANNELS order); the area channels are inputs.
MEASURED: tuple[str, ...] = tuple(c for c in CHANNELS if not c.startswith("area_"))
#: Index of each MEASURED channel in a CHANNELS vector.
MEASURED_INDEX: np.ndarray = np.array([CHANNELS.index(c) for c in MEASURED], dtype=np.int64)
ROAD_STATE = "x_d"


def conductances_for(params: PlantParams, areas: tuple[float, float]) -> tuple[float, float]:
    """Equivalent linear conductances [m^3/(s Pa)] of both valves held at ``areas`` [m^2]."""
    V0 = params.integration.linearisation_velocity
    g = [hyd.equivalent_conductance(sv, params.fluid, a, V0) for sv, a in zip(params.savas, areas, strict=True)]
    return (g[0], g[1])


def measurement_matrix(lm: LinearModel) -> np.ndarray:
    """H (len(MEASURED), n_paper + 1) of ``y = H z`` for the linear model ``lm``.

    Strokes and the accelerations are the named outputs of :func:`linear_model`; a stroke rate is the
    stroke row times A (strokes are functions of positions only); dP rows are unit rows. The seat
    accelerometer of TEST 2 measures the massless seat node: the derivative of its velocity row.
    """
    layout = lm.layout
    n = layout.n_paper
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n], Aa[:n, n] = lm.A, lm.E

    def out(name: str) -> np.ndarray:
        C, D = lm.outputs[name]
        return np.concatenate([C, [D]])

    rows: dict[str, np.ndarray] = {}
    for k, (sname, oname) in enumerate((("seat", "stroke1"), ("suspension", "stroke2"))):
        c = out(oname)
        rows[f"stroke_{sname}"] = c
        rows[f"stroke_rate_{sname}"] = c @ Aa
        e = np.zeros(n + 1)
        e[layout.dp1 if k == 0 else layout.dp2] = 1.0
        rows[f"dp_{sname}"] = e
    # an accelerometer reads the derivative of its body's velocity row
    for body, ch in zip(ACCEL_BODIES, ("acc_seat", "acc_sprung", "acc_unsprung"), strict=True):
        pos_index = next(ip for b, ip, _ in layout.bodies if b == body)
        vel_index = next(iv for b, _, iv in layout.bodies if b == body)
        v_row = Aa[pos_index] if vel_index is None else np.eye(n + 1)[vel_index]
        rows[ch] = v_row @ Aa
    return np.vstack([rows[c] for c in MEASURED])


@dataclass(frozen=True)
class AugmentedModel:
    """Continuous augmented model at one pair of valve areas: ``z' = F z + w``, ``y = H z + v``.

    ``F`` (m, m) with m = n_paper + 1; ``Wc`` (m, m) the continuous process-noise intensity; ``H``
    (len(MEASURED), m).
    """

    layout: StateLayout
    F: np.ndarray
    Wc: np.ndarray
    H: np.ndarray

    @property
    def size(self) -> int:
        return self.F.shape[0]

    def balancing(self) -> np.ndarray:
        """Diagonal t of a similarity ``z = diag(t) zb`` that balances F (states span 1e-3 .. 1e5 in SI)."""
        _, (t, _) = scipy.linalg.matrix_balance(self.F, permute=False, separate=True)
        return np.asarray(t, dtype=float)

    def stationary_covariance(self) -> np.ndarray:
        """P solving F P + P F^T + W = 0 (F is Hurwitz: the road leaks), in balanced coordinates."""
        t = self.balancing()
        Pb = scipy.linalg.solve_continuous_lyapunov(self.F * t[None, :] / t[:, None], -self.Wc / np.outer(t, t))
        P = Pb * np.outer(t, t)
        return 0.5 * (P + P.T)

    def discretise(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi, Qd) of the sampled model: Phi = expm(F dt) in balanced coordinates and the exact
        ``Qd = P - Phi P Phi^T`` from the stationary covariance P (Van Loan's block exponential would need
        expm(-F dt), which overflows for the ~1e5 1/s hydraulic poles)."""
        t = self.balancing()
        Phi = scipy.linalg.expm(self.F * (t[None, :] / t[:, None]) * dt) * (t[:, None] / t[None, :])
        P = self.stationary_covariance()
        Qd = P - Phi @ P @ Phi.T
        return Phi, 0.5 * (Qd + Qd.T)


def augmented_model(
    params: PlantParams,
    areas: tuple[float, float],
    *,
    road_velocity_psd: float,
    road_leak_time: float,
    flow_error_psd: tuple[float, float],
    accel_error_psd: float,
    bias_std: float = 0.0,
    bias_time: float = 100.0,
) -> AugmentedModel:
    """The augmented model with the valves at ``areas`` [m^2].

    With ``bias_std`` > 0 z ends with one bias state per accelerometer (ACCEL_BODIES order), a slow
    Gauss-Markov process of stationary std ``bias_std`` [m/s^2] and time constant ``bias_time`` [s],
    added to its accelerometer's row of H.

    Noise intensities are one-sided PSDs (the two-sided intensity of continuous white noise is half):
    ``road_velocity_psd`` [(m/s)^2/Hz] on x_d'; ``flow_error_psd`` [(m^3/s)^2/Hz] per SAVA, the flow the
    linear orifice gets wrong, entering dP_i' through alpha_i; ``accel_error_psd`` [(m/s^2)^2/Hz] on every
    absolute velocity state (unmodelled forces: cushion nonlinearity, friction).
    """
    if not road_leak_time > 0:
        raise ParameterError("road_leak_time", f"must be > 0 s (math.inf for a pure random walk), got {road_leak_time}")
    lay = layout_for(params.model)
    lm = linear_model(params, conductances=conductances_for(params, areas))
    n = lay.n_paper
    nb = len(ACCEL_BODIES) if bias_std > 0 else 0
    F = np.zeros((n + 1 + nb, n + 1 + nb))
    F[:n, :n], F[:n, n] = lm.A, lm.E
    F[n, n] = -1.0 / road_leak_time
    w = np.zeros(n + 1 + nb)
    w[n] = road_velocity_psd / 2.0
    for b in range(nb):
        F[n + 1 + b, n + 1 + b] = -1.0 / bias_time
        w[n + 1 + b] = 2.0 * bias_std**2 / bias_time  # stationary variance q tau / 2 = bias_std^2
    for i, (sv, psd) in enumerate(zip(params.savas, flow_error_psd, strict=True)):
        w[lay.dp1 if i == 0 else lay.dp2] = hyd.alpha(sv, params.fluid) ** 2 * psd / 2.0
    for _, _, iv in lay.bodies:
        if iv is not None:
            w[iv] = accel_error_psd / 2.0
    H = np.zeros((len(MEASURED), n + 1 + nb))
    H[:, : n + 1] = measurement_matrix(lm)
    for b, body in enumerate(ACCEL_BODIES[:nb]):
        H[MEASURED.index(f"acc_{body}"), n + 1 + b] = 1.0
    return AugmentedModel(layout=lay, F=F, Wc=np.diag(w), H=H)


def state_names_augmented(kind: ModelKind | str) -> tuple[str, ...]:
    """Names of z: the paper's X then the road displacement."""
    lay = layout_for(kind)
    return (*lay.names[: lay.n_paper], ROAD_STATE)
