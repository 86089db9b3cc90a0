"""The models a user would pick instead of a yarn-level twin, fitted to the same training lights.

A twin's worth is what it predicts that it was not trained on, beside what a simpler model predicts there. Each
baseline here is fitted to a Klems measurement's training lights (front transmission and, where the file has it,
front reflection) and predicts every measured point, so that it is scored on the same points with the same metric
as the twin (:func:`score`):

``lambertian``
    The null: the straight-through patch carries one T_b for every incidence (``T_b / Λ`` there), and everything
    else is uniform: one diffuse BSDF in transmission, one in reflection. Three constants, fitted in log space.
``woven-shade``
    WINDOW's own woven-shade model, through pywincalc (``create_woven_shade``): threads of diameter d at spacing s,
    a material of hemispherical transmittance T_m and reflectance R_m. The thread-diameter ratio d / s is fitted to
    the straight-through points (the model's direct part depends on the geometry alone), then T_m and R_m to all
    training points. The model's matrices are linear in (T_m, R_m) for a fixed geometry (checked in the tests to
    1e-6), so each geometry costs pywincalc three runs and the material is fitted on their combination.
``two-lobe``
    The paper's macroscopic model from :mod:`fit` (``two-lobe`` in transmission, ``reflect-lobe`` in reflection),
    fitted to the training lights' patch-averaged points as ``weave-sim fit`` fits a Klems file.

Every optimisation runs through nlopt (:func:`_minimise`). Sweep measurements (CSV) have no Klems basis: the
baselines need one, and :func:`fit_baselines` says so in one line.
"""

from __future__ import annotations

from dataclasses import dataclass

import nlopt
import numpy as np

from fit.klems import read_klems, read_klems_sweep
from fit.metrics import metrics
from fit.objective import ObjectiveOptions, log10_rms, usable_points
from weave.errors import InputError
from weave_sim.twin.measurement import Measurement

#: Thread-diameter ratio d / s searched for the woven-shade model (WINDOW's model needs d < s).
DIAMETER_RATIO_BOUNDS = (0.05, 0.995)
#: Spacing and thickness given to pywincalc, m: its woven model depends on d / s, not on the scale.
WOVEN_SPACING_M = 1e-3


@dataclass(frozen=True)
class Baseline:
    """One fitted baseline.

    Attributes
    ----------
    name : str
        ``"lambertian"``, ``"woven-shade"`` or ``"two-lobe"``.
    parameters : dict
        Its fitted values (name -> float).
    values : dict
        Side (``"T"``, ``"R"``) -> (n,) float, sr⁻¹: the prediction at each measured point of that side
        (:attr:`weave_sim.twin.measurement.SideData.data` order).
    note : str
        What it is, in one line.
    """

    name: str
    parameters: dict
    values: dict
    note: str = ""


def _minimise(loss, x0, lower, upper, max_evaluations: int = 400) -> np.ndarray:
    """Derivative-free bounded minimum of ``loss(x)`` (nlopt's Sbplx: fine for 1-3 parameters); the best point
    evaluated, also when nlopt stops on round-off."""
    x0 = np.clip(np.asarray(x0, dtype=float), lower, upper)
    best = {"loss": np.inf, "x": x0}

    def tracked(x, grad):
        value = float(loss(x))
        if value < best["loss"]:
            best.update(loss=value, x=np.array(x))
        return value

    opt = nlopt.opt(nlopt.LN_SBPLX, x0.size)
    opt.set_lower_bounds(np.asarray(lower, dtype=float))
    opt.set_upper_bounds(np.asarray(upper, dtype=float))
    opt.set_min_objective(tracked)
    opt.set_maxeval(max_evaluations)
    opt.set_xtol_rel(1e-6)
    try:
        opt.optimize(x0)
    except nlopt.RoundoffLimited:
        pass
    return best["x"]


def _points(measurement: Measurement, side: str, lights) -> tuple:
    """(mask of the side's points on ``lights``, incident patch, outgoing patch) of a Klems measurement."""
    data = measurement.side(side).data
    return (measurement.side(side).points_of(lights), data.meta["incident_patch"], data.meta["outgoing_patch"])


def _log_rms(values, measurement: Measurement, side: str, mask, options: ObjectiveOptions) -> float:
    data = measurement.side(side).data
    use = mask & usable_points(data, options)
    if not use.any():
        return 0.0
    return log10_rms(np.maximum(values[use], 1e-300), data.value[use])


def _sides(measurement: Measurement) -> tuple:
    return ("T", "R") if measurement.reflection is not None else ("T",)


def _from_matrices(measurement: Measurement, matrices: dict) -> dict:
    """Per-point values of each side from ``{side: (n, n) matrix[o, i]}``."""
    out = {}
    for side in _sides(measurement):
        data = measurement.side(side).data
        out[side] = matrices[side][data.meta["outgoing_patch"], data.meta["incident_patch"]]
    return out


def lambertian(measurement: Measurement, train_lights, options: ObjectiveOptions = ObjectiveOptions()) -> Baseline:
    """The null model (module docstring), its three constants fitted to the training points in log space."""
    lam = measurement.projected_solid_angle
    n = lam.size
    eye = np.eye(n, dtype=bool)

    def matrices(x):
        t_b, f_t, f_r = 10.0 ** np.asarray(x)
        return {"T": np.where(eye, t_b / lam[:, None] + f_t, f_t), "R": np.full((n, n), f_r)}

    def loss(x):
        values = _from_matrices(measurement, matrices(x))
        return sum(_log_rms(values[s], measurement, s, measurement.side(s).points_of(train_lights), options) ** 2
                   for s in values)

    normal = int(np.argmin(measurement.incidence_deg))
    t_b0 = max(float(measurement.straight_through()[normal]), 1e-6)
    t_hem = float(measurement.hemispherical(measurement.transmission.data.value)[normal])
    r_hem = (float(measurement.hemispherical(measurement.reflection.data.value, "R")[normal])
             if measurement.reflection is not None else 0.1)
    x0 = np.log10([t_b0, max(t_hem - t_b0, 1e-6) / np.pi, max(r_hem, 1e-6) / np.pi])
    x = _minimise(loss, x0, x0 - 3.0, x0 + 3.0)
    t_b, f_t, f_r = 10.0 ** x
    return Baseline("lambertian", {"T_b": t_b, "f_T": f_t, "f_R": f_r}, _from_matrices(measurement, matrices(x)),
                    "one T_b on the straight-through patch at every incidence, uniform diffuse T and R")


# ---------------------------------------------------------------------------------------
# WINDOW's woven-shade model (pywincalc)
# ---------------------------------------------------------------------------------------
def woven_shade_matrices(diameter_ratio: float, material_t: float, material_r: float) -> dict:
    """pywincalc's Klems full-basis front matrices of a woven shade, ``{"T": (145, 145), "R": (145, 145)}``, sr⁻¹
    (``matrix[o, i]``, the photopic band), for threads of ``diameter_ratio`` = d / s and a grey material of
    hemispherical transmittance ``material_t`` and reflectance ``material_r``."""
    front = woven_shade_front(diameter_ratio, material_t, material_r)
    return {"T": np.array(front.transmittance.matrix), "R": np.array(front.reflectance.matrix)}


def woven_shade_front(diameter_ratio: float, material_t: float, material_r: float):
    """pywincalc's photopic front results (``.transmittance`` / ``.reflectance`` with ``.matrix``,
    ``.direct_direct``, ``.direct_hemispherical``) of the woven shade of :func:`woven_shade_matrices`."""
    import pywincalc

    if not DIAMETER_RATIO_BOUNDS[0] <= diameter_ratio <= DIAMETER_RATIO_BOUNDS[1]:
        raise InputError(f"thread diameter ratio {diameter_ratio:g} outside {DIAMETER_RATIO_BOUNDS}",
                         section="woven-shade")
    if material_t < 0 or material_r < 0 or material_t + material_r > 1:
        raise InputError(f"material T {material_t:g} and R {material_r:g} must be >= 0 with T + R <= 1",
                         section="woven-shade")
    optical = pywincalc.ProductDataOpticalDualBandHemispheric(
        solar_transmittance_front=material_t, solar_transmittance_back=material_t,
        solar_reflectance_front=material_r, solar_reflectance_back=material_r,
        visible_transmittance_front=material_t, visible_transmittance_back=material_t,
        visible_reflectance_front=material_r, visible_reflectance_back=material_r,
        thickness_meters=WOVEN_SPACING_M * diameter_ratio, ir_transmittance_front=0.0, ir_transmittance_back=0.0,
        emissivity_front=0.9, emissivity_back=0.9, flipped=False)
    geometry = pywincalc.WovenGeometry(WOVEN_SPACING_M * diameter_ratio, WOVEN_SPACING_M,
                                       2.0 * WOVEN_SPACING_M * diameter_ratio)
    layer = pywincalc.create_woven_shade(geometry, optical, None)
    system = pywincalc.GlazingSystem(solid_layers=[layer],
                                     bsdf_hemisphere=pywincalc.BSDFHemisphere.create(pywincalc.BSDFBasisType.FULL))
    return system.optical_method_results("PHOTOPIC").system_results.front


def woven_shade(measurement: Measurement, train_lights, options: ObjectiveOptions = ObjectiveOptions(),
                max_geometry_evaluations: int = 14) -> Baseline:
    """WINDOW's woven-shade model fitted to the training lights (module docstring)."""
    train = {s: measurement.side(s).points_of(train_lights) for s in _sides(measurement)}
    peak = train["T"] & (measurement.transmission.ballistic_weight > 0)

    def geometry_loss(x):
        values = _from_matrices(measurement, woven_shade_matrices(float(x[0]), 0.0, 0.0))
        return _log_rms(values["T"], measurement, "T", peak, options) ** 2

    ratio = float(_minimise(geometry_loss, [0.7], [DIAMETER_RATIO_BOUNDS[0]], [DIAMETER_RATIO_BOUNDS[1]],
                            max_geometry_evaluations)[0])
    base = woven_shade_matrices(ratio, 0.0, 0.0)
    unit_t = {k: v - base[k] for k, v in woven_shade_matrices(ratio, 0.5, 0.0).items()}
    unit_r = {k: v - base[k] for k, v in woven_shade_matrices(ratio, 0.0, 0.5).items()}

    def matrices(t_m, r_m):
        return {k: base[k] + 2.0 * t_m * unit_t[k] + 2.0 * r_m * unit_r[k] for k in base}

    def loss(x):
        values = _from_matrices(measurement, matrices(*x))
        return sum(_log_rms(values[s], measurement, s, train[s], options) ** 2 for s in values)

    t_m, r_m = _minimise(loss, [0.1, 0.5], [1e-4, 1e-4], [0.999, 0.999])
    scale = min(1.0, 1.0 / (t_m + r_m))  # T_m + R_m <= 1
    t_m, r_m = t_m * scale, r_m * scale
    return Baseline("woven-shade", {"diameter_ratio": ratio, "material_T": t_m, "material_R": r_m},
                    _from_matrices(measurement, matrices(t_m, r_m)),
                    "WINDOW's woven-shade model (pywincalc): thread diameter / spacing and the material's T, R fitted")


# ---------------------------------------------------------------------------------------
# The paper's two-lobe model (fit)
# ---------------------------------------------------------------------------------------
def two_lobe(measurement: Measurement, train_lights, seed: int = 0) -> Baseline:
    """The paper's model fitted to the training lights' patch-averaged points (``two-lobe`` for T, ``reflect-lobe``
    for R) and evaluated, patch-averaged, at every measured point."""
    from fit.fitting import fit_sweep

    bsdf = read_klems(measurement.source)
    train_max = float(np.max(measurement.incidence_deg[np.asarray(train_lights)])) + 1e-6
    values, parameters = {}, {}
    for side, model in (("T", "two-lobe"), ("R", "reflect-lobe"))[:len(_sides(measurement))]:
        training = read_klems_sweep(bsdf, side, "front", incidence_max_deg=train_max)
        result = fit_sweep(training, model=model, side=side, seed=seed)
        every = read_klems_sweep(bsdf, side, "front", incidence_max_deg=float(measurement.incidence_deg.max()))
        predicted = result.predict(every)
        data = measurement.side(side).data
        lookup = {(i, o): k for k, (i, o) in enumerate(zip(every.meta["incident_patch"], every.meta["outgoing_patch"]))}
        values[side] = np.array([predicted[lookup[(i, o)]] for i, o in
                                 zip(data.meta["incident_patch"], data.meta["outgoing_patch"])])
        parameters.update({f"{side}_{k}": v for k, v in result.values.items()})
    return Baseline("two-lobe", parameters, values, "the paper's two-lobe model (T) and reflect-lobe (R), from fit")


def fit_baselines(measurement: Measurement, train_lights, options: ObjectiveOptions = ObjectiveOptions(),
                  which=("lambertian", "woven-shade", "two-lobe")) -> list[Baseline]:
    """Every baseline in ``which``, fitted to ``train_lights`` (indices into ``measurement.lights``)."""
    if measurement.kind != "klems":
        raise InputError("baselines need a Klems measurement (a basis to hold the matrices); this is a sweep",
                         file=measurement.source)
    makers = {"lambertian": lambda: lambertian(measurement, train_lights, options),
              "woven-shade": lambda: woven_shade(measurement, train_lights, options),
              "two-lobe": lambda: two_lobe(measurement, train_lights)}
    unknown = [w for w in which if w not in makers]
    if unknown:
        raise InputError(f"unknown baseline(s) {', '.join(unknown)}: choose from {', '.join(makers)}",
                         section="baselines")
    return [makers[w]() for w in which]


def score(values: dict, measurement: Measurement, lights, options: ObjectiveOptions = ObjectiveOptions()) -> dict:
    """log₁₀ RMS (:func:`fit.metrics.metrics`) of per-point ``values`` ``{side: (n,)}`` on ``lights``, per side."""
    out = {}
    for side, v in values.items():
        points = measurement.side(side).points_of(lights)
        if points.any():
            out[side] = metrics(np.maximum(v[points], 1e-300), measurement.side(side).data.subset(points),
                                options)["log10_rms"]
    return out
