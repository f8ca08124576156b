"""The controller interface and the compiled-law base class every built-in controller uses."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from sava_ros.control import laws as L
from sava_ros.control.case import Case as Case  # re-exported: the controllers' home
from sava_ros.control.case import parse_case as parse_case
from sava_ros.errors import ControlError
from sava_ros.models import sava as hyd
from sava_ros.models.layout import ModelKind, layout_for
from sava_ros.models.params import PlantParams
from sava_ros.plant.step import body_velocities, pack


@runtime_checkable
class Controller(Protocol):
    """State in, two valve areas [m^2] (seat, suspension) out. Time is passed in, never read."""

    name: str

    def compute(self, t: float, x: np.ndarray) -> np.ndarray: ...

    def reset(self) -> None: ...


class LawController:
    """A controller evaluated by a compiled law of :mod:`sava_ros.control.laws`.

    ``gains`` is the packed vector; the offline simulator runs the same law in its compiled loop.
    """

    name = "law"
    law = L.LAW_FIXED

    def __init__(self, params: PlantParams, case: Case | str | int = Case.BOTH) -> None:
        self.params = params
        self.case = parse_case(case)
        self._p = pack(params)
        self._iso = params.model is ModelKind.ISO
        self.gains = self._pack_gains(self._extra_gains())
        self._vel = np.empty(3)
        self.layout_size = layout_for(params.model).n_paper

    def _extra_gains(self) -> np.ndarray:
        return np.zeros(0)

    def _pack_gains(self, extra: np.ndarray) -> np.ndarray:
        lim = hyd.area_limits(self.params)
        fixed = hyd.passive_areas(self.params)
        c1, c2 = self.case.controlled
        head = [self.law, float(c1), float(c2), fixed[0], fixed[1], lim[0, 0], lim[0, 1], lim[1, 0], lim[1, 1]]
        g = np.concatenate([np.array(head, dtype=float), np.asarray(extra, dtype=float)])
        g.setflags(write=False)
        return g

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        """Valve areas for state ``x``; a non-finite state is refused (these are full-state feedback laws:
        a NaN would silently turn every comparison false and pin the valves)."""
        x = np.asarray(x, dtype=float)
        n = self.layout_size
        if self.law != L.LAW_FIXED and (x.shape[0] < n or not np.all(np.isfinite(x[:n]))):
            raise ControlError(
                f"state must hold {n} finite values (the full state of the {self.params.model.value} "
                f"model); got {x[:n].tolist()}: a rig that measures only part of it needs an observer"
            )
        out = np.empty(2)
        body_velocities(x, self._p, self._iso, self._vel)
        L.evaluate_law(x, self._vel, self.gains, out)
        return out

    def reset(self) -> None:
        """Memoryless laws have nothing to reset."""


class FixedValves(LawController):
    """Both valves held at the passive opening: the passive design (case 1 whatever the case says)."""

    name = "passive"
    law = L.LAW_FIXED
