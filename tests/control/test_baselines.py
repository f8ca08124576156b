from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sava_ros.control import CONTROLLERS, Case, make_controller
from sava_ros.control.baselines import ClippedSkyhook, OnOffGroundhook, OnOffSkyhook
from sava_ros.errors import ControlError
from sava_ros.models import sava as hyd
from sava_ros.models.layout import layout_for
from sava_ros.models.params import PlantParams

P = {m: PlantParams.default(m) for m in ("lumped", "iso")}
CTRL = {(m, name, c): make_controller(name, P[m], c) for m in P for name in CONTROLLERS for c in Case}


@settings(max_examples=300, deadline=None)
@given(
    model=st.sampled_from(["lumped", "iso"]),
    name=st.sampled_from(sorted(CONTROLLERS)),
    case=st.sampled_from(list(Case)),
    x=st.lists(st.floats(-1e7, 1e7, allow_nan=False), min_size=13, max_size=13),
)
def test_every_controller_stays_within_the_valve_limits(model: str, name: str, case: Case, x: list[float]) -> None:
    lay = layout_for(model)
    state = np.array(x[: lay.size])
    out = CTRL[(model, name, case)].compute(0.0, state)
    lim = hyd.area_limits(P[model])
    assert out.shape == (2,)
    assert np.all(out >= lim[:, 0]) and np.all(out <= lim[:, 1])


def lumped_state(v_a: float, v_s: float, v_u: float) -> np.ndarray:
    x = np.zeros(10)
    x[3:6] = (v_a, v_s, v_u)
    return x


def test_on_off_skyhook_and_groundhook_logic() -> None:
    p = P["lumped"]
    lim = hyd.area_limits(p)
    sky, ground = OnOffSkyhook(p), OnOffGroundhook(p)
    # sprung mass moving up faster than the axle: skyhook damps the suspension hard
    x = lumped_state(0.0, 0.2, 0.1)
    assert sky.compute(0, x)[1] == lim[1, 0]
    assert ground.compute(0, x)[1] == lim[1, 1]  # -v_u * v_rel < 0: groundhook stays soft
    # sprung mass up, axle rising faster: skyhook soft, groundhook hard
    x = lumped_state(0.0, 0.1, 0.3)
    assert sky.compute(0, x)[1] == lim[1, 1]
    assert ground.compute(0, x)[1] == lim[1, 0]


def test_clipped_skyhook_force_matches_the_skyhook_demand() -> None:
    p = P["lumped"]
    ctrl = ClippedSkyhook(p, c_sky=(300.0, 800.0))
    x = lumped_state(0.05, 0.1, 0.02)  # seat v_rel = -0.05 < 0 with v_up > 0: not dissipative
    out = ctrl.compute(0, x)
    assert out[0] == hyd.area_limits(p)[0, 1]
    v_rel, v_up = 0.08, 0.1
    kq = hyd.quadratic_coefficient(p.sava_suspension, p.fluid, out[1])
    lim = hyd.area_limits(p)[1]
    if lim[0] < out[1] < lim[1]:
        assert kq * v_rel**2 == pytest.approx(800.0 * v_up, rel=1e-12)
    with pytest.raises(ControlError):
        ClippedSkyhook(p, c_sky=(0.0, 1.0))


def test_unknown_controller_lists_the_valid_ones() -> None:
    with pytest.raises(ControlError, match="lyapunov"):
        make_controller("pid", P["lumped"])


def test_passive_case_is_fixed_whatever_the_controller() -> None:
    for name in CONTROLLERS:
        c = make_controller(name, P["lumped"], Case.PASSIVE)
        np.testing.assert_array_equal(c.compute(0.0, np.ones(10)), hyd.passive_areas(P["lumped"]))


def test_non_finite_state_is_refused_by_every_controller() -> None:
    for name in set(CONTROLLERS) - {"passive"}:
        x = np.zeros(10)
        x[3] = np.nan
        with pytest.raises(ControlError, match="finite"):
            CTRL[("lumped", name, Case.BOTH)].compute(0.0, x)
