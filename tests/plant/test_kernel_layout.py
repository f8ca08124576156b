"""The compiled kernels address states by literal indices (numba freezes module globals into its cache,
so they are not computed from the layout at import); this test ties every one of them to the layout."""

from __future__ import annotations

import pytest

from sava_ros.models.layout import ISO, LUMPED, StateLayout
from sava_ros.plant import kernels as K

LUMPED_NAMES = {
    "L_XA": "x_a",
    "L_XS": "x_s",
    "L_XU": "x_u",
    "L_VA": "v_a",
    "L_VS": "v_s",
    "L_VU": "v_u",
    "L_P1": "dP1",
    "L_P2": "dP2",
    "L_A1": "Av1",
    "L_A2": "Av2",
}
ISO_NAMES = {
    "I_XH": "x_h",
    "I_XB": "x_b",
    "I_XA": "x_a",
    "I_XS": "x_s",
    "I_XU": "x_u",
    "I_VH": "v_h",
    "I_VB": "v_b",
    "I_VS": "v_s",
    "I_VU": "v_u",
    "I_P1": "dP1",
    "I_P2": "dP2",
    "I_A1": "Av1",
    "I_A2": "Av2",
}


@pytest.mark.parametrize(("layout", "names", "prefix"), [(LUMPED, LUMPED_NAMES, "L_"), (ISO, ISO_NAMES, "I_")])
def test_kernel_state_indices_equal_the_layout(layout: StateLayout, names: dict[str, str], prefix: str) -> None:
    constants = {k for k in vars(K) if k.startswith(prefix) and k[len(prefix) :].isupper()}
    assert constants == set(names), "a kernel index without a layout name (or the reverse)"
    for const, state in names.items():
        assert getattr(K, const) == layout.index(state), const
    assert len(names) == layout.size  # every state has its kernel index


def test_body_order_of_the_kinematics_kernel_is_the_layout_order() -> None:
    # body_kinematics writes pos/vel/acc in this order; StateLayout.bodies must list the bodies the same way
    assert LUMPED.body_names == ("seat", "sprung", "unsprung")
    assert ISO.body_names == ("human_upper", "human_lower", "seat", "sprung", "unsprung")
    for layout in (LUMPED, ISO):
        for body, ip, _iv in layout.bodies:
            assert layout.names[ip].startswith("x_"), body
