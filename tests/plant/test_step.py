"""The stepping kernels against exact solutions, conservation laws and the linear model."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from sava_ros.control.base import FixedValves
from sava_ros.errors import CommandRejectedError, SimulationError
from sava_ros.models import sava as hyd
from sava_ros.models.layout import layout_for
from sava_ros.models.linear import linear_model
from sava_ros.models.params import OrificeLaw, PlantParams, SeatParams, VehicleParams
from sava_ros.plant import kernels as K
from sava_ros.plant.step import Plant, advance, initial_state, validate_command
from sava_ros.road import make_road
from sava_ros.sim.result import SimResult
from sava_ros.sim.simulate import simulate
from tests.helpers import FlatRoad, SineRoad, with_integration

MODELS = ["lumped", "iso"]
#: Issue requirement: halving the internal step changes the RMS seat acceleration by less than 0.1 %.
CONVERGENCE_REL = 1e-3
#: Energy balance closes to 2 % of the road's work: first-order scheme sampled at the control rate.
ENERGY_REL = 0.02
#: Frequency response of the laminar plant vs the analytic linear model: first-order scheme, h = 0.1 ms.
FRF_REL = 0.01


@pytest.mark.parametrize("model", MODELS)
def test_rest_stays_at_rest(model: str) -> None:
    p = PlantParams.default(model)
    r = simulate(p, FlatRoad(), duration=1.0)
    assert np.all(r.x[:, : r.layout.n_paper] == 0.0)


def test_pressure_root_solves_the_implicit_equation() -> None:
    rng = np.random.default_rng(1)
    for b, c in zip(rng.normal(0, 1e6, 500), rng.uniform(0, 1e4, 500), strict=True):
        P = K._pressure_root(b, c, 0.0)
        assert P + c * np.sign(P) * np.sqrt(abs(P)) == pytest.approx(b, rel=1e-12, abs=1e-9)
        assert K._pressure_root(b, c, 1.0) * (1 + c) == pytest.approx(b, rel=1e-12)
    assert K._pressure_root(0.0, 3.0, 0.0) == 0.0


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("road", ["swell", "white-noise"])
def test_halving_the_step_converges(model: str, road: str) -> None:
    p = PlantParams.default(model)
    rd = make_road(road, duration=3.0, seed=3)
    rms = []
    for sub in (10, 20):
        q = with_integration(p, substeps=sub)
        a = simulate(q, rd, FixedValves(q), duration=3.0).seat_acceleration
        rms.append(np.sqrt(np.mean(a**2)))
    assert abs(rms[1] - rms[0]) / rms[1] < CONVERGENCE_REL


def energy_terms(r: SimResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stored energy, cumulative road work, cumulative dissipation) along the run [J]."""
    p = r.params
    v, s = p.vehicle, p.seat
    a1, a2 = (hyd.alpha(sv, p.fluid) for sv in p.savas)
    E = (
        0.5 * v.m_s * r["v_s"] ** 2
        + 0.5 * v.m_u * r["v_u"] ** 2
        + 0.5 * s.k_a * r["stroke1"] ** 2
        + 0.5 * v.k_s * r["stroke2"] ** 2
        + 0.5 * v.k_u * (r["x_u"] - r["x_d"]) ** 2
        + r["dP1"] ** 2 / (2 * a1)
        + r["dP2"] ** 2 / (2 * a2)
    )
    diss = s.c_a * r["vrel1"] ** 2 + r["dP1"] * r["Q1"] + r["dP2"] * r["Q2"]
    if p.model.value == "iso":
        h = p.human
        va = r["v_a"]
        E = (
            E
            + 0.5 * h.m_h * r["v_h"] ** 2
            + 0.5 * h.m_b * r["v_b"] ** 2
            + 0.5 * h.k_h * (r["x_h"] - r["x_a"]) ** 2
            + 0.5 * h.k_b * (r["x_b"] - r["x_a"]) ** 2
        )
        diss = diss + h.c_h * (r["v_h"] - va) ** 2 + h.c_b * (r["v_b"] - va) ** 2
    else:
        E = E + 0.5 * s.m_a * r["v_a"] ** 2
    power_in = r["F_tire"] * r["v_d"]
    cum = lambda y: np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(r.t))])  # noqa: E731
    return E, cum(power_in), cum(diss)


@pytest.mark.parametrize("model", MODELS)
def test_energy_balance(model: str) -> None:
    """Work done by the road = stored + dissipated energy (swell, valves fixed)."""
    p = with_integration(PlantParams.default(model), substeps=40)
    r = simulate(p, make_road("swell", duration=3.0), duration=3.0)
    E, W, D = energy_terms(r)
    assert W[-1] > 1.0  # the swell does real work
    np.testing.assert_allclose(E - E[0] + D, W, atol=ENERGY_REL * np.max(np.abs(W)))


@pytest.mark.parametrize("model", MODELS)
def test_laminar_plant_matches_linear_transfer_function(model: str) -> None:
    """SAVA with a linear orifice: simulated steady-state seat acceleration = |C (jwI - A)^-1 E| x_d."""
    p = with_integration(PlantParams.default(model), orifice_law=OrificeLaw.LAMINAR)
    lm = linear_model(p)  # laminar conductance per area == equivalent conductance at the passive area
    out = "a_h" if model == "iso" else "a_a"
    for f in (1.0, 3.0, 8.0):
        road = SineRoad(freq=f)
        T = 8.0 + 4.0 / f
        r = simulate(p, road, duration=T)
        keep = r.t >= T - 4.0 / f  # last four periods, transients gone
        y = r[out][keep]
        tt = r.t[keep]
        # least-squares amplitude of the sine at f
        M = np.column_stack([np.sin(2 * np.pi * f * tt), np.cos(2 * np.pi * f * tt)])
        amp = np.hypot(*np.linalg.lstsq(M, y, rcond=None)[0])
        H = lm.frequency_response(out, np.array([f]), input="displacement")[0]
        assert amp == pytest.approx(abs(H) * road.amplitude, rel=FRF_REL), f


class Held:
    """Valves held at given areas (the nominal passive openings) whatever the parameter set."""

    name = "held"

    def __init__(self, areas: tuple[float, float]) -> None:
        self.areas = np.array(areas)

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        return self.areas

    def reset(self) -> None:
        pass


def free_decay_ratios(
    p: PlantParams, velocities: dict[str, float], stroke: str, mass: float, stiffness: float
) -> np.ndarray:
    """Equivalent damping ratio of each half cycle of a free vibration, scaled to the velocity amplitude
    V0 of the linearisation (a quadratic damper's equivalent ratio is proportional to amplitude).

    Half cycle k runs between stroke peaks y_k and y_k+1 (velocity zero there, so the energy is
    1/2 k y^2); a linear damper of ratio zeta loses pi zeta m w^2 X^2 in it, X = sqrt(|y_k y_k+1|).
    """
    areas = hyd.passive_areas(PlantParams())
    lay = layout_for(p.model)
    x0 = initial_state(PlantParams())
    for name, v in velocities.items():
        x0[lay.index(name)] = v
    r = simulate(p, FlatRoad(), Held(areas), duration=1.5, x0=x0)
    y = r[stroke]
    ay = np.abs(y)
    peaks = [k for k in range(1, len(y) - 1) if ay[k] > ay[k - 1] and ay[k] >= ay[k + 1]]
    w = np.sqrt(stiffness / mass)
    V0 = p.integration.linearisation_velocity
    out = []
    for k0, k1 in itertools.pairwise(peaks[:4]):
        dE = 0.5 * stiffness * (y[k0] ** 2 - y[k1] ** 2)
        X = np.sqrt(ay[k0] * ay[k1])
        out.append(dE / (np.pi * mass * w**2 * X**2) * V0 / (w * X))
    return np.array(out)


#: The half-cycle energy balance treats a decaying oscillation as a sine of its mean amplitude.
DECAY_REL = 0.10


def test_valve_held_seat_sava_is_the_22_percent_design() -> None:
    """Occupant on the cushion over a rigid base (huge car), no cushion damper: the SAVA alone, ~22 %."""
    base = PlantParams()
    p = base.replace(
        seat=dataclasses.replace(SeatParams(), c_a=0.0), vehicle=dataclasses.replace(VehicleParams(), m_s=1e9, m_u=1e9)
    )
    V0 = base.integration.linearisation_velocity
    zeta = free_decay_ratios(p, {"v_a": 2 * V0}, "stroke1", base.seat.m_a, base.seat.k_a)
    assert len(zeta) == 3
    np.testing.assert_allclose(zeta, 0.22, rtol=DECAY_REL)


def test_valve_held_suspension_sava_is_the_22_percent_design() -> None:
    """Sprung mass alone on k_s over a fixed axle (huge unsprung mass, a 50 g occupant)."""
    base = PlantParams()
    p = with_integration(
        base.replace(
            seat=dataclasses.replace(SeatParams(), m_a=0.05), vehicle=dataclasses.replace(VehicleParams(), m_u=1e9)
        ),
        substeps=100,
    )
    V0 = base.integration.linearisation_velocity
    zeta = free_decay_ratios(p, {"v_s": 2 * V0, "v_a": 2 * V0}, "stroke2", base.vehicle.m_s + 0.05, base.vehicle.k_s)
    assert len(zeta) == 3
    np.testing.assert_allclose(zeta, 0.22, rtol=DECAY_REL)


@pytest.mark.parametrize("model", MODELS)
def test_compiled_loop_equals_python_loop_and_plant(model: str) -> None:
    """The compiled simulator, a Python-loop controller and the stateful Plant give the same numbers."""
    p = PlantParams.default(model)
    road = make_road("white-noise", duration=1.0, seed=5)
    ctrl = FixedValves(p)
    fast = simulate(p, road, ctrl, duration=1.0)

    class Wrapped:
        name = "wrapped"

        def compute(self, t: float, x: np.ndarray) -> np.ndarray:
            return ctrl.compute(t, x)

        def reset(self) -> None:
            pass

    slow = simulate(p, road, Wrapped(), duration=1.0)
    assert np.array_equal(fast.x, slow.x) and np.array_equal(fast.cmd, slow.cmd)
    plant = Plant(p)
    for k in range(len(fast.t)):
        assert np.array_equal(plant.x, fast.x[k])
        plant.advance(fast.cmd[k], tuple(fast.road[k]))


def test_same_seed_is_bit_identical() -> None:
    p = PlantParams()
    a = simulate(p, make_road("white-noise", duration=2.0, seed=9), duration=2.0)
    b = simulate(p, make_road("white-noise", duration=2.0, seed=9), duration=2.0)
    c = simulate(p, make_road("white-noise", duration=2.0, seed=10), duration=2.0)
    assert np.array_equal(a.x, b.x)
    assert not np.array_equal(a.x, c.x)


def test_command_checks() -> None:
    p = PlantParams()
    lo, hi = p.sava_seat.A_vmin, p.sava_suspension.A_vmax
    np.testing.assert_array_equal(validate_command([0.0, 1.0], p), [lo, hi])
    for bad in ([np.nan, 1e-6], [np.inf, 1e-6], [1e-6], [1e-6, 1e-6, 1e-6]):
        with pytest.raises(CommandRejectedError):
            validate_command(bad, p)
    x = initial_state(p)
    with pytest.raises(CommandRejectedError):
        advance(x, [np.nan, 1e-6], (0.0, 0.0), p)


def test_valve_lag_is_first_order() -> None:
    tau = 0.005
    p = with_integration(PlantParams(), valve_lag_s=tau)
    x = initial_state(p)
    lay = Plant(p).layout
    a0 = x[lay.av1]
    target = p.sava_seat.A_vmax
    x1 = advance(x, [target, x[lay.av2]], (0.0, 0.0), p)
    expect = target + (a0 - target) * np.exp(-p.integration.dt / tau)
    assert x1[lay.av1] == pytest.approx(expect, rel=1e-12)


def test_too_coarse_step_is_refused() -> None:
    p = with_integration(PlantParams(), substeps=1)
    with pytest.raises(SimulationError, match="substeps"):
        simulate(p, FlatRoad(), duration=0.1)


def test_end_stops_limit_the_stroke() -> None:
    """A violent swell exceeds the seat's rattle space; stiff end stops keep it near the limit."""
    p = PlantParams()
    road = make_road("swell", duration=2.0, height=0.12)
    free = simulate(p, road, duration=2.0)
    assert max(free.stroke_usage()) > 1.0
    stops = p.replace(
        sava_seat=dataclasses.replace(p.sava_seat, end_stop_stiffness=2e6),
        sava_suspension=dataclasses.replace(p.sava_suspension, end_stop_stiffness=2e6),
    )
    held = simulate(stops, road, duration=2.0)
    assert max(held.stroke_usage()) < max(free.stroke_usage())
    assert max(held.stroke_usage()) < 1.15
