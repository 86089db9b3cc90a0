"""The models a user would pick instead of a yarn-level twin, fitted to the same training lights.

A twin's worth is what it predicts that it was not trained on, beside what a simpler model predicts there. Each
baseline here is fitted to a Klems measurement's training lights on the blocks it is trained on (``blocks``: by
default the front transmission and, where the file has it, the front reflection; a calibration passes the blocks
the twin trains on) and predicts every measured point of every block the file holds (front and back, T and R:
:data:`KEYS`), so that it is scored on the same points with the same metric as the twin (:func:`score`). A back
block not trained on is predicted from the front's constants (the face-to-face prediction):

``lambertian``
    The null: the straight-through patch carries one T_b for every incidence (``T_b / Λ`` there), and everything
    else is uniform: one diffuse BSDF in transmission (both faces), one in reflection. Three constants, fitted in
    log space; a fourth, the back face's reflection, where the back reflection is trained on (else it is the
    front's).
``woven-shade``
    WINDOW's own woven-shade model, through pywincalc (``create_woven_shade``): threads of diameter d at spacing s,
    a material of hemispherical transmittance T_m and reflectance R_m (the back face's R_m of its own where the back
    reflection is trained on: pywincalc's material has a reflectance per face). The thread-diameter ratio d / s is
    fitted to the front's straight-through points (the model's direct part depends on the geometry alone), then
    T_m and R_m to all training points. The model's matrices, front and back, are linear in the material for a
    fixed geometry (checked in the tests to 1e-6), so each geometry costs pywincalc three runs (four with a back
    R_m) and the material is fitted on their combination.
``two-lobe``
    The paper's macroscopic model from :mod:`fit` (``two-lobe`` in transmission, ``reflect-lobe`` in reflection),
    fitted to each trained block's training lights' patch-averaged points as ``weave-sim fit`` fits a Klems file;
    a block not trained on takes the other face's fit of its side.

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
#: The blocks of a Klems measurement (:data:`weave_sim.twin.measurement.BLOCKS`) -> their key in per-point value
#: dicts (:attr:`Baseline.values`): a front block's by its side, as the calibration keys them.
KEYS = {"front T": "T", "front R": "R", "back T": "back T", "back R": "back R"}
#: The blocks a baseline is trained on unless told: the front's.
DEFAULT_BLOCKS = ("front T", "front R")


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
        Block key (:data:`KEYS`: ``"T"``, ``"R"``, ``"back T"``, ``"back R"``) -> (n,) float, sr⁻¹: the prediction
        at each measured point of that block (:attr:`weave_sim.twin.measurement.SideData.data` order), for every
        block the measurement holds.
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


def _measured(measurement: Measurement) -> list:
    """The keys (:data:`KEYS`) of the blocks the measurement holds, in block order."""
    blocks = getattr(measurement, "blocks", None)
    names = list(blocks) if blocks is not None else ["front T"] + (["front R"] if measurement.reflection is not None
                                                                  else [])
    return [KEYS[n] for n in names if n in KEYS]


def _trained(measurement: Measurement, blocks) -> list:
    """The keys of the measured blocks among ``blocks`` (names), in block order."""
    wanted = {KEYS.get(b, b) for b in blocks}
    return [k for k in _measured(measurement) if k in wanted]


def _from_matrices(measurement: Measurement, matrices: dict) -> dict:
    """Per-point values of each measured block from ``{key: (n, n) matrix[o, i]}`` (blocks without a matrix left
    out)."""
    out = {}
    for key in _measured(measurement):
        if key in matrices:
            data = measurement.side(key).data
            out[key] = matrices[key][data.meta["outgoing_patch"], data.meta["incident_patch"]]
    return out


def lambertian(measurement: Measurement, train_lights, options: ObjectiveOptions = ObjectiveOptions(),
               blocks=DEFAULT_BLOCKS) -> Baseline:
    """The null model (module docstring), its three constants (four with the back reflection trained on) fitted to
    the training points of ``blocks`` in log space."""
    lam = measurement.projected_solid_angle
    n = lam.size
    eye = np.eye(n, dtype=bool)
    trained = _trained(measurement, blocks)
    back_r = "back R" in trained

    def matrices(x):
        t_b, f_t, f_r = 10.0 ** np.asarray(x[:3])
        f_rb = 10.0 ** x[3] if back_r else f_r
        t = np.where(eye, t_b / lam[:, None] + f_t, f_t)
        return {"T": t, "R": np.full((n, n), f_r), "back T": t, "back R": np.full((n, n), f_rb)}

    def loss(x):
        values = _from_matrices(measurement, matrices(x))
        return sum(_log_rms(values[s], measurement, s, measurement.side(s).points_of(train_lights), options) ** 2
                   for s in values if s in trained)

    normal = int(np.argmin(measurement.incidence_deg))
    t_b0 = max(float(measurement.straight_through()[normal]), 1e-6)
    t_hem = float(measurement.hemispherical(measurement.transmission.data.value)[normal])
    r_hem = (float(measurement.hemispherical(measurement.reflection.data.value, "R")[normal])
             if measurement.reflection is not None else 0.1)
    start = [t_b0, max(t_hem - t_b0, 1e-6) / np.pi, max(r_hem, 1e-6) / np.pi]
    if back_r:
        start.append(max(float(measurement.hemispherical(measurement.side("back R").data.value, "back R")[normal]),
                         1e-6) / np.pi)
    x0 = np.log10(start)
    x = _minimise(loss, x0, x0 - 3.0, x0 + 3.0)
    parameters = dict(zip(("T_b", "f_T", "f_R", "f_R_back"), 10.0 ** x))
    return Baseline("lambertian", parameters, _from_matrices(measurement, matrices(x)),
                    "one T_b on the straight-through patch at every incidence, uniform diffuse T and R"
                    + (" (the back's R its own)" if back_r else ""))


# ---------------------------------------------------------------------------------------
# WINDOW's woven-shade model (pywincalc)
# ---------------------------------------------------------------------------------------
def woven_shade_matrices(diameter_ratio: float, material_t: float, material_r: float,
                         material_r_back: float | None = None) -> dict:
    """pywincalc's Klems full-basis matrices of a woven shade, front and back, ``{"T", "R", "back T", "back R"}``
    (145, 145) each, sr⁻¹ (``matrix[o, i]``, the photopic band; the back's as a Klems file's back blocks hold
    them), for threads of ``diameter_ratio`` = d / s and a grey material of hemispherical transmittance
    ``material_t`` and reflectance ``material_r`` (on the back ``material_r_back``; None: the same)."""
    results = woven_shade_results(diameter_ratio, material_t, material_r, material_r_back)
    return {key: np.array(getattr(getattr(results, face), part).matrix)
            for key, face, part in (("T", "front", "transmittance"), ("R", "front", "reflectance"),
                                    ("back T", "back", "transmittance"), ("back R", "back", "reflectance"))}


def woven_shade_front(diameter_ratio: float, material_t: float, material_r: float):
    """pywincalc's photopic front results (``.transmittance`` / ``.reflectance`` with ``.matrix``,
    ``.direct_direct``, ``.direct_hemispherical``) of the woven shade of :func:`woven_shade_matrices`."""
    return woven_shade_results(diameter_ratio, material_t, material_r).front


def woven_shade_results(diameter_ratio: float, material_t: float, material_r: float,
                        material_r_back: float | None = None):
    """pywincalc's photopic system results (``.front``, ``.back``) of the woven shade of
    :func:`woven_shade_matrices`."""
    import pywincalc

    r_back = material_r if material_r_back is None else material_r_back
    if not DIAMETER_RATIO_BOUNDS[0] <= diameter_ratio <= DIAMETER_RATIO_BOUNDS[1]:
        raise InputError(f"thread diameter ratio {diameter_ratio:g} outside {DIAMETER_RATIO_BOUNDS}",
                         section="woven-shade")
    if material_t < 0 or min(material_r, r_back) < 0 or material_t + max(material_r, r_back) > 1:
        raise InputError(f"material T {material_t:g} and R {material_r:g} (back {r_back:g}) must be >= 0 with "
                         "T + R <= 1", section="woven-shade")
    optical = pywincalc.ProductDataOpticalDualBandHemispheric(
        solar_transmittance_front=material_t, solar_transmittance_back=material_t,
        solar_reflectance_front=material_r, solar_reflectance_back=r_back,
        visible_transmittance_front=material_t, visible_transmittance_back=material_t,
        visible_reflectance_front=material_r, visible_reflectance_back=r_back,
        thickness_meters=WOVEN_SPACING_M * diameter_ratio, ir_transmittance_front=0.0, ir_transmittance_back=0.0,
        emissivity_front=0.9, emissivity_back=0.9, flipped=False)
    geometry = pywincalc.WovenGeometry(WOVEN_SPACING_M * diameter_ratio, WOVEN_SPACING_M,
                                       2.0 * WOVEN_SPACING_M * diameter_ratio)
    layer = pywincalc.create_woven_shade(geometry, optical, None)
    system = pywincalc.GlazingSystem(solid_layers=[layer],
                                     bsdf_hemisphere=pywincalc.BSDFHemisphere.create(pywincalc.BSDFBasisType.FULL))
    return system.optical_method_results("PHOTOPIC").system_results


def woven_shade(measurement: Measurement, train_lights, options: ObjectiveOptions = ObjectiveOptions(),
                max_geometry_evaluations: int = 14, blocks=DEFAULT_BLOCKS) -> Baseline:
    """WINDOW's woven-shade model fitted to the training lights of ``blocks`` (module docstring)."""
    trained = _trained(measurement, blocks)
    back_r = "back R" in trained
    train = {s: measurement.side(s).points_of(train_lights) for s in _measured(measurement)}
    peak = train["T"] & (measurement.transmission.ballistic_weight > 0)

    def geometry_loss(x):
        values = _from_matrices(measurement, woven_shade_matrices(float(x[0]), 0.0, 0.0))
        return _log_rms(values["T"], measurement, "T", peak, options) ** 2

    ratio = float(_minimise(geometry_loss, [0.7], [DIAMETER_RATIO_BOUNDS[0]], [DIAMETER_RATIO_BOUNDS[1]],
                            max_geometry_evaluations)[0])
    base = woven_shade_matrices(ratio, 0.0, 0.0)
    unit_t = {k: v - base[k] for k, v in woven_shade_matrices(ratio, 0.5, 0.0).items()}
    # the front's R_m and, trained on the back's reflection, the back's apart (else one R_m for both faces)
    unit_r = {k: v - base[k] for k, v in woven_shade_matrices(ratio, 0.0, 0.5, 0.0 if back_r else None).items()}
    unit_rb = {k: v - base[k] for k, v in woven_shade_matrices(ratio, 0.0, 0.0, 0.5).items()} if back_r else None

    def matrices(t_m, r_m, r_b=None):
        out = {k: base[k] + 2.0 * t_m * unit_t[k] + 2.0 * r_m * unit_r[k] for k in base}
        if unit_rb is not None:
            out = {k: v + 2.0 * r_b * unit_rb[k] for k, v in out.items()}
        return out

    def loss(x):
        values = _from_matrices(measurement, matrices(*x))
        return sum(_log_rms(values[s], measurement, s, train[s], options) ** 2 for s in values if s in trained)

    x = _minimise(loss, [0.1, 0.5] + ([0.5] if back_r else []), [1e-4] * (2 + back_r), [0.999] * (2 + back_r))
    t_m, r_m = x[:2]
    r_b = x[2] if back_r else r_m
    scale = min(1.0, 1.0 / (t_m + max(r_m, r_b)))  # T_m + R_m <= 1 on each face
    t_m, r_m, r_b = t_m * scale, r_m * scale, r_b * scale
    parameters = {"diameter_ratio": ratio, "material_T": t_m, "material_R": r_m,
                  **({"material_R_back": r_b} if back_r else {})}
    return Baseline("woven-shade", parameters, _from_matrices(measurement, matrices(t_m, r_m, r_b)),
                    "WINDOW's woven-shade model (pywincalc): thread diameter / spacing and the material's T, R fitted"
                    + (" (the back's R its own)" if back_r else ""))


# ---------------------------------------------------------------------------------------
# The paper's two-lobe model (fit)
# ---------------------------------------------------------------------------------------
def _block_of(key: str) -> tuple[str, str]:
    """(side, face) of a block key (:data:`KEYS`)."""
    name = next(n for n, k in KEYS.items() if k == key)
    face, side = name.split()
    return side, face


def two_lobe(measurement: Measurement, train_lights, seed: int = 0, blocks=DEFAULT_BLOCKS) -> Baseline:
    """The paper's model fitted to each trained block's training lights' patch-averaged points (``two-lobe`` for T,
    ``reflect-lobe`` for R) and evaluated, patch-averaged, at every measured point of every block (a block not
    trained on with the other face's fit of its side; none: no values)."""
    from fit.fitting import fit_sweep

    bsdf = read_klems(measurement.source)
    train_max = float(np.max(measurement.incidence_deg[np.asarray(train_lights)])) + 1e-6
    models = {"T": "two-lobe", "R": "reflect-lobe"}
    fits, values, parameters = {}, {}, {}
    for key in _trained(measurement, blocks):
        side, face = _block_of(key)
        training = read_klems_sweep(bsdf, side, face, incidence_max_deg=train_max)
        fits[key] = fit_sweep(training, model=models[side], side=side, seed=seed)
        prefix = side if face == "front" else f"back_{side}"
        parameters.update({f"{prefix}_{k}": v for k, v in fits[key].values.items()})
    for key in _measured(measurement):
        side, face = _block_of(key)
        result = fits.get(key, fits.get(KEYS[f"{'back' if face == 'front' else 'front'} {side}"]))
        if result is None:
            continue
        every = read_klems_sweep(bsdf, side, face, incidence_max_deg=float(measurement.incidence_deg.max()))
        predicted = result.predict(every)
        data = measurement.side(key).data
        lookup = {(i, o): k for k, (i, o) in enumerate(zip(every.meta["incident_patch"], every.meta["outgoing_patch"]))}
        values[key] = np.array([predicted[lookup[(i, o)]] for i, o in
                                zip(data.meta["incident_patch"], data.meta["outgoing_patch"])])
    return Baseline("two-lobe", parameters, values, "the paper's two-lobe model (T) and reflect-lobe (R), from fit")


def fit_baselines(measurement: Measurement, train_lights, options: ObjectiveOptions = ObjectiveOptions(),
                  which=("lambertian", "woven-shade", "two-lobe"), blocks=None) -> list[Baseline]:
    """Every baseline in ``which``, fitted to ``train_lights`` (indices into ``measurement.lights``) on ``blocks``
    (names: ``"front T"``, ...; None: :data:`DEFAULT_BLOCKS`), each predicting every block the measurement holds."""
    if measurement.kind != "klems":
        raise InputError("baselines need a Klems measurement (a basis to hold the matrices); this is a sweep",
                         file=measurement.source)
    blocks = DEFAULT_BLOCKS if blocks is None else tuple(blocks)
    makers = {"lambertian": lambda: lambertian(measurement, train_lights, options, blocks),
              "woven-shade": lambda: woven_shade(measurement, train_lights, options, blocks=blocks),
              "two-lobe": lambda: two_lobe(measurement, train_lights, blocks=blocks)}
    unknown = [w for w in which if w not in makers]
    if unknown:
        raise InputError(f"unknown baseline(s) {', '.join(unknown)}: choose from {', '.join(makers)}",
                         section="baselines")
    return [makers[w]() for w in which]


def score(values: dict, measurement: Measurement, lights, options: ObjectiveOptions = ObjectiveOptions()) -> dict:
    """log₁₀ RMS (:func:`fit.metrics.metrics`) of per-point ``values`` ``{block key: (n,)}`` on ``lights``, per
    block key."""
    out = {}
    for side, v in values.items():
        points = measurement.side(side).points_of(lights)
        if points.any():
            out[side] = metrics(np.maximum(v[points], 1e-300), measurement.side(side).data.subset(points),
                                options)["log10_rms"]
    return out
