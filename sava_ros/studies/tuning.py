"""Automatic tuning of the Lyapunov design weights (the paper's 'heuristic iterative procedure').

The paper picks P, derives Q and judges q_7, q_8 on a step and a random input, by hand, until the
performance is acceptable. Here the diagonal weights W of ``A^T Q + Q A = -W`` (scaled coordinates, see
:mod:`sava_ros.control.lyapunov`) are searched by differential evolution over log10(w) to minimise

    J = mean over roads (swell, white-noise) and cases (2, 3, 4) of
        (peak + RMS seat acceleration) / (2 x passive)
        + RATTLE_PENALTY * max(0, stroke usage - 1)              for either SAVA
        + TIRE_PENALTY   * max(0, tyre-force RMS / passive - 1 - TIRE_MARGIN)

i.e. minimise seat acceleration while keeping the rattle space within the strokes and the tyre-force
variation no worse than passive by TIRE_MARGIN. One Q serves all cases, as in the paper (§4).
"""

from __future__ import annotations

import datetime as _dt
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize

from sava_ros.analysis.sensitivity import MapLike
from sava_ros.control.base import Case, FixedValves
from sava_ros.control.lyapunov import LyapunovBistate, LyapunovGains
from sava_ros.models.layout import layout_for
from sava_ros.models.params import PlantParams
from sava_ros.road import make_road
from sava_ros.sim.simulate import simulate
from sava_ros.studies.settings import TuneSettings as TuneSettings  # re-exported: the settings of tune()

#: Allowed tyre-force RMS increase over passive before the penalty starts (handling must not suffer).
TIRE_MARGIN = 0.05
TIRE_PENALTY = 10.0
RATTLE_PENALTY = 10.0
#: Search box of log10 of each weight.
LOG_BOUNDS = (-4.0, 4.0)
TUNE_CASES = (Case.SEAT, Case.SUSPENSION, Case.BOTH)


def _metrics(r: Any) -> tuple[float, float, float, float]:
    a = r.seat_acceleration
    return (
        float(np.max(np.abs(a))),
        float(np.sqrt(np.mean(a**2))),
        float(np.sqrt(np.mean(r["F_tire"] ** 2))),
        max(r.stroke_usage()),
    )


def objective_function(params: PlantParams, settings: TuneSettings) -> Callable[[np.ndarray], float]:
    """J(log10 w) for ``params.model`` (see the module doc)."""
    roads = [
        (make_road("swell", speed_kmh=settings.speed_kmh, duration=settings.swell_duration), settings.swell_duration),
        (
            make_road(
                "white-noise", speed_kmh=settings.speed_kmh, duration=settings.noise_duration, seed=settings.seed
            ),
            settings.noise_duration,
        ),
    ]
    passive = [_metrics(simulate(params, rd, FixedValves(params), duration=T)) for rd, T in roads]

    def J(logw: np.ndarray) -> float:
        total = 0.0
        for case in TUNE_CASES:
            ctrl = LyapunovBistate(params, case, weights=10.0 ** np.asarray(logw))
            for (rd, T), (pk0, rms0, tire0, _) in zip(roads, passive, strict=True):
                pk, rms, tire, usage = _metrics(simulate(params, rd, ctrl, duration=T))
                total += 0.5 * (pk / pk0 + rms / rms0)
                total += RATTLE_PENALTY * max(0.0, usage - 1.0)
                total += TIRE_PENALTY * max(0.0, tire / tire0 - 1.0 - TIRE_MARGIN)
        return total / (len(TUNE_CASES) * len(roads))

    return J


def code_revision() -> str:
    """Commit and commit date of the code that produced the gains, or 'unknown' outside a checkout."""
    try:
        out = subprocess.run(
            ["git", "log", "-1", "--format=%h %cI"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
            timeout=10,
            check=True,
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _generation_callback(model: str, report: Callable[[str, float], None]) -> Callable[[Any], None]:
    """A differential_evolution callback reporting ``(model, best J)``; scipy passes the intermediate
    result object only to a callback whose single parameter has this name."""

    def callback(intermediate_result: scipy.optimize.OptimizeResult) -> None:
        report(model, float(intermediate_result.fun))

    return callback


def tune(
    models: tuple[str, ...] = ("lumped", "iso"),
    settings: TuneSettings | None = None,
    *,
    base: PlantParams | None = None,
    progress: Callable[[str], None] | None = None,
    on_generation: Callable[[str, float], None] | None = None,
    workers: MapLike | None = None,
) -> LyapunovGains:
    """Tuned weights for each model, with provenance (objective, roads, seed, code revision).

    ``workers`` (a map such as the study engine's) evaluates each generation in parallel; the population
    is then updated once per generation ('deferred', which scipy requires for parallel evaluation), so the
    result depends on the seed alone, not on the map or the number of workers. ``on_generation(model, J)``
    is called after each generation with the best objective so far (the CLI's progress bar)."""
    settings = settings or TuneSettings()
    weights: dict[str, tuple[float, ...]] = {}
    scores: dict[str, dict[str, float]] = {}
    for model in models:
        params = (base or PlantParams()).replace(model=layout_for(model).kind)
        J = objective_function(params, settings)
        n = layout_for(model).n_paper
        start = J(np.zeros(n))

        res = scipy.optimize.differential_evolution(
            J,
            [LOG_BOUNDS] * n,
            seed=settings.seed,
            maxiter=settings.maxiter,
            popsize=settings.popsize,
            polish=False,
            tol=1e-4,
            init="sobol",
            x0=np.zeros(n),
            callback=None if on_generation is None else _generation_callback(model, on_generation),
            **({} if workers is None else {"workers": workers, "updating": "deferred"}),
        )
        weights[model] = tuple(float(f"{w:.6g}") for w in 10.0**res.x)
        scores[model] = {
            "objective_unit_weights": round(float(start), 4),
            "objective_tuned": round(float(res.fun), 4),
            "evaluations": int(res.nfev),
        }
        if progress:
            progress(f"{model}: J {start:.4f} (unit weights) -> {res.fun:.4f} in {res.nfev} evaluations")
    provenance = {
        "method": "scipy.optimize.differential_evolution over log10 of the diagonal weights W in "
        f"A^T Q + Q A = -W (scaled coordinates), bounds {list(LOG_BOUNDS)}, "
        f"maxiter {settings.maxiter}, popsize {settings.popsize}, "
        f"{'deferred (parallel)' if workers is not None else 'immediate'} updating",
        "objective": "mean over roads (swell, white-noise) and cases 2-4 of (peak + RMS seat acceleration) "
        f"/ (2 x passive) + {RATTLE_PENALTY} x rattle-space excess + {TIRE_PENALTY} x tyre-force RMS "
        f"increase beyond {TIRE_MARGIN:.0%} of passive",
        "roads": {
            "swell": {"speed_kmh": settings.speed_kmh, "duration_s": settings.swell_duration},
            "white-noise": {"duration_s": settings.noise_duration, "seed": settings.seed},
        },
        "seed": settings.seed,
        "scores": scores,
        "code_revision": code_revision(),
        "tuned_on": _dt.date.today().isoformat(),
    }
    return LyapunovGains(weights=weights, provenance=provenance)
