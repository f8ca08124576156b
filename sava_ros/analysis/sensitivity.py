"""Sensitivity of Tables 2-9 to what the paper does not give: fluid, valve, chamber, swell, valve speed.

Each :class:`Variant` changes one assumption of ``docs/model.md`` (or of the swell, whose Fig. 4 is
missing) and re-runs the paper's grid with the Lyapunov controller. The report uses the spread of each
table cell over the variants to say whether a difference from the paper can come from those omissions.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

from sava_ros.analysis.experiments import (
    CONTROLLED_CASES,
    MODELS,
    PAPER_CONTROLLER,
    ExperimentConfig,
    RunKey,
    run_experiments,
    run_key,
)
from sava_ros.analysis.metrics import compute_table
from sava_ros.analysis.paper import TABLES, Road
from sava_ros.control.base import Case
from sava_ros.errors import SavaError
from sava_ros.models.params import PlantParams

ParamsChange = Callable[[PlantParams], PlantParams]
#: A drop-in for the built-in ``map(fn, items)``: results in the order of ``items``.
MapLike = Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]]


def _identity(p: PlantParams) -> PlantParams:
    return p


def _fluid(**changes: float) -> ParamsChange:
    return lambda p: p.replace(fluid=dataclasses.replace(p.fluid, **changes))


def _both_savas(**changes: float) -> ParamsChange:
    return lambda p: p.replace(
        sava_seat=dataclasses.replace(p.sava_seat, **changes),
        sava_suspension=dataclasses.replace(p.sava_suspension, **changes),
    )


def _chambers(factor: float) -> ParamsChange:
    def change(p: PlantParams) -> PlantParams:
        return p.replace(
            **{
                name: dataclasses.replace(sv, V1=sv.V1 * factor, V2=sv.V2 * factor)
                for name, sv in (("sava_seat", p.sava_seat), ("sava_suspension", p.sava_suspension))
            }
        )

    return change


def _integration(**changes: Any) -> ParamsChange:
    return lambda p: p.replace(integration=dataclasses.replace(p.integration, **changes))


@dataclass(frozen=True)
class Variant:
    """One changed assumption; ``roads`` are the roads it can affect (the swell shape only the swell)."""

    name: str
    parameter: str
    value: str
    change: ParamsChange = _identity
    swell_options: tuple[tuple[str, float], ...] = ()
    roads: tuple[Road, ...] = (Road.SWELL, Road.WHITE_NOISE)
    seed_offset: int = 0
    """Added to the white-noise seed: a different realisation of the same road, to show the
    statistical spread of the transfer tables."""


VARIANTS: tuple[Variant, ...] = (
    Variant("beta/2", "FluidParams.beta", "0.5e9 Pa", _fluid(beta=0.5e9)),
    Variant("beta*2", "FluidParams.beta", "2e9 Pa", _fluid(beta=2.0e9)),
    Variant("rho 800", "FluidParams.rho", "800 kg/m^3", _fluid(rho=800.0)),
    Variant("rho 950", "FluidParams.rho", "950 kg/m^3", _fluid(rho=950.0)),
    Variant("Avmin 0.2", "SavaParams.A_vmin_ratio", "0.2", _both_savas(A_vmin_ratio=0.2)),
    Variant("Avmin 0.5", "SavaParams.A_vmin_ratio", "0.5", _both_savas(A_vmin_ratio=0.5)),
    Variant("V/2", "SavaParams.V1, V2", "x0.5", _chambers(0.5)),
    Variant("V*2", "SavaParams.V1, V2", "x2", _chambers(2.0)),
    Variant(
        "V0 0.05", "IntegrationParams.linearisation_velocity", "0.05 m/s", _integration(linearisation_velocity=0.05)
    ),
    Variant("V0 0.2", "IntegrationParams.linearisation_velocity", "0.2 m/s", _integration(linearisation_velocity=0.2)),
    Variant(
        "valve lag 5 ms",
        "IntegrationParams.valve_lag_s",
        "5 ms (limits the switching rate)",
        _integration(valve_lag_s=0.005),
    ),
    Variant(
        "control 200 Hz",
        "IntegrationParams.control_rate_hz",
        "200 Hz (at most 200 switches/s)",
        _integration(control_rate_hz=200.0, substeps=50),
    ),
    Variant("swell h 2 cm", "RideSwell.height", "0.02 m", swell_options=(("height", 0.02),), roads=(Road.SWELL,)),
    Variant("swell h 8 cm", "RideSwell.height", "0.08 m", swell_options=(("height", 0.08),), roads=(Road.SWELL,)),
    Variant("swell L 2.5 m", "RideSwell.length", "2.5 m", swell_options=(("length", 2.5),), roads=(Road.SWELL,)),
    Variant("swell L 10 m", "RideSwell.length", "10 m", swell_options=(("length", 10.0),), roads=(Road.SWELL,)),
    Variant("seed+1", "white-noise seed", "seed + 1 (another realisation)", roads=(Road.WHITE_NOISE,), seed_offset=1),
)
#: The variant that measures seed-to-seed spread, not an omitted parameter.
SEED_VARIANT = "seed+1"


@dataclass(frozen=True)
class SensitivityResult:
    """Tables of one variant: table number -> case number -> (peak %, RMS %); or why it could not run."""

    variant: Variant
    tables: dict[int, dict[int, tuple[float, float]]] = field(default_factory=dict)
    max_stroke_usage: float = 0.0
    error: str | None = None


def variant_keys(variant: Variant) -> list[RunKey]:
    return [
        run_key(m, r, PAPER_CONTROLLER, c)
        for m in MODELS
        for r in variant.roads
        for c in (Case.PASSIVE, *CONTROLLED_CASES)
    ]


def run_variant(
    variant: Variant, config: ExperimentConfig, on_run: Callable[[RunKey], None] | None = None
) -> SensitivityResult:
    """The paper's grid under ``variant`` (same durations and seed as ``config``).

    An infeasible variant (e.g. the passive opening falls outside [A_vmin, A_vmax]) is reported with the
    core's error message instead of raising."""
    cfg = dataclasses.replace(
        config,
        controllers=(PAPER_CONTROLLER,),
        seed=config.seed + variant.seed_offset,
        swell_options=(*config.swell_options, *variant.swell_options),
    )
    keys = variant_keys(variant)
    done: list[RunKey] = []

    def ran(key: RunKey) -> None:
        done.append(key)
        if on_run is not None:
            on_run(key)

    try:
        res = run_experiments(cfg, keys, params=lambda m: variant.change(PlantParams.default(m)), on_run=ran)
    except SavaError as err:
        for key in keys[len(done) :]:  # keep a progress bar's count right
            if on_run is not None:
                on_run(key)
        return SensitivityResult(variant, error=str(err))
    tables = {
        spec.number: compute_table(spec, res.cases(spec.model, spec.road), cfg.metrics).reductions()
        for spec in TABLES
        if spec.road in variant.roads
    }
    usage = max(max(r.stroke_usage()) for r in res.runs.values())
    return SensitivityResult(variant, tables=tables, max_stroke_usage=usage)


def run_sensitivity(
    config: ExperimentConfig,
    variants: Sequence[Variant] = VARIANTS,
    on_run: Callable[[RunKey], None] | None = None,
    *,
    map_: MapLike = map,
) -> list[SensitivityResult]:
    """Every variant, one task each through ``map_`` (the built-in ``map``, or a cluster's map: the studies
    engine passes its own, which this layer must not import). ``on_run`` is called for each run of a
    variant once the variant is back, so a progress bar counts runs whichever map ran them."""
    results = []
    for variant, result in zip(variants, map_(partial(run_variant, config=config), variants), strict=True):
        for key in variant_keys(variant):
            if on_run is not None:
                on_run(key)
        results.append(result)
    return results


def count_runs(variants: Sequence[Variant] = VARIANTS) -> int:
    return sum(len(variant_keys(v)) for v in variants)
