"""``--model auto``: the smallest model whose held-out error is not significantly worse than the best.

Each candidate is fitted to the whole sweep (multi-start), then cross-validated by
leaving out one light direction at a time (groups of them where there are more than
``MAX_FOLDS``, or ``MAX_FOLDS_PATCH_AVERAGED`` for patch-averaged data): the fit is
redone without that direction's points (one local run from the full-data optimum; for
patch-averaged data on the coarse averages of :func:`fit.model_fit.coarse_objective`) and
its log₁₀ error on them recorded (on the full patch averages).
With e_{m,f} the held-out mean squared log₁₀ error of model m on fold f and b the model
with the lowest mean, model m is *not significantly worse* when the mean paired
difference mean_f(e_m − e_b) is at most ``SE_RULE`` standard errors of that mean above
zero (or under ``REL_TOL`` of the best's error). Of those, the one with the fewest free
parameters wins (ties: lower BIC). Only *identified* candidates take part (best and winner):
those whose fit leaves at most ``MAX_WEAK_DIRECTIONS`` parameter combinations weakly or not
determined; the others are reported with their figures and the reason they were passed over.
BIC = m ln(RSS/m) + k ln m on the weighted residuals is recorded beside it.
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np

from fit.model_fit import COARSE_BEYOND_DEG, fit_model
from fit.models import get_model
from fit.objective import Objective, ObjectiveOptions, censored_points, log10_residual, usable_points
from fit.optimizer import FitSettings, TrackedObjective, local_optimizer, run_optimizer
from fit.prediction import evaluation_points, predict_points
from fit.result import FitResult
from fit.sweep_data import SweepData
from weave.errors import InputError

TRANSMISSION_CANDIDATES = ("two-lobe", "two-lobe-path", "two-lobe-aniso", "two-lobe-streak")
#: Worker processes that use this machine for ``auto`` (``weave-sim run``'s choice): one per CPU,
#: at most one per transmission candidate; the result does not depend on it.
MACHINE_WORKERS = max(1, min(len(TRANSMISSION_CANDIDATES), os.cpu_count() or 1))
REFLECTION_CANDIDATES = ("reflect-lobe",)
SE_RULE = 2.0
MAX_FOLDS = 48
"""At most this many cross-validation folds: one per light direction of an OGM-3 sweep."""
MAX_FOLDS_PATCH_AVERAGED = 12
"""Fewer folds for patch-averaged data, where each refit costs the quadrature's node count
times the evaluations: with a fold per light patch the cross-validation of a Klems file
would take far longer than the fits themselves, so the folds' refits also run on the
coarse patch averages."""
CV_MAX_EVAL = 200
"""Evaluation cap of each fold's refit (it starts at the full-data optimum, a few steps away)."""
MAX_WEAK_DIRECTIONS = 1
"""A candidate is eligible only if its fit leaves at most this many parameter combinations weakly
determined (one named trade-off, e.g. A_s·τ₀ in the thin-path limit, is reported and acceptable;
more means the model's extra structure is not supported by the data, however low its error)."""
REL_TOL = 0.02
"""A difference under this fraction of the best model's held-out mean squared error (half of
it in RMS) is never called significant: below what matters for a renderer, however small
its standard error."""


def weak_directions(result: FitResult) -> int:
    """Number of parameter combinations the fit leaves weakly determined or undetermined."""
    report = result.identifiability
    return len(report.get("weakly_determined", ())) + len(report.get("undetermined", ()))


def light_folds(data: SweepData, max_folds: int = MAX_FOLDS) -> list[np.ndarray]:
    """Boolean masks (n,): one per distinct light direction, or, where there are more than
    ``max_folds`` directions (Klems: 145 incident patches), ``max_folds`` groups of them dealt
    out round-robin in file order (so each group spans the incidence range)."""
    keys = np.round(data.incident, 6)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(np.argsort(first))  # rank of each direction in file order
    group = order % max_folds if len(first) > max_folds else order
    return [group[inverse] == k for k in range(group.max() + 1)]


def cross_validate(result: FitResult, data: SweepData, options: ObjectiveOptions,
                   settings: FitSettings, max_folds: int = MAX_FOLDS) -> np.ndarray:
    """Held-out mean squared log₁₀ error per light direction (folds,), refitting without each."""
    model = result.model
    use = usable_points(data, options) & ~censored_points(data)
    errors = []
    points = evaluation_points(data)  # one geometry for every fold
    # patch averages: refit on the coarse averages, judge on the full ones (as fit_model does)
    search = evaluation_points(data, COARSE_BEYOND_DEG) if points.weights is not None else points
    for fold in light_folds(data, max_folds):
        held = fold & use
        if not held.any():
            continue
        fixed = {n: v for n, v in model.unpack(result.params).items() if n in result.fixed}
        objective = Objective(model, data, fixed, options, subset=~fold, points=search)
        lower, upper = objective.internal_bounds()
        x0 = np.clip(objective.x_free(result.params), lower, upper)
        opt = local_optimizer(settings, lower, upper)
        opt.set_maxeval(min(settings.local_max_eval, CV_MAX_EVAL))
        refit = run_optimizer(opt, TrackedObjective(objective), x0)
        pred = predict_points(model, objective.params_of(refit.x), points)[0][held]
        d = log10_residual(pred, data.value[held])
        errors.append(float(np.mean(d * d)))
    return np.array(errors)


def bic(result: FitResult) -> float:
    """Bayesian information criterion of a fit from its weighted residual sum of squares."""
    m = result.metrics["points"]
    k = len(result.free_names)
    rss = 2.0 * result.fit_info["loss"]
    return float(m * np.log(max(rss, 1e-300) / m) + k * np.log(m))


def _fit_and_cross_validate(name: str, data: SweepData, options: ObjectiveOptions, settings: FitSettings,
                            folds: int) -> tuple[FitResult, np.ndarray, list]:
    """One candidate's fit and its held-out errors, with the warnings they raised (for a worker process)."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = fit_model(data, get_model(name), options=options, settings=settings)
        errors = cross_validate(result, data, options, settings, folds)
    return result, errors, [(str(w.message), w.category) for w in caught]


def _candidates_fitted(names, data, options, settings, folds, workers: int) -> dict:
    """{name: (FitResult, held-out errors)} of every candidate, in ``workers`` processes (1: here).

    The candidates are independent and each fit is deterministic, so the results are those of
    one process; the largest model goes first (it takes longest). Workers are fresh interpreters
    (``spawn``: the caller may hold Mitsuba's threads), each costing about a second to start.
    The warnings of each fit are raised again here, in candidate order.
    """
    import warnings

    if workers <= 1 or len(names) == 1:
        done = {n: _fit_and_cross_validate(n, data, options, settings, folds) for n in names}
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        largest_first = sorted(names, key=lambda n: -len(get_model(n).parameters))
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(names)), mp_context=context) as pool:
            futures = {n: pool.submit(_fit_and_cross_validate, n, data, options, settings, folds)
                       for n in largest_first}
            done = {n: futures[n].result() for n in names}
    for n in names:
        for message, category in done[n][2]:
            warnings.warn(message, category, stacklevel=3)
    return {n: done[n][:2] for n in names}


def select_model(data: SweepData, candidates=None, options: ObjectiveOptions | None = None,
                 settings: FitSettings | None = None, workers: int = 1) -> FitResult:
    """Fit every candidate, cross-validate, and return the chosen fit with all candidates' figures.

    Parameters
    ----------
    data : SweepData
    candidates : sequence of str, optional
        Model names; defaults to the transmission or reflection candidates for ``data.side``.
    options, settings : optional
        Objective and optimiser settings shared by all candidates.
    workers : int
        Processes fitting the candidates side by side (default 1: in this process); the result
        does not depend on it. On the 2-core machine 2 workers take a real draft's auto fit from
        about 11 s to about 7 s (bench/bench_real_drafts.py).

    Returns
    -------
    FitResult
        The winner, with ``candidates`` (each one's parameters count, log₁₀ RMS, held-out
        RMS, paired difference to the best and its standard error, BIC) and ``selection``.
    """
    options = options or ObjectiveOptions()
    settings = settings or FitSettings()
    names = tuple(candidates or (TRANSMISSION_CANDIDATES if data.side == "T" else REFLECTION_CANDIDATES))
    if "auto" in names or "paper" in names:
        raise InputError("auto candidates must be models with identifiable parameters (not auto or paper)",
                         section="--model")
    patch_averaged = data.outgoing_quadrature is not None or data.incident_quadrature is not None
    folds = MAX_FOLDS_PATCH_AVERAGED if patch_averaged else MAX_FOLDS
    if len(names) == 1:
        only = fit_model(data, get_model(names[0]), options=options, settings=settings)
        return replace(only, selection={"rule": "single candidate", "chosen": names[0],
                                        "reason": f"{names[0]} is the only candidate for side {data.side}"},
                       candidates=({"model": names[0], "parameters": len(only.free_names),
                                    "log10_rms": only.metrics["log10_rms"], "bic": bic(only),
                                    "values": only.values},))
    fitted = _candidates_fitted(names, data, options, settings, folds, workers)
    fits = {n: r for n, (r, _) in fitted.items()}
    cv = {n: errors for n, (_, errors) in fitted.items()}
    weak = {n: weak_directions(r) for n, r in fits.items()}
    pool = [n for n in names if weak[n] <= MAX_WEAK_DIRECTIONS] or list(names)
    best = min(pool, key=lambda n: cv[n].mean())
    rows = []
    for n, r in fits.items():
        diff = cv[n] - cv[best]
        se = float(diff.std(ddof=1) / np.sqrt(len(diff))) if len(diff) > 1 else 0.0
        rows.append({
            "model": n,
            "parameters": len(r.free_names),
            "log10_rms": r.metrics["log10_rms"],
            "cv_log10_rms": float(np.sqrt(cv[n].mean())),
            "cv_mse_minus_best": float(diff.mean()),
            "cv_mse_minus_best_stderr": se,
            "weak_directions": weak[n],
            "identified": n in pool,
            "not_worse_than_best": bool(diff.mean() <= max(SE_RULE * se, REL_TOL * cv[best].mean())),
            "bic": bic(r),
            "folds": int(len(diff)),
            "fit_seconds": r.fit_info["seconds"],
            "success": r.success,
            "values": r.values,
        })
    eligible = [row for row in rows if row["not_worse_than_best"] and row["identified"]]
    winner = min(eligible, key=lambda row: (row["parameters"], row["bic"]))
    reason = (f"{winner['model']} ({winner['parameters']} parameters): held-out log10 RMS "
              f"{winner['cv_log10_rms']:.4f} against the best, {best}, {rows[names.index(best)]['cv_log10_rms']:.4f}")
    if winner["model"] != best:
        reason += (f"; the difference in held-out mean squared error, {winner['cv_mse_minus_best']:.3g} ± "
                   f"{winner['cv_mse_minus_best_stderr']:.3g}, is within {SE_RULE:g} standard errors (or "
                   f"{100 * REL_TOL:g} % of the best's), so the smaller model is kept")
    else:
        smaller = [row["model"] for row in rows if row["parameters"] < winner["parameters"]]
        reason += "; it has the lowest held-out error" + (
            f" and every smaller model ({', '.join(smaller)}) is significantly worse" if smaller else "")
    unidentified = [f"{row['model']} ({row['weak_directions']} weak or missing parameter combinations, "
                    f"held-out log10 RMS {row['cv_log10_rms']:.4f})" for row in rows if not row["identified"]]
    if unidentified:
        reason += ("; not eligible because the data do not determine their parameters: "
                   + "; ".join(unidentified))
    selection = {"rule": f"smallest model whose leave-one-light-direction-out error is within "
                         f"{SE_RULE:g} standard errors (or {100 * REL_TOL:g} %) of the best's "
                         f"(ties: lower BIC), among candidates whose fit leaves at most "
                         f"{MAX_WEAK_DIRECTIONS} parameter combination(s) weakly determined",
                 "chosen": winner["model"], "best_held_out": best, "reason": reason}
    return replace(fits[winner["model"]], name=winner["model"], candidates=tuple(rows), selection=selection)
