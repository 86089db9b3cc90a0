"""Fit one model, no special cases (:func:`fit_model`): a global stage, then a gradient local stage.

Global stages (``FitSettings.global_``):

* ``"multistart"`` (default): low-discrepancy (scrambled Halton) starts in the start box
  (:mod:`fit.starts`), each polished by the local algorithm; every start's optimum is
  recorded, so the report says how many reached the best one. This is MLSL's idea
  without its clustering, and lets the tests check that many starts agree.
* any nlopt global algorithm by name: ``"GN_MLSL_LDS"`` (uses the local algorithm
  inside), ``"GN_DIRECT_L"``, ``"GN_CRS2_LM"``, ``"GN_ISRES"``, ``"GN_ESCH"``, followed by
  one local polish from its best point.
* ``"none"``: one local run from the middle of the start box.

A model with optional terms (two-lobe-streak's yarn streaks) fits its nested smaller model
first from each start and switches the terms on from there (:func:`_start_run`).
After each local run the model may offer restarts (:meth:`fit.models.Model.restarts`:
an asymmetry stuck at its bound, a lobe switched off through τ, lobes the wrong way
round); the lower of the runs is kept. For patch-averaged data (Klems) the global stage
runs on patch centres, the polish on coarse patch averages and only a last local run on the
full patch averages (:func:`_optimise_patch_averaged`).

The local algorithms and the optimiser plumbing are in :mod:`fit.optimizer`.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import replace

import numpy as np

from fit.checks import check_sweep
from fit.identifiability import analyse, correlation, covariance
from fit.metrics import metrics
from fit.models import Model
from fit.objective import Objective, ObjectiveOptions
from fit.optimizer import (FitSettings, OptimizerRun, TrackedObjective, global_optimizer, local_optimizer,
                           run_optimizer, status_message)
from fit.prediction import evaluation_points, predict_points
from fit.result import FitResult
from fit.starts import data_scale, start_box, start_points
from fit.sweep_data import SweepData

SAME_OPTIMUM_RTOL = 1e-6
"""Starts whose final loss is within this relative distance of the best count as reaching
the same optimum (parameters along a flat direction,
e.g. an amplitude at its lower bound, may still differ: the identifiability report says so)."""

COARSE_BEYOND_DEG = 20.0
"""Patch-averaged data: during the search, points farther than this from the peak are
evaluated at patch centres (:func:`fit.prediction.evaluation_points`): far from the peak a
model varies little across a patch, so the centre stands in for the average at a small
fraction of the quadrature nodes."""

FINAL_FTOL_REL = 1e-7
"""Stopping tolerance of the last run on the full patch averages: that run starts close to
the optimum, and a tighter stop multiplies its (expensive) evaluations for a change in the
loss far below what the parameters' standard errors resolve."""


def _polish(objective: Objective, local, run: OptimizerRun, rounds: int = 3) -> OptimizerRun:
    """Try the model's restarts from a local optimum, again from any better one found (up to
    ``rounds`` times); keep whichever run ends lowest."""
    lower, upper = objective.internal_bounds()
    for _ in range(rounds):
        improved = False
        for params in objective.model.restarts(objective.params_of(run.x)):
            x0 = np.clip(objective.x_free(params), lower, upper)
            other = run_optimizer(local, TrackedObjective(objective), x0)
            if other.loss < run.loss * (1.0 - SAME_OPTIMUM_RTOL):
                run, improved = other, True
        if not improved:
            break
    return run


def _start_run(objective: Objective, settings: FitSettings, local, x0) -> OptimizerRun:
    """One start's local run with the model's restarts (:func:`_polish`).

    A model with optional terms (:attr:`fit.models.Model.optional_terms`, e.g.
    two-lobe-streak's yarn streaks) first fits its nested model from ``x0`` (terms off,
    their shapes held at the start's values) and starts the whole model from there with
    the terms switched on: started at once, such terms take over a lobe's role or switch
    themselves off from most starts, and the nested fit is also cheaper per evaluation.
    """
    model = objective.model
    if model.optional_terms:
        params0 = objective.params_of(x0)
        held = {n: v for n, v in model.nested_fixed(params0).items() if n not in objective.fixed}
        nested = Objective(model, objective.data, {**objective.fixed, **held}, objective.options,
                           objective.subset, points=objective.points)
        lo_n, hi_n = nested.internal_bounds()
        nested_run = run_optimizer(local_optimizer(settings, lo_n, hi_n), TrackedObjective(nested),
                                   nested.x_free(params0))
        objective.evaluations += nested.evaluations
        lower, upper = objective.internal_bounds()
        x0 = np.clip(objective.x_free(model.switch_on(nested.params_of(nested_run.x))), lower, upper)
    return _polish(objective, local, run_optimizer(local, TrackedObjective(objective), x0))


def _optimise(objective: Objective, settings: FitSettings, scale: float) -> tuple[OptimizerRun, bool, dict]:
    """Global + local stages: (the best run, whether the fit converged, info for the fit record).

    The fit converged when a run that stopped at a tolerance reached the best optimum (a
    start that failed at the optimum, in a line search, still converged if another reached
    it cleanly); the returned run then carries the status of the lowest such run.
    """
    lower, upper = objective.internal_bounds()
    local = local_optimizer(settings, lower, upper)
    runs = []
    if settings.global_ == "none":
        lo, hi = start_box(objective, scale)
        runs.append(run_optimizer(local, TrackedObjective(objective), 0.5 * (lo + hi)))
    elif settings.global_ == "multistart":
        for x0 in start_points(objective, scale, settings.starts, settings.seed):
            runs.append(_start_run(objective, settings, local, x0))
    else:
        lo, hi = start_box(objective, scale)
        found = run_optimizer(global_optimizer(settings, lower, upper, local), TrackedObjective(objective),
                              0.5 * (lo + hi))
        runs.append(_polish(objective, local, run_optimizer(local, TrackedObjective(objective), found.x)))
    losses = np.array([r.loss for r in runs])
    best = runs[int(np.argmin(losses))]
    at_best = losses - best.loss <= SAME_OPTIMUM_RTOL * max(abs(best.loss), 1.0)
    clean = [r for r, at in zip(runs, at_best) if at and r.converged]
    success = bool(clean)
    if success and not best.converged:
        best = replace(best, status=min(clean, key=lambda r: r.loss).status)
    info = {
        "starts": len(runs) if settings.global_ == "multistart" else 1,
        "starts_at_best": int(at_best.sum()),
        "start_losses": [float(x) for x in losses] if len(runs) > 1 else None,
    }
    return best, success, info


def coarse_objective(objective: Objective) -> Objective:
    """The same objective with far-from-peak points at their patch centres (for the search)."""
    return Objective(objective.model, objective.data, objective.fixed, objective.options, objective.subset,
                     points=evaluation_points(objective.data, COARSE_BEYOND_DEG))


def _optimise_patch_averaged(objective: Objective, settings: FitSettings,
                             scale: float) -> tuple[OptimizerRun, bool, dict]:
    """Patch-averaged data in three stages of rising cost per evaluation: the global stage on
    patch centres (one node per point), a local polish with restarts on the coarse averages
    (:data:`COARSE_BEYOND_DEG`), and a last local run on the full patch averages, whose
    stop decides whether the fit converged."""
    centres = replace(objective.data, outgoing_quadrature=None, quadrature_weights=None,
                      incident_quadrature=None, incident_weights=None)
    cheap = Objective(objective.model, centres, objective.fixed, objective.options)
    found, _, info = _optimise(cheap, settings, scale)
    lower, upper = objective.internal_bounds()
    coarse = coarse_objective(objective)
    local = local_optimizer(settings, lower, upper)
    polished = _polish(coarse, local, run_optimizer(local, TrackedObjective(coarse), found.x))
    final = local_optimizer(replace(settings, ftol_rel=max(settings.ftol_rel, FINAL_FTOL_REL)), lower, upper)
    best = run_optimizer(final, TrackedObjective(objective), polished.x)
    info.update(stages="global stage on patch centres, local polish on coarse patch averages "
                       f"(centres beyond {COARSE_BEYOND_DEG:g}° of the peak), last local run on patch averages",
                evaluations_patch_centres=cheap.evaluations, evaluations_coarse=coarse.evaluations)
    return best, best.converged, info


def fit_model(data: SweepData, model: Model, *, fixed: dict | None = None,
              options: ObjectiveOptions | None = None, settings: FitSettings | None = None,
              name: str | None = None, fixed_sources: dict | None = None) -> FitResult:
    """Fit one model with some parameters fixed; no special cases (see :func:`fit.fitting.fit_sweep`).

    Parameters
    ----------
    data : SweepData
    model : Model
    fixed : dict name -> physical value, optional
    options : ObjectiveOptions, optional
    settings : FitSettings, optional
    name : str, optional
        Name the result reports (defaults to ``model.name``).
    fixed_sources : dict name -> str, optional
        Where each fixed value came from (reported).

    Returns
    -------
    FitResult
        Warns (RuntimeWarning) when the fit did not converge (``success`` False; ``message`` says why).
    """
    options = options or ObjectiveOptions()
    settings = settings or FitSettings()
    fixed = dict(fixed or {})
    check_sweep(data, model, options)
    t0 = time.perf_counter()
    objective = Objective(model, data, fixed, options)
    scale = data_scale(data)
    if objective.points.weights is None:
        best, success, info = _optimise(objective, settings, scale)
    else:
        best, success, info = _optimise_patch_averaged(objective, settings, scale)
    params = model.canonical(objective.params_of(best.x))
    r, jr = objective.residuals(params)
    cov, err_free, s2 = covariance(jr, r)
    stderr = np.full(len(params), np.nan)
    stderr[objective.free] = err_free
    ident = analyse(jr, objective.free_parameters, params[objective.free])
    pred, _ = predict_points(model, params, objective.points)
    info.update(
        algorithm={"global": settings.global_, "local": settings.local},
        loss=best.loss,
        reduced_chi2=s2,
        evaluations=objective.evaluations,
        seconds=round(time.perf_counter() - t0, 4),
        objective={"space": "log10", "weights": "stderr (delta method)" if data.stderr is not None else "uniform",
                   "sigma_floor_log10": options.sigma_floor, "robust": options.robust,
                   "censored_points": int(objective.censored.sum() + objective.floored.sum())},
        seed=settings.seed,
    )
    message = status_message(best.status, success)
    if not success:
        warnings.warn(f"{model.name}: {message} (status {best.status})", RuntimeWarning, stacklevel=2)
    return FitResult(
        name=name or model.name, model=model, params=params, stderr=stderr,
        fixed={n: (fixed_sources or {}).get(n, "fixed") for n in fixed},
        free_names=tuple(p.name for p in objective.free_parameters),
        correlation=correlation(cov), metrics=metrics(pred, data, options),
        identifiability=ident, fit_info=info, side=data.side, source=data.source,
        success=success, status=best.status, message=message,
    )
