"""The result of a simulation: labelled time series, derived signals, CSV/NPZ export."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from sava_ros.errors import SavaError
from sava_ros.models import sava as hyd
from sava_ros.models.layout import ModelKind, StateLayout, layout_for
from sava_ros.models.params import PlantParams, from_dict, to_dict
from sava_ros.plant import kernels as K
from sava_ros.plant.step import pack

#: Units of the derived columns.
DERIVED_UNITS: dict[str, str] = {
    "t": "s",
    "x_d": "m",
    "v_d": "m/s",
    "cmd1": "m^2",
    "cmd2": "m^2",
    "a_h": "m/s^2",
    "a_b": "m/s^2",
    "a_a": "m/s^2",
    "a_s": "m/s^2",
    "a_u": "m/s^2",
    "v_a": "m/s",
    "stroke1": "m",
    "stroke2": "m",
    "vrel1": "m/s",
    "vrel2": "m/s",
    "F1": "N",
    "F2": "N",
    "Q1": "m^3/s",
    "Q2": "m^3/s",
    "F_tire": "N",
}


#: Column suffix of each body: a_<suffix> is its absolute acceleration.
BODY_SUFFIX: dict[str, str] = {"seat": "a", "sprung": "s", "unsprung": "u", "human_upper": "h", "human_lower": "b"}


@njit(cache=True)
def _derive(x: np.ndarray, xd: np.ndarray, p: np.ndarray, iso: bool, acc: np.ndarray, vel: np.ndarray) -> None:
    """Body velocities and accelerations of every row (the kernels' own force functions)."""
    nb = acc.shape[1]
    pos_k, vel_k, acc_k = np.empty(nb), np.empty(nb), np.empty(nb)
    for k in range(x.shape[0]):
        K.body_kinematics(x[k], xd[k], p, iso, pos_k, vel_k, acc_k)
        for j in range(nb):
            acc[k, j] = acc_k[j]
            vel[k, j] = vel_k[j]


@dataclass(frozen=True)
class SimResult:
    """Samples at the control instants t_k: ``x[k]`` is the state at t_k, ``cmd[k]`` the valve areas held
    over [t_k, t_k+1), ``road[k]`` = (x_d, x'_d) at t_k."""

    params: PlantParams
    t: np.ndarray  # (N,)
    x: np.ndarray  # (N, layout.size)
    cmd: np.ndarray  # (N, 2)
    road: np.ndarray  # (N, 2)
    meta: dict[str, Any] = field(default_factory=dict)
    measured: dict[str, np.ndarray] = field(default_factory=dict)
    """Derived columns a rig measured (``sava analyze`` of a rig bag: accelerations, strokes, stroke rates),
    which replace the ones the model derives from ``x``; empty for a simulation."""

    @property
    def layout(self) -> StateLayout:
        return layout_for(self.params.model)

    @cached_property
    def _derived(self) -> dict[str, np.ndarray]:
        lay = self.layout
        iso = self.params.model is ModelKind.ISO
        nb = len(lay.bodies)
        acc = np.zeros((len(self.t), nb))
        vel = np.zeros((len(self.t), nb))
        _derive(np.ascontiguousarray(self.x), np.ascontiguousarray(self.road[:, 0]), pack(self.params), iso, acc, vel)
        d: dict[str, np.ndarray] = {
            "t": self.t,
            "x_d": self.road[:, 0],
            "v_d": self.road[:, 1],
            "cmd1": self.cmd[:, 0],
            "cmd2": self.cmd[:, 1],
        }
        for j, body in enumerate(lay.body_names):
            d[f"a_{BODY_SUFFIX[body]}"] = acc[:, j]
        v = {b: vel[:, j] for j, b in enumerate(lay.body_names)}
        if iso:
            # the massless seat node: acceleration by central differences of Eq. (15)'s velocity
            d["v_a"] = v["seat"]
            d["a_a"] = np.gradient(v["seat"], self.t) if len(self.t) > 1 else np.zeros(len(self.t))
        xa, xs, xu = (self.x[:, lay.index(n)] for n in ("x_a", "x_s", "x_u"))
        d.update(stroke1=xa - xs, stroke2=xs - xu, vrel1=v["seat"] - v["sprung"], vrel2=v["sprung"] - v["unsprung"])
        for i, sv in enumerate(self.params.savas, start=1):
            dp = self.x[:, lay.index(f"dP{i}")]
            d[f"F{i}"] = sv.A_p * dp
            d[f"Q{i}"] = hyd.orifice_flow(dp, self.x[:, lay.index(f"Av{i}")], sv, self.params.fluid)
        d["F_tire"] = self.params.vehicle.k_u * (self.road[:, 0] - xu)
        unknown = set(self.measured) - set(d)
        if unknown:
            raise KeyError(f"measured columns {sorted(unknown)} are not derived columns of {lay.kind.value}")
        d.update(self.measured)
        return d

    def __getitem__(self, name: str) -> np.ndarray:
        """A column by name: any state name of the layout or a derived name (see DERIVED_UNITS)."""
        if name in self.layout.names:
            return self.x[:, self.layout.index(name)]
        try:
            return self._derived[name]
        except KeyError:
            raise KeyError(f"no column {name!r}; available: {', '.join(self.columns())}") from None

    def columns(self) -> list[str]:
        return ["t", *self.layout.names, *[c for c in self._derived if c != "t"]]

    def units(self, name: str) -> str:
        from sava_ros.models.layout import STATE_UNITS

        return STATE_UNITS.get(name) or DERIVED_UNITS[name]

    @property
    def seat_acceleration(self) -> np.ndarray:
        """The paper's seat acceleration: the occupant mass (TEST 1), the upper body (TEST 2, Fig. 12)."""
        return self["a_h"] if self.params.model is ModelKind.ISO else self["a_a"]

    def stroke_usage(self) -> tuple[float, float]:
        """Peak |stroke| / (stroke/2) of each SAVA: above 1 the rattle space is exceeded."""
        return tuple(
            float(np.max(np.abs(self[f"stroke{i}"])) / (sv.stroke / 2.0))  # type: ignore[return-value]
            for i, sv in enumerate(self.params.savas, start=1)
        )

    def to_csv(self, path: str | Path) -> Path:
        path = Path(path)
        names = self.columns()
        data = np.column_stack([self[c] for c in names])
        header = ",".join(f"{c} [{self.units(c)}]" for c in names)
        try:
            np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.10g")
        except OSError as err:
            raise SavaError(f"cannot write {path}: {err.strerror}; check the directory exists") from err
        return path

    def to_npz(self, path: str | Path) -> Path:
        path = Path(path)
        arrays: dict[str, Any] = {f"measured_{k}": v for k, v in self.measured.items()}
        arrays.update(
            t=self.t,
            x=self.x,
            cmd=self.cmd,
            road=self.road,
            params=json.dumps(to_dict(self.params)),
            meta=json.dumps(self.meta),
        )
        np.savez_compressed(path, **arrays)
        return path

    @classmethod
    def from_npz(cls, path: str | Path) -> SimResult:
        with np.load(path) as z:
            params = from_dict(PlantParams, json.loads(str(z["params"])))
            measured = {k.removeprefix("measured_"): z[k] for k in z.files if k.startswith("measured_")}
            meta = json.loads(str(z["meta"]))
            return cls(params=params, t=z["t"], x=z["x"], cmd=z["cmd"], road=z["road"], meta=meta, measured=measured)
