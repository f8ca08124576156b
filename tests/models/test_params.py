from __future__ import annotations

import dataclasses

import pytest

from sava_ros.errors import ConfigFileError, ParameterError, SavaError
from sava_ros.models import sava as hyd
from sava_ros.models.params import (
    PlantParams,
    SavaParams,
    SeatParams,
    VehicleParams,
    load_params,
    save_params,
)


@pytest.mark.parametrize(
    ("cls", "field", "value"),
    [
        (VehicleParams, "m_s", -1.0),
        (VehicleParams, "k_u", 0.0),
        (SeatParams, "m_a", float("nan")),
        (SavaParams, "C_d", 1.5),
        (SavaParams, "A_vmin_ratio", 1.0),
    ],
)
def test_bad_value_names_the_field(cls: type, field: str, value: float) -> None:
    with pytest.raises(ParameterError) as info:
        cls(**{field: value})
    assert info.value.field == f"{cls.__name__}.{field}"
    assert field in str(info.value)
    assert isinstance(info.value, ValueError) and isinstance(info.value, SavaError)


def test_defaults_are_the_paper_values() -> None:
    p = PlantParams()
    assert (p.vehicle.k_u, p.vehicle.k_s, p.seat.k_a, p.seat.c_a) == (300_000.0, 25_000.0, 23_424.8, 350.0)
    assert (p.vehicle.m_u, p.vehicle.m_s, p.seat.m_a) == (60.0, 270.0, 54.5)
    assert (p.human.m_h, p.human.k_h, p.human.c_h, p.human.m_b, p.human.k_b, p.human.c_b) == (
        7.0,
        24_000.0,
        190.0,
        47.0,
        68_000.0,
        1_540.0,
    )
    assert (p.sava_seat.A_p, p.sava_seat.stroke, p.sava_seat.A_vmax) == (6.95e-4, 0.0381, 0.9048e-5)
    assert (p.sava_suspension.A_p, p.sava_suspension.stroke, p.sava_suspension.A_vmax) == (1.2e-3, 0.0762, 1.8096e-5)
    assert p.sava_seat.C_d == p.sava_suspension.C_d == 0.842


def test_yaml_round_trip(tmp_path) -> None:
    p = PlantParams.default("iso").replace(seat=dataclasses.replace(SeatParams(), c_a=400.0))
    path = tmp_path / "p.yaml"
    save_params(p, path)
    assert load_params(path) == p


def test_yaml_subset_and_errors(tmp_path) -> None:
    good = tmp_path / "good.yaml"
    good.write_text("model: iso\nvehicle:\n  m_s: 300\n")
    p = load_params(good)
    assert p.vehicle.m_s == 300.0 and p.model.value == "iso" and p.vehicle.m_u == 60.0
    bad_key = tmp_path / "k.yaml"
    bad_key.write_text("vehicle:\n  mass: 300\n")
    with pytest.raises(ConfigFileError, match=r"vehicle\.mass"):
        load_params(bad_key)
    bad_val = tmp_path / "v.yaml"
    bad_val.write_text("vehicle:\n  m_s: -3\n")
    with pytest.raises(ParameterError, match="m_s"):
        load_params(bad_val)
    bad_type = tmp_path / "t.yaml"
    bad_type.write_text("vehicle:\n  m_s: heavy\n")
    with pytest.raises(ParameterError, match=r"vehicle\.m_s"):
        load_params(bad_type)
    with pytest.raises(ConfigFileError, match="not found"):
        load_params(tmp_path / "missing.yaml")
    broken = tmp_path / "b.yaml"
    broken.write_text("vehicle: [1, 2\n")
    with pytest.raises(ConfigFileError, match="not valid YAML"):
        load_params(broken)


def test_passive_opening_outside_valve_range_is_refused() -> None:
    # A 500 % damping target needs an opening far below A_vmin.
    p = PlantParams().replace(sava_seat=dataclasses.replace(SavaParams(), target_damping_ratio=1.9, A_vmin_ratio=0.9))
    with pytest.raises(ParameterError, match="sava_seat"):
        hyd.passive_areas(p)
