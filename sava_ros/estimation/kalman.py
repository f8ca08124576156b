"""Steady-state Kalman filter of the full state from any subset of the rig's channels.

Model: :mod:`sava_ros.estimation.model` (passive equivalent linearisation, the controller's design
model, with the road displacement as a leaky-random-walk state). Per period (1 kHz)::

    z(k|k-1) = f(z(k-1|k-1), A_v)                    predict one period with the areas held over it
    r_j      = y_j - H_j z(k|k-1)                    innovation of every channel that is there (not NaN)
    gate     : r_j^2 > gate_sigma^2 S_jj  -> channel j is dropped for this sample, counted as an outlier
    z(k|k)   = z(k|k-1) + K r                        K: steady-state gain of this channel pattern

``f`` is the plant's own stepping kernel (turbulent orifice, Eq. 4) with the commanded areas, so the
propagated model follows the valves (``nonlinear_prediction=False``: ``Phi z`` of the linearisation,
which leaves dP errors of 35-80 % on a switching run; docs/estimation.md). The gain of each pattern
(which channels are present; with ``follow_valves`` also the area level of each valve) is the solution of
the filter's discrete algebraic Riccati equation (``scipy.linalg.solve_discrete_are``) for the
linearisation, solved once when the pattern first occurs and cached, so an update costs one plant step
and a few matrix-vector products in compiled code. With ``latency_samples = 1`` (the default sensor
model) the sample describes the previous period: the filter runs one period behind and its output is
predicted one period ahead with the areas held now.

Health rule: an estimate is *supported* when every velocity and pressure of the paper's X is estimated
with a steady-state error standard deviation at most ``health_ratio`` (0.5) times the standard deviation
the model alone gives it (the stationary open-loop covariance under the same road and model-error
noise). A state the channels left cannot see keeps a ratio near 1, and the controller would switch on the
model's guess. (The absolute positions are excluded: the road leak, not a sensor, bounds them.)
``healthy``/``reason`` report it per channel pattern; the observability rank of a pattern is in
:mod:`sava_ros.estimation.observability`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numba import njit

from sava_ros.contract import ACCEL_BODIES, CHANNELS
from sava_ros.estimation.errors import EstimationError
from sava_ros.estimation.model import MEASURED, MEASURED_INDEX, AugmentedModel, augmented_model
from sava_ros.estimation.sensors import SensorParams
from sava_ros.models import sava as hyd
from sava_ros.models.layout import ModelKind, StateLayout, layout_for
from sava_ros.models.params import PlantParams, Validated, param_field
from sava_ros.plant import kernels as K
from sava_ros.plant.step import pack

#: Area levels per valve the propagated model follows (uniform in [A_vmin, A_vmax], plus the passive
#: opening exactly): a bistate law only ever commands A_vmin, A_vmax or the passive opening.
AREA_LEVELS = 9


#: Process-noise floors tried in turn, in prior-std^2 units per period: the sampled hydraulic poles
#: (~exp(-100)) and near-noiseless states can make the Riccati pencil too ill-conditioned for scipy.
QS_FLOORS = (1e-9, 1e-8, 1e-7, 1e-6)


@dataclass(frozen=True)
class EstimatorParams(Validated):
    """Tuning of the filter (docs/estimation.md explains each choice)."""

    road_velocity_psd: float = param_field(
        1.0,
        "(m/s)^2/Hz",
        "one-sided PSD of the road velocity in the filter (~700x ISO 8608 class C at 50 km/h: a tyre-force "
        "innovation is read as the road moving, not the bodies drifting)",
        gt=0,
        source="tuned",
    )
    road_leak_time: float = param_field(
        0.3, "s", "time constant of the road-displacement leak (bounds the absolute positions)", gt=0, source="tuned"
    )
    flow_error_psd: float = param_field(
        1e-11, "(m^3/s)^2/Hz", "model error of the linear orifice flow, per SAVA", ge=0, source="tuned"
    )
    accel_error_psd: float = param_field(
        1e-6, "(m/s^2)^2/Hz", "unmodelled force per unit mass on every absolute velocity", ge=0, source="tuned"
    )
    gate_sigma: float = param_field(6.0, "-", "innovations beyond this many sigmas are outliers", gt=0)
    health_ratio: float = param_field(
        0.5,
        "-",
        "largest posterior/prior std ratio of any velocity or pressure for a supported estimate",
        gt=0,
        le=1.0,
    )
    estimate_bias: bool = True  # a bias state per accelerometer, prior std sensors.acc_bias_std (0: none)
    nonlinear_prediction: bool = True
    follow_valves: bool = False  # gains per area level: the same Table 2 (docs/estimation.md), 9x the solves
    sensors: SensorParams = field(default_factory=SensorParams)


@dataclass
class EstimatorCounters:
    """Diagnostics of an estimator since its reset (what the node publishes on /diagnostics)."""

    updates: int = 0
    missing_samples: int = 0  # channel-samples that were NaN (of the channels the rig is expected to have)
    outliers: int = 0  # channel-samples rejected by the innovation gate
    patterns_solved: int = 0  # Riccati equations solved (one per new channel/area pattern)
    missed_periods: int = 0  # periods predicted without a sample (time jumped by more than one period)
    unhealthy_updates: int = 0
    innovation_sq: np.ndarray = field(default_factory=lambda: np.zeros(len(MEASURED)))  # sum of (r/sqrt(S))^2
    innovation_n: np.ndarray = field(default_factory=lambda: np.zeros(len(MEASURED), dtype=np.int64))

    def normalised_innovation_rms(self) -> dict[str, float]:
        """RMS of r_j / sqrt(S_jj) per channel: ~1 when the noise model fits the rig."""
        return {
            c: float(math.sqrt(s / n))
            for c, s, n in zip(MEASURED, self.innovation_sq, self.innovation_n, strict=True)
            if n > 0
        }


@dataclass(frozen=True)
class Pattern:
    """Steady-state filter of one (channels present, area levels) pattern."""

    Phi: np.ndarray  # (m, m)
    H: np.ndarray  # (p, m), p = len(MEASURED)
    K: np.ndarray  # (m, p), zero columns for absent channels
    S_diag: np.ndarray  # (p,) innovation variances
    std_filtered: np.ndarray  # (m,) sqrt diag P(k|k)
    std_predicted: np.ndarray  # (m,) sqrt diag P(k+1|k)
    ratio: np.ndarray  # (m,) std_filtered / prior std
    solved: bool = True  # False: scipy found no Riccati solution, the pattern runs open loop (unhealthy)


@njit(cache=True)
def _finite_bits(y: np.ndarray, index: np.ndarray) -> int:
    bits = 0
    for j in range(index.shape[0]):
        if np.isfinite(y[index[j]]):
            bits |= 1 << j
    return bits


@njit(cache=True)
def _predict(
    z: np.ndarray,
    a1: float,
    a2: float,
    Phi: np.ndarray,
    nonlinear: bool,
    p: np.ndarray,
    iso: bool,
    leak: float,
    buf: np.ndarray,
    zp: np.ndarray,
) -> None:
    """zp = one period after z with the areas (a1, a2) held.

    Linear: ``zp = Phi z``. Nonlinear: the plant's own stepping kernel (turbulent orifice, Eq. 4) on X with
    the road at its model mean (x_d, x_d' = -x_d / tau) and ``x_d <- exp(-dt / tau) x_d``. ``buf`` is a
    plant-layout work vector.
    """
    m = z.shape[0]
    n = buf.shape[0] - 2  # the paper's X (the plant layout adds the two valve areas)
    if nonlinear:
        for i in range(n):
            buf[i] = z[i]
        buf[n], buf[n + 1] = a1, a2  # the valve-area states of the plant layout follow X
        if iso:
            K.advance_iso(buf, a1, a2, z[n], -leak * z[n], p)
        else:
            K.advance_lumped(buf, a1, a2, z[n], -leak * z[n], p)
        for i in range(n):
            zp[i] = buf[i]
        for i in range(n, m):  # road and bias states: decoupled leaks, diagonal in Phi
            zp[i] = Phi[i, i] * z[i]
        return
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += Phi[i, j] * z[j]
        zp[i] = s


@njit(cache=True)
def _innovate(
    zp: np.ndarray,
    y: np.ndarray,
    index: np.ndarray,
    bits: int,
    H: np.ndarray,
    S_diag: np.ndarray,
    gate2: float,
    r: np.ndarray,
) -> int:
    """r_j = y_j - H_j zp for the present channels (0 otherwise); returns the bits the gate rejects."""
    m = zp.shape[0]
    out = 0
    for j in range(index.shape[0]):
        if bits & (1 << j):
            s = y[index[j]]
            for i in range(m):
                s -= H[j, i] * zp[i]
            r[j] = s
            if s * s > gate2 * S_diag[j]:
                out |= 1 << j
        else:
            r[j] = 0.0
    return out


@njit(cache=True)
def _correct(
    zp: np.ndarray,
    r: np.ndarray,
    bits: int,
    K: np.ndarray,
    S_diag: np.ndarray,
    z: np.ndarray,
    innovation_sq: np.ndarray,
    innovation_n: np.ndarray,
) -> None:
    """z = zp + K r over the present channels; accumulates the normalised innovations of the counters."""
    m = zp.shape[0]
    for i in range(m):
        s = zp[i]
        for j in range(r.shape[0]):
            if bits & (1 << j):
                s += K[i, j] * r[j]
        z[i] = s
    for j in range(r.shape[0]):
        if bits & (1 << j):
            innovation_sq[j] += r[j] * r[j] / S_diag[j]
            innovation_n[j] += 1


class KalmanEstimator:
    """The estimation core a node wraps: ``update(t, y, valve_areas) -> (x_hat, std)``.

    ``y`` is the rig's sample in :data:`~sava_ros.contract.CHANNELS` order (NaN = not there; the area
    channels are ignored: the areas come in as ``valve_areas``, the areas [m^2] held over the period that
    ends at this sample). ``x_hat`` and ``std`` are full state vectors of the plant's layout (the
    controller's input; the valve entries are ``valve_areas`` with std 0). ``channels`` lists the channels
    the rig is expected to have (default all): a NaN on one of them counts as missing.
    """

    def __init__(
        self,
        params: PlantParams,
        estimator: EstimatorParams | None = None,
        *,
        channels: tuple[str, ...] = MEASURED,
        x0: np.ndarray | None = None,
    ) -> None:
        unknown = [c for c in channels if c not in MEASURED]
        if unknown:
            raise EstimationError(f"unknown channel {unknown[0]!r}; the filter uses {', '.join(MEASURED)}")
        self.params = params
        self.options = EstimatorParams() if estimator is None else estimator
        self.layout: StateLayout = layout_for(params.model)
        self.n = self.layout.n_paper
        self._bias_std = self.options.sensors.acc_bias_std if self.options.estimate_bias else 0.0
        self.m = self.n + 1 + (len(ACCEL_BODIES) if self._bias_std > 0 else 0)  # X, x_d, accelerometer biases
        self.dt = params.integration.dt
        self.expected_bits = sum(1 << MEASURED.index(c) for c in channels)
        self._R = self.options.sensors.noise_std(params.integration.control_rate_hz)[MEASURED_INDEX] ** 2
        lim = hyd.area_limits(params)
        passive = hyd.passive_areas(params)
        self._levels = [
            np.unique(np.append(np.linspace(lo, hi, AREA_LEVELS), pa))
            for (lo, hi), pa in zip(lim, passive, strict=True)
        ]
        pl = [int(np.argmin(np.abs(lv - pa))) for lv, pa in zip(self._levels, passive, strict=True)]
        self._passive_level: tuple[int, int] = (pl[0], pl[1])
        self._models: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._patterns: dict[tuple[int, int, int], Pattern] = {}
        self._level_cache: dict[tuple[float, float], tuple[int, int]] = {}
        self._scale = self._prior_std()
        self._health: dict[tuple[int, int, int], tuple[bool, str]] = {}
        self._p = pack(params)
        self._iso = params.model is ModelKind.ISO
        self._buf = np.zeros(self.layout.size)
        if (self.layout.av1, self.layout.av2) != (self.n, self.n + 1):  # _predict fills the areas there
            raise EstimationError(f"layout {self.layout.kind.value}: valve areas must follow the paper's X")
        self._gate2 = self.options.gate_sigma**2
        self._latent = self.options.sensors.latency_samples > 0
        self._nonlinear = self.options.nonlinear_prediction
        self._leak = 1.0 / self.options.road_leak_time
        self._x_template = np.zeros(self.layout.size)
        self._x0 = x0
        self.reset()

    # ------------------------------------------------------------------------------------ design

    def _augmented(self, levels: tuple[int, int]) -> AugmentedModel:
        o = self.options
        return augmented_model(
            self.params,
            (float(self._levels[0][levels[0]]), float(self._levels[1][levels[1]])),
            road_velocity_psd=o.road_velocity_psd,
            road_leak_time=o.road_leak_time,
            flow_error_psd=(o.flow_error_psd, o.flow_error_psd),
            accel_error_psd=o.accel_error_psd,
            bias_std=self._bias_std,
        )

    def _model(self, levels: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Phi, Qd, H) at the area levels (cached)."""
        if levels not in self._models:
            am = self._augmented(levels)
            Phi, Qd = am.discretise(self.dt)
            self._models[levels] = (Phi, Qd, am.H)
        return self._models[levels]

    def _prior_std(self) -> np.ndarray:
        """Stationary std of z with the valves passive and no measurement: the health rule's reference and
        the scaling of every Riccati solve (the sampled model has the same stationary covariance)."""
        return np.sqrt(np.diag(self._augmented(self._passive_level).stationary_covariance()))

    def pattern(self, bits: int, levels: tuple[int, int]) -> Pattern:
        """The steady-state filter of channel bits (bit j = MEASURED[j] present) at area ``levels``."""
        key = (bits, levels[0], levels[1])
        pat = self._patterns.get(key)
        if pat is None:
            pat = self._solve(bits, levels)
            self._patterns[key] = pat
            self.counters.patterns_solved += 1
        return pat

    def _solve(self, bits: int, levels: tuple[int, int]) -> Pattern:
        Phi, Qd, H = self._model(levels)
        S = self._scale  # solve in coordinates scaled by the prior std: the raw states span 1e-3 .. 1e5
        Phis = Phi * S[None, :] / S[:, None]
        Qs0 = Qd / np.outer(S, S)
        rows = [j for j in range(len(MEASURED)) if bits & (1 << j)]
        p = len(MEASURED)
        K = np.zeros((self.m, p))
        solved = True
        if rows:
            Hs = H[rows] * S[None, :]
            R = np.diag(self._R[rows])
            for floor in QS_FLOORS:
                # a floor of process noise on every (scaled) state keeps the Riccati pencil off the unit circle
                Qs = Qs0 + floor * np.eye(self.m)
                try:
                    Ps = scipy.linalg.solve_discrete_are(Phis.T, Hs.T, Qs, R)
                    break
                except (np.linalg.LinAlgError, ValueError):
                    continue
            else:  # no gain: the pattern predicts open loop and is reported unhealthy
                solved = False
                Qs = Qs0
                Ps = scipy.linalg.solve_discrete_lyapunov(Phis, Qs)
            if solved:
                Ss = Hs @ Ps @ Hs.T + R
                Ks = np.linalg.solve(Ss, Hs @ Ps).T
                K[:, rows] = Ks * S[:, None]  # z = diag(S) zs
                Pf = (np.eye(self.m) - Ks @ Hs) @ Ps
            else:
                Pf = Ps
        else:
            Qs = Qs0
            Ps = scipy.linalg.solve_discrete_lyapunov(Phis, Qs)
            Pf = Ps
        Pf = 0.5 * (Pf + Pf.T)
        Hs_all = H * S[None, :]
        S_diag = np.einsum("ij,jk,ik->i", Hs_all, Ps, Hs_all) + self._R
        Pp = Phis @ Pf @ Phis.T + Qs
        std_f = np.sqrt(np.abs(np.diag(Pf)))
        return Pattern(
            Phi=np.ascontiguousarray(Phi),
            H=np.ascontiguousarray(H),
            K=np.ascontiguousarray(K),
            S_diag=S_diag,
            std_filtered=std_f * S,
            std_predicted=np.sqrt(np.abs(np.diag(Pp))) * S,
            ratio=std_f,  # already relative to the prior std (the scaling)
            solved=solved,
        )

    def slowest_error_mode(self, bits: int | None = None) -> tuple[float, np.ndarray]:
        """(time constant [s], mode shape (m,)) of the slowest mode of the estimation error,
        ``e(k+1) = (I - K H) Phi e(k)``, for channel ``bits`` (default all expected) with passive valves."""
        pat = self.pattern(self.expected_bits if bits is None else bits, self._passive_level)
        ev, vec = np.linalg.eig((np.eye(self.m) - pat.K @ pat.H) @ pat.Phi)
        k = int(np.argmax(np.abs(ev)))
        return -self.dt / math.log(abs(ev[k])), np.real(vec[:, k] / vec[np.argmax(np.abs(vec[:, k])), k])

    @staticmethod
    def channel_names(bits: int) -> list[str]:
        return [c for j, c in enumerate(MEASURED) if bits & (1 << j)]

    def warm_up(self) -> None:
        """Solve the patterns of the expected channels at every pair of the bistate levels (min, passive,
        max), so a node pays no Riccati solve in its loop when all channels are there, and run one update
        (then :meth:`reset`) so the compiled kernels are loaded too: their first call takes ~0.1 s, which
        on a realtime graph left the first few hundred samples' estimates too old for the controller."""
        for l1 in {0, self._passive_level[0], len(self._levels[0]) - 1}:
            for l2 in {0, self._passive_level[1], len(self._levels[1]) - 1}:
                self.pattern(self.expected_bits, (l1, l2) if self.options.follow_valves else self._passive_level)
        rest = np.zeros(len(CHANNELS))
        for j, c in enumerate(MEASURED_INDEX):  # the expected channels only: no pattern solved in vain
            if not self.expected_bits & (1 << j):
                rest[c] = np.nan
        for k in range(2):  # the second update runs the latency branch with a previous sample
            self.update(k * self.dt, rest, self._held_areas)
        self.reset()

    # ----------------------------------------------------------------------------------- running

    def reset(self) -> None:
        """Back to the initial estimate (``x0`` or rest) with cleared counters; cached gains are kept."""
        self.counters = EstimatorCounters(patterns_solved=len(self._patterns))
        self._z = np.zeros(self.m)
        if self._x0 is not None:
            self._z[: self.n] = np.asarray(self._x0, dtype=float)[: self.n]
        self._zp = np.zeros(self.m)
        self._r = np.zeros(len(MEASURED))
        self._zo = self._z.copy()
        self._t: float | None = None
        self._held: tuple[int, int] = self._passive_level  # areas over the period before the sample (latency)
        self._held_areas: tuple[float, float] = hyd.passive_areas(self.params)
        self._bits = self.expected_bits
        self._missing_bits = self._gated_bits = 0  # of the last update: NaN channels, channels the gate dropped

    def levels_of(self, valve_areas: np.ndarray | tuple[float, float]) -> tuple[int, int]:
        """The area levels the propagated model uses for ``valve_areas`` (the passive ones if not following)."""
        if not self.options.follow_valves:
            return self._passive_level
        key = (float(valve_areas[0]), float(valve_areas[1]))
        lv = self._level_cache.get(key)
        if lv is None:
            lv = (int(np.argmin(np.abs(self._levels[0] - key[0]))), int(np.argmin(np.abs(self._levels[1] - key[1]))))
            if len(self._level_cache) < 4096:
                self._level_cache[key] = lv
        return lv

    def _advance(self, z: np.ndarray, areas: tuple[float, float], Phi: np.ndarray, out: np.ndarray) -> None:
        _predict(z, areas[0], areas[1], Phi, self._nonlinear, self._p, self._iso, self._leak, self._buf, out)

    def update(
        self, t: float, y: np.ndarray, valve_areas: np.ndarray | tuple[float, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """One period: the sample ``y`` (CHANNELS order) at time ``t`` [s] with the areas held over the
        period that ends now. Returns (x_hat, std), full layout vectors (new arrays)."""
        c = self.counters
        areas = (float(valve_areas[0]), float(valve_areas[1]))
        if not (math.isfinite(areas[0]) and math.isfinite(areas[1])):
            raise EstimationError(f"valve areas must be finite, got {areas}: pass the areas the valves held")
        now = self.levels_of(areas)
        prop, prop_areas = (self._held, self._held_areas) if self._latent else (now, areas)
        if self._t is not None and t - self._t > 1.5 * self.dt:  # periods without a sample: predict through
            gap = round((t - self._t) / self.dt)
            Phi = self._model(prop)[0]
            for _ in range(gap - 1):
                self._advance(self._z, prop_areas, Phi, self._zp)
                self._z[:] = self._zp
            c.missed_periods += gap - 1
        self._t = t
        bits = _finite_bits(y, MEASURED_INDEX)
        missing = self.expected_bits & ~bits
        if missing:
            c.missing_samples += missing.bit_count()
        pat = self.pattern(bits, prop)
        self._advance(self._z, prop_areas, pat.Phi, self._zp)
        gated = _innovate(self._zp, y, MEASURED_INDEX, bits, pat.H, pat.S_diag, self._gate2, self._r)
        if gated:
            c.outliers += gated.bit_count()
            bits &= ~gated
            pat = self.pattern(bits, prop)
        _correct(self._zp, self._r, bits, pat.K, pat.S_diag, self._z, c.innovation_sq, c.innovation_n)
        if self._latent:
            out = self.pattern(bits, now)
            self._advance(self._z, areas, out.Phi, self._zo)
            std_src = out.std_predicted
        else:
            self._zo[:] = self._z
            std_src = pat.std_filtered
        c.updates += 1
        self._held, self._held_areas, self._bits = now, areas, bits
        self._missing_bits, self._gated_bits = missing, gated
        if not self.health(bits)[0]:
            c.unhealthy_updates += 1
        x = self._x_template.copy()
        x[: self.n] = self._zo[: self.n]
        x[self.layout.av1], x[self.layout.av2] = areas
        std = self._x_template * 0.0
        std[: self.n] = std_src[: self.n]
        return x, std

    # ----------------------------------------------------------------------------------- health

    @property
    def road_estimate(self) -> float:
        """Estimated road displacement x_d [m] at the output time."""
        return float(self._zo[self.n])

    def health(self, bits: int | None = None) -> tuple[bool, str]:
        """(supported, reason) for channel ``bits`` (default: those of the last update); see the module doc.

        Judged on the velocities and pressures: the absolute positions are pinned by the road leak, not by
        any sensor (their posterior/prior ratio is 0.8-0.96 whatever the channels), so they cannot decide.
        The reason names the expected channels that were absent, apart: ``missing`` (NaN in the sample)
        and ``gated`` (there, but dropped by the innovation gate as outliers); for explicit ``bits`` every
        absent expected channel counts as missing.
        """
        if bits is None:
            b, missing, gated = self._bits, self._missing_bits, self._gated_bits
        else:
            b, missing, gated = bits, self.expected_bits & ~bits, 0
        key = (b, missing, gated)
        if key not in self._health:
            ok, judgement = self._judge(b)
            absent = [
                f"{what}: {', '.join(self.channel_names(which))}"
                for what, which in (("channels missing", missing), ("gated as outliers", gated))
                if which
            ]
            self._health[key] = (ok, f"{'; '.join(absent) if absent else 'all channels'}; {judgement}")
        return self._health[key]

    def _judge(self, bits: int) -> tuple[bool, str]:
        """(supported, which state decides) for the channels present in ``bits``."""
        pat = self.pattern(bits, self._passive_level)
        ratio = pat.ratio if pat.solved else np.ones(self.m)
        judged = [k for k, name in enumerate(self.layout.names[: self.n]) if not name.startswith("x_")]
        worst = max(judged, key=lambda k: ratio[k])
        name, r, limit = self.layout.names[worst], ratio[worst], self.options.health_ratio
        if r > limit:
            return False, f"{name} is estimated no better than the model alone (posterior/prior std {r:.2f} > {limit})"
        return True, f"worst state {name}: posterior/prior std {r:.2f} <= {limit}"

    @property
    def healthy(self) -> bool:
        return self.health()[0]

    @property
    def reason(self) -> str:
        return self.health()[1]
