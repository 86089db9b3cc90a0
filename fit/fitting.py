"""Fit a macroscopic model to a sweep with nlopt: a global stage, then a gradient local stage.

Global stages (``global_``):

* ``"multistart"`` (default): low-discrepancy (scrambled Halton) starts in the start box,
  each polished by the local algorithm; every start's optimum is recorded, so the report
  says how many reached the best one. This is MLSL's idea without its clustering, and
  lets the tests check that many starts agree.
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

Local algorithms (``local``): gradient-based ``LD_LBFGS`` (default), ``LD_SLSQP``,
``LD_MMA``, ``LD_TNEWTON_PRECOND_RESTART``, or derivative-free ``LN_BOBYQA``,
``LN_SBPLX``, ``LN_NELDERMEAD``, ``LN_COBYLA``. All run in the models' internal
coordinates (log amplitudes, g through tanh) inside finite bounds. LD_LBFGS is the
default because every one of 50 starts reached the same optimum for every model
(``bench/bench_fit.py``); LD_SLSQP needs 2–3 times fewer evaluations but stops short
from a third to four fifths of the starts.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace

import nlopt
import numpy as np
from scipy.stats import qmc

from fit.sweep_data import SweepData
from fit.identifiability import analyse, correlation, covariance
from fit.models import Model, get_model
from fit.objective import ROBUST_LOSSES, Objective, ObjectiveOptions, censored_points, usable_points
from fit.prediction import evaluation_points, predict_points
from fit.result import FitResult
from weave.errors import InputError

__all__ = ["FitResult", "fit_sweep", "fit_model", "check_sweep", "GLOBAL_ALGORITHMS", "LOCAL_ALGORITHMS"]

LOCAL_ALGORITHMS = ("LD_LBFGS", "LD_SLSQP", "LD_MMA", "LD_TNEWTON_PRECOND_RESTART", "LD_VAR2",
                    "LN_BOBYQA", "LN_SBPLX", "LN_NELDERMEAD", "LN_COBYLA", "LN_PRAXIS")
GLOBAL_ALGORITHMS = ("multistart", "none", "GN_MLSL_LDS", "GN_DIRECT_L", "GN_CRS2_LM", "GN_ISRES", "GN_ESCH")
_SUCCESS = {nlopt.SUCCESS, nlopt.STOPVAL_REACHED, nlopt.FTOL_REACHED, nlopt.XTOL_REACHED}
_PARAMETER_FIXES = {"rho": ("cover", "yarn_density", "rho"), "tau": ("optical_depth", "yarn_optical_depth", "tau")}
SAME_OPTIMUM_RTOL = 1e-6
"""Starts whose final loss is within this relative distance of the best count as reaching
the same optimum (parameters along a flat direction,
e.g. an amplitude at its lower bound, may still differ: the identifiability report says so)."""


@dataclass
class FitSettings:
    """Optimiser settings (defaults carry their reasons).

    Attributes
    ----------
    starts : int
        Multi-start points (12: enough for the 4–6-parameter models here to agree; see tests).
    local, global_ : str
        Algorithm names (module docstring).
    seed : int
        Scrambling seed of the start sequence.
    local_max_eval : int
        Evaluation cap per local run.
    global_max_eval : int or None
        Cap for an nlopt global stage (default starts × local_max_eval / 4).
    ftol_rel, xtol_rel : float
        Local stopping tolerances.
    """

    starts: int = 12
    local: str = "LD_LBFGS"
    global_: str = "multistart"
    seed: int = 0
    local_max_eval: int = 1000
    global_max_eval: int | None = None
    ftol_rel: float = 1e-10
    xtol_rel: float = 1e-8


class TrackedObjective:
    """The objective as nlopt calls it, remembering the best point seen (nlopt may stop by exception)."""

    def __init__(self, objective: Objective):
        self.objective = objective
        self.best_f = np.inf
        self.best_x = None

    def __call__(self, x, grad):
        f = self.objective.loss(x, grad)
        if not np.isfinite(f):
            f = 1e300
            if grad.size:
                grad[:] = 0.0
        if f < self.best_f:
            self.best_f, self.best_x = f, np.array(x, dtype=float)
        return f


def _algorithm(name: str, kind: str):
    """The nlopt constant for an algorithm name (None for ``multistart``/``none``); InputError if unknown."""
    allowed = LOCAL_ALGORITHMS if kind == "local" else GLOBAL_ALGORITHMS
    if name not in allowed:
        raise InputError(f"unknown {kind} algorithm {name!r}; choose one of {', '.join(allowed)}",
                         section=f"--{kind}")
    return None if name in ("multistart", "none") else getattr(nlopt, name)


def local_optimizer(settings: FitSettings, lower, upper) -> nlopt.opt:
    """The local nlopt optimiser of ``settings`` inside the internal box [lower, upper]."""
    opt = nlopt.opt(_algorithm(settings.local, "local"), len(lower))
    opt.set_lower_bounds(lower)
    opt.set_upper_bounds(upper)
    opt.set_ftol_rel(settings.ftol_rel)
    opt.set_xtol_rel(settings.xtol_rel)
    opt.set_maxeval(settings.local_max_eval)
    return opt


def run_optimizer(opt: nlopt.opt, tracked: TrackedObjective, x0, retries: int = 2) -> tuple[np.ndarray, float, int]:
    """Optimise from x0; (x, loss, nlopt result code), also when nlopt stops by exception.

    A generic failure (LD_LBFGS's line search now and then gives up) restarts the same
    algorithm from the best point seen, up to ``retries`` times; a round-off stop keeps
    that point as converged (the loss cannot be lowered at working precision).
    """
    opt.set_min_objective(tracked)
    start = np.asarray(x0, dtype=float)
    for attempt in range(retries + 1):
        try:
            x = opt.optimize(start)
            code, f = opt.last_optimize_result(), opt.last_optimum_value()
            break
        except nlopt.RoundoffLimited:
            code, x, f = nlopt.ROUNDOFF_LIMITED, tracked.best_x, tracked.best_f
            break
        except (nlopt.runtime_error, RuntimeError, ValueError):
            code, x, f = nlopt.FAILURE, tracked.best_x, tracked.best_f
            if x is None:
                break
            start = x
    if x is None or tracked.best_f < f:
        x, f = tracked.best_x, tracked.best_f
    return np.asarray(x, dtype=float), float(f), int(code)


def data_scale(data: SweepData) -> float:
    """Rough amplitude scale of a sweep: 4π × its median positive value (a lobe amplitude's order)."""
    v = data.value[data.value > 0]
    return float(4.0 * np.pi * np.median(v)) if v.size else 1.0


def start_box(objective: Objective, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Internal-coordinate box that multi-start points are drawn from (inside the bounds)."""
    lo_b, hi_b = objective.internal_bounds()
    lo, hi = [], []
    for p in objective.free_parameters:
        a, b = p.start
        if p.amplitude:
            a, b = a * scale, b * scale
        lo.append(p.to_internal(np.clip(a, p.lower, p.upper)))
        hi.append(p.to_internal(np.clip(b, p.lower, p.upper)))
    return np.maximum(np.array(lo), lo_b), np.minimum(np.array(hi), hi_b)


def start_points(objective: Objective, scale: float, count: int, seed: int) -> np.ndarray:
    """``count`` scrambled-Halton points (count, k) in the start box."""
    lo, hi = start_box(objective, scale)
    unit = qmc.Halton(d=len(lo), scramble=True, seed=seed).random(max(count, 1))
    return lo + unit * (hi - lo)


def check_sweep(data: SweepData, model: Model, options: ObjectiveOptions) -> None:
    """Reject sweeps that cannot determine a model (InputError, exit 2)."""
    where = data.source or None
    if data.side != model.side:
        hint = "reflect-lobe" if data.side == "R" else "a transmission model"
        raise InputError(f"model {model.name} describes side {model.side} but the data are side {data.side}; "
                         f"use {hint}", file=where, section="--model")
    v = data.value
    if not np.all(np.isfinite(v)):
        raise InputError("the sweep has non-finite values", file=where)
    if not np.any(v > 0):
        raise InputError("every value is zero (or negative): nothing to fit", file=where)
    use = usable_points(data, options)
    need = max(10, 3 * len(model.parameters))
    if use.sum() < need:
        raise InputError(f"only {int(use.sum())} points above the noise floor; a {model.name} fit needs "
                         f"at least {need}", file=where)
    exact = use & ~censored_points(data)
    if not np.any(exact):
        raise InputError("every point above the noise floor is censored (clipped or at the exposure floor): "
                         "nothing but bounds to fit", file=where)
    logs = np.log10(v[exact])
    if np.ptp(logs) < 1e-9:
        raise InputError("the sweep is constant: it cannot separate diffuse from directional transmission",
                         file=where)
    lights = np.unique(np.round(data.incident[use], 6), axis=0)
    if len(lights) < 2:
        raise InputError("the sweep has a single light direction: the lobes' dependence on the light "
                         "cannot be determined (need at least two)", file=where)


def paper_fixes(meta: dict) -> dict:
    """Values of ρ (cover) and τ (yarn optical depth) found in a sidecar: name -> (value, where)."""
    found = {}
    places = [("", meta)] + [(f"{k}.", v) for k, v in meta.items() if isinstance(v, dict)]
    for name, keys in _PARAMETER_FIXES.items():
        for prefix, d in places:
            key = next((k for k in keys if isinstance(d.get(k), (int, float)) and d.get(k) > 0), None)
            if key is not None:
                found[name] = (float(d[key]), f"sidecar {prefix}{key}")
                break
    return found


def metrics(result_pred, data: SweepData, options: ObjectiveOptions) -> dict:
    """Residual figures over the points above the noise floor (censored points left out)."""
    usable = usable_points(data, options)
    use = usable & ~censored_points(data)
    v, m = data.value[use], np.maximum(result_pred[use], 1e-300)
    d = np.log10(m) - np.log10(v)
    by_elev = {}
    for e in np.unique(data.light_elevation_deg[use]):
        sel = data.light_elevation_deg[use] == e
        by_elev[f"{e:g}"] = float(np.sqrt(np.mean(d[sel] ** 2)))
    return {
        "log10_rms": float(np.sqrt(np.mean(d ** 2))),
        "rel_rms": float(np.sqrt(np.mean(((m - v) / v) ** 2))),
        "max_abs_log10": float(np.max(np.abs(d))),
        "points": int(use.sum()),
        "points_below_floor": int((~usable).sum()),
        "points_clipped": int(data.clipped.sum()),
        "points_at_exposure_floor": int(data.below_floor.sum()) if data.below_floor is not None else 0,
        "log10_rms_by_light_elevation": by_elev,
    }


def _polish(objective: Objective, local: nlopt.opt, run, rounds: int = 3):
    """Try the model's restarts from a local optimum, again from any better one found (up to
    ``rounds`` times); keep whichever run ends lowest."""
    lower, upper = objective.internal_bounds()
    for _ in range(rounds):
        improved = False
        for theta in objective.model.restarts(objective.theta(run[0])):
            x0 = np.clip(objective.x_free(theta), lower, upper)
            other = run_optimizer(local, TrackedObjective(objective), x0)
            if other[1] < run[1] * (1.0 - SAME_OPTIMUM_RTOL):
                run, improved = other, True
        if not improved:
            break
    return run


def _start_run(objective: Objective, settings: FitSettings, local: nlopt.opt, x0):
    """One start's local run with the model's restarts (:func:`_polish`). A model with optional
    terms (:attr:`fit.models.Model.optional_terms`, e.g. two-lobe-streak's yarn streaks) first
    fits its nested model from ``x0`` (terms off, their shapes held at the start's values) and
    starts the whole model from there with the terms switched on: 49 of 50 starts instead of 19
    reach the best optimum on a synthetic streak sweep, in two thirds of the time."""
    model = objective.model
    if model.optional_terms:
        theta0 = objective.theta(x0)
        held = {n: v for n, v in model.nested_fixed(theta0).items() if n not in objective.fixed}
        nested = Objective(model, objective.data, {**objective.fixed, **held}, objective.options,
                           objective.subset, points=objective.points)
        lo_n, hi_n = nested.internal_bounds()
        x_n, _, _ = run_optimizer(local_optimizer(settings, lo_n, hi_n), TrackedObjective(nested),
                                  nested.x_free(theta0))
        objective.evaluations += nested.evaluations
        lower, upper = objective.internal_bounds()
        x0 = np.clip(objective.x_free(model.switch_on(nested.theta(x_n))), lower, upper)
    return _polish(objective, local, run_optimizer(local, TrackedObjective(objective), x0))


def _optimise(objective: Objective, settings: FitSettings, scale: float, x_start=None):
    """Global + local stages. Returns (x_best, loss_best, info dict)."""
    lower, upper = objective.internal_bounds()
    local = local_optimizer(settings, lower, upper)
    runs = []
    if x_start is not None or settings.global_ == "none":
        lo, hi = start_box(objective, scale)
        x0 = x_start if x_start is not None else 0.5 * (lo + hi)
        runs.append(run_optimizer(local, TrackedObjective(objective), x0))
    elif settings.global_ == "multistart":
        for x0 in start_points(objective, scale, settings.starts, settings.seed):
            runs.append(_start_run(objective, settings, local, x0))
    else:
        algorithm = _algorithm(settings.global_, "global")
        glob = nlopt.opt(algorithm, len(lower))
        glob.set_lower_bounds(lower)
        glob.set_upper_bounds(upper)
        glob.set_maxeval(settings.global_max_eval or settings.starts * settings.local_max_eval // 4)
        if settings.global_ == "GN_MLSL_LDS":
            glob.set_local_optimizer(local)
        lo, hi = start_box(objective, scale)
        xg, _, _ = run_optimizer(glob, TrackedObjective(objective), 0.5 * (lo + hi))
        runs.append(_polish(objective, local, run_optimizer(local, TrackedObjective(objective), xg)))
    losses = np.array([r[1] for r in runs])
    best = int(np.argmin(losses))
    x_best, f_best, code = runs[best]
    at_best = losses - f_best <= SAME_OPTIMUM_RTOL * max(abs(f_best), 1.0)
    stopped_well = np.array([r[2] in _SUCCESS or r[2] == nlopt.ROUNDOFF_LIMITED for r in runs])
    info = {
        "starts": len(runs) if settings.global_ == "multistart" else 1,
        "starts_at_best": int(at_best.sum()),
        "start_losses": [float(x) for x in losses] if len(runs) > 1 else None,
        "result_code": code,
        # a start that failed at the optimum (line search) still converged if another reached it cleanly
        "converged": bool(np.any(stopped_well & at_best)),
    }
    return x_best, f_best, info


COARSE_BEYOND_DEG = 20.0
"""Patch-averaged data: during the search, points farther than this from the peak are
evaluated at patch centres (:func:`fit.prediction.evaluation_points`; Mecho front T: 5 times
fewer nodes, log₁₀ predictions within 0.007 RMS of the full averages)."""


FINAL_FTOL_REL = 1e-7
"""Stopping tolerance of the last run on the full patch averages: it starts within 0.2 % of
the optimum's loss, and a tighter stop costs twice the (expensive) evaluations for a change
in the loss of 10⁻⁶ (Mecho front T, two-lobe-streak)."""


def coarse_objective(objective: Objective) -> Objective:
    """The same objective with far-from-peak points at their patch centres (for the search)."""
    return Objective(objective.model, objective.data, objective.fixed, objective.options, objective.subset,
                     points=evaluation_points(objective.data, COARSE_BEYOND_DEG))


def _optimise_patch_averaged(objective: Objective, settings: FitSettings, scale: float):
    """Patch-averaged data in three stages of rising cost per evaluation: the global stage on
    patch centres (one node per point), a local polish with restarts on the coarse averages
    (:data:`COARSE_BEYOND_DEG`), and a last local run on the full patch averages."""
    centres = replace(objective.data, outgoing_quadrature=None, quadrature_weights=None,
                      incident_quadrature=None, incident_weights=None)
    cheap = Objective(objective.model, centres, objective.fixed, objective.options)
    x_c, _, info = _optimise(cheap, settings, scale)
    lower, upper = objective.internal_bounds()
    coarse = coarse_objective(objective)
    local = local_optimizer(settings, lower, upper)
    x_m, _, _ = _polish(coarse, local, run_optimizer(local, TrackedObjective(coarse), x_c))
    final = local_optimizer(replace(settings, ftol_rel=max(settings.ftol_rel, FINAL_FTOL_REL)), lower, upper)
    x_best, f_best, code = run_optimizer(final, TrackedObjective(objective), x_m)
    info.update(result_code=code, converged=bool(code in _SUCCESS or code == nlopt.ROUNDOFF_LIMITED),
                stages="global stage on patch centres, local polish on coarse patch averages "
                       f"(centres beyond {COARSE_BEYOND_DEG:g}° of the peak), last local run on patch averages",
                evaluations_patch_centres=cheap.evaluations, evaluations_coarse=coarse.evaluations)
    return x_best, f_best, info


def fit_model(data: SweepData, model: Model, *, fixed: dict | None = None,
              options: ObjectiveOptions | None = None, settings: FitSettings | None = None,
              name: str | None = None, fixed_sources: dict | None = None) -> FitResult:
    """Fit one model with some parameters fixed; no special cases (see :func:`fit_sweep`).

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
    """
    options = options or ObjectiveOptions()
    settings = settings or FitSettings()
    fixed = dict(fixed or {})
    check_sweep(data, model, options)
    t0 = time.perf_counter()
    objective = Objective(model, data, fixed, options)
    scale = data_scale(data)
    if objective.points.weights is None:
        x_best, f_best, info = _optimise(objective, settings, scale)
    else:
        x_best, f_best, info = _optimise_patch_averaged(objective, settings, scale)
    theta = model.canonical(objective.theta(x_best))
    r, jr = objective.residuals(theta)
    cov, err_free, s2 = covariance(jr, r)
    stderr = np.full(len(theta), np.nan)
    stderr[objective.free] = err_free
    ident = analyse(jr, objective.free_parameters, theta[objective.free])
    pred, _ = predict_points(model, theta, objective.points)
    info.update(
        algorithm={"global": settings.global_, "local": settings.local},
        loss=f_best,
        reduced_chi2=s2,
        evaluations=objective.evaluations,
        seconds=round(time.perf_counter() - t0, 4),
        objective={"space": "log10", "weights": "stderr (delta method)" if data.stderr is not None else "uniform",
                   "sigma_floor_log10": options.sigma_floor, "robust": options.robust,
                   "censored_points": int(objective.censored.sum() + objective.floored.sum())},
        seed=settings.seed,
    )
    if not info["converged"]:
        warnings.warn(f"{model.name}: the local optimiser stopped without converging "
                      f"(nlopt code {info['result_code']})", RuntimeWarning, stacklevel=2)
    return FitResult(
        name=name or model.name, model=model, theta=theta, stderr=stderr,
        fixed={n: (fixed_sources or {}).get(n, "fixed") for n in fixed},
        free_names=tuple(p.name for p in objective.free_parameters),
        correlation=correlation(cov), metrics=metrics(pred, data, options),
        identifiability=ident, fit_info=info, side=data.side, source=data.source,
    )


def _fit_paper(data: SweepData, options: ObjectiveOptions, settings: FitSettings) -> FitResult:
    """The paper's eq. 3: ρ and τ from the sidecar when it has them, else report A_d, A_s only."""
    paper = get_model("paper")
    fixes = paper_fixes(data.meta)
    full_rank_note = ("from one sweep only A_d = ρ k_d e^{−τ}, A_s = ρ k_s (1 − e^{−τ}), g_d and g_s are "
                      "determined: ρ, k_d, k_s and τ trade off exactly (Jacobian rank 4 of 6)")
    if len(fixes) == 2:
        result = fit_model(data, paper, fixed={k: v for k, (v, _) in fixes.items()}, options=options,
                           settings=settings, fixed_sources={k: w for k, (_, w) in fixes.items()})
        rho, k_d, k_s, tau = result.theta[:4]
        e_kd, e_ks = result.stderr[1], result.stderr[2]
        att, gain = np.exp(-tau), -np.expm1(-tau)
        result.derived = {"A_d": (rho * k_d * att, rho * e_kd * att), "A_s": (rho * k_s * gain, rho * e_ks * gain)}
        result.notes.append(full_rank_note + "; ρ and τ are fixed from the sidecar, k_d and k_s derived")
    else:
        result = fit_model(data, get_model("two-lobe"), options=options, settings=settings, name="paper")
        result.undetermined = ("rho", "k_d", "k_s", "tau")
        result.notes.append(full_rank_note + "; the sidecar gives no " +
                            " and ".join(n for n in ("cover", "optical_depth")
                                         if {"cover": "rho", "optical_depth": "tau"}[n] not in fixes) +
                            ", so they are reported as undetermined and the identifiable A_d, A_s given instead")
    # the rank statement, measured on the full six-parameter Jacobian at an equivalent point
    theta6 = _paper_equivalent(result)
    obj6 = Objective(paper, data, {}, options)
    _, j6 = obj6.residuals(theta6)
    result.identifiability = {**result.identifiability,
                              "full_model": analyse(j6, paper.parameters, theta6)}
    return result


def _paper_equivalent(result: FitResult) -> np.ndarray:
    """Six paper parameters reproducing a fit (ρ, τ as fixed, or ρ = 1, τ = ln 2 when undetermined)."""
    if result.model.name == "paper":
        return result.theta.copy()
    a_d, g_d, a_s, g_s = result.theta
    tau = np.log(2.0)  # e^{−τ} = 1/2: any value gives the same f, this one keeps both factors equal
    return np.array([1.0, a_d / 0.5, a_s / 0.5, tau, g_d, g_s])


def fit_sweep(data: SweepData, model: str = "auto", *, robust: bool | str = False, seed: int = 0,
              starts: int = 12, local: str = "LD_LBFGS", global_: str = "multistart",
              options: ObjectiveOptions | None = None, candidates=None) -> FitResult:
    """Fit ``model`` (a name from :data:`fit.models.MODEL_NAMES`, or ``auto``) to a sweep.

    Parameters
    ----------
    data : SweepData
    model : str
        ``auto`` selects among candidates by cross-validation (:mod:`fit.selection`).
    robust : bool or str
        True for the soft-L1 loss, or a loss name (``soft_l1``, ``cauchy``).
    seed, starts, local, global_ :
        Optimiser settings (:class:`FitSettings`).
    options : ObjectiveOptions, optional
        Objective settings; ``robust`` overrides its loss.
    candidates : sequence of str, optional
        For ``auto``: the models to compare.

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        Unknown model or algorithm, or a sweep that cannot determine the model.

    Examples
    --------
    >>> from fit.sweep_csv import read_sweep            # doctest: +SKIP
    >>> result = fit_sweep(read_sweep("plain.csv"), "two-lobe")  # doctest: +SKIP
    >>> result.to_dict()["metrics"]["log10_rms"]        # doctest: +SKIP
    """
    options = ObjectiveOptions(**vars(options)) if options else ObjectiveOptions()
    if robust:
        options.robust = robust if isinstance(robust, str) else "soft_l1"
        if options.robust not in ROBUST_LOSSES:
            raise InputError(f"robust loss must be one of {ROBUST_LOSSES}", section="--robust")
    _algorithm(local, "local")
    _algorithm(global_, "global")
    settings = FitSettings(starts=starts, local=local, global_=global_, seed=seed)
    if model == "auto":
        from fit.selection import select_model

        return select_model(data, candidates=candidates, options=options, settings=settings)
    m = get_model(model)
    if m.name == "paper":
        return _fit_paper(data, options, settings)
    return fit_model(data, m, options=options, settings=settings)
