"""How well a twin, and each baseline beside it, scores against the measurement: the log₁₀ RMS on the training,
held-out and reflection sets (:func:`score_sets`) and per block (:func:`block_scores`), by part of the outgoing
hemisphere (:func:`point_parts`, :func:`score_parts`), the back face predicted from the front
(:func:`face_to_face`), the twin's own Monte Carlo standard errors (:func:`twin_stderrs`) and the comparison with
the baselines (:func:`comparison`), the hemispherical T and R per ring, and the per-point tables
(:func:`point_table`, :func:`points_csv`). The calibration they score: :mod:`weave_sim.twin.calibrate`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from fit.metrics import metrics
from fit.objective import ObjectiveOptions, log10_residual, usable_points
from weave_sim.twin.measurement import Measurement, SideData, block_name
from weave_sim.twin.objective import Prediction, value_key

if TYPE_CHECKING:  # annotations only: the calibration imports this module
    from weave_sim.twin.calibrate import CalibrationContext, CalibrationSettings


def side_metrics(prediction: Prediction, side: SideData, points: np.ndarray, options: ObjectiveOptions) -> dict:
    """:func:`fit.metrics.metrics` of the simulated values over ``points`` (log₁₀ RMS, ...)."""
    if not points.any():
        return {}
    data = side.data.subset(points)
    figures = metrics(np.maximum(prediction.value[points], 1e-300), data, options)
    return {k: v for k, v in figures.items() if not isinstance(v, dict) or k.startswith("log10_rms_by")}


def block_scores(values: dict, ctx: CalibrationContext) -> dict:
    """Each block's scores (``metrics["blocks"]``) from per-point ``values`` (keyed by :func:`value_key`): block ->
    ``trained`` (bool), ``train`` (lights up to ``train_max_deg``) and ``held_out`` (above it, up to
    ``incidence_max_deg``), each :func:`side_metrics` (``log10_rms``, ``points``, ...); for a block not trained
    also ``predicted`` (every light up to ``incidence_max_deg``); and ``parts``: part (:func:`point_parts`) -> set
    (``train``, ``held_out``, ``predicted``) -> log10 RMS (None: no usable point)."""
    m, out = ctx.measurement, {}
    sets = {"train": ctx.train, "held_out": np.flatnonzero(m.incidence_deg > ctx.settings.train_max_deg + 1e-9),
            "predicted": np.arange(len(m.lights))}
    for name, side in m.blocks.items():
        if value_key(name) not in values:
            continue
        pred = Prediction(value=np.asarray(values[value_key(name)], dtype=float), stderr=np.zeros(side.data.value.size))
        trained = name in ctx.blocks
        scored = {k: side.points_of(lights) for k, lights in sets.items() if trained is False or k != "predicted"}
        entry = {"trained": trained,
                 **{k: side_metrics(pred, side, points, ctx.options) for k, points in scored.items()}}
        labels = point_parts(m, name)
        entry["parts"] = {part: {k: side_metrics(pred, side, points & (labels == part), ctx.options).get("log10_rms")
                                 for k, points in scored.items()} for part in ("peak", "halo", "rest")}
        out[name] = entry
    return out


def face_to_face(ctx: CalibrationContext, blocks: dict, hemispherical: dict) -> dict | None:
    """Trained on the front's blocks alone, with back blocks measured (else None): the back predicted. Keys:
    ``trained`` (the blocks), ``"back T"`` (``predicted``: its log10 RMS over every light up to
    ``incidence_max_deg``, and its ``points``: the face-to-face prediction, which reciprocity ties to the front's
    transmission) and ``"back R"`` (the same, ``reported``: a face finished otherwise reflects otherwise, which
    the front cannot say), and ``faces``: the hemispherical T and R at normal incidence per face, ``measured`` and
    ``twin`` (``front``, ``back``, ``back_over_front``): how different the faces are."""
    m = ctx.measurement
    front = tuple(n for n in m.blocks if n.startswith("front"))
    back = [n for n in m.blocks if n.startswith("back")]
    if not back or ctx.blocks != front:
        return None
    out = {"trained": list(front)}
    for name in back:
        figures = blocks.get(name, {}).get("predicted", {})
        out[name] = {"predicted" if name.endswith("T") else "reported": figures.get("log10_rms"),
                     "points": figures.get("points"), "incidence_max_deg": ctx.settings.incidence_max_deg}
    normal = f"{float(np.min(np.round(m.incidence_deg, 6))):g}"
    faces = {}
    for side in ("T", "R"):
        rings = [hemispherical.get(value_key(f"{face} {side}"), {}).get(normal) for face in ("front", "back")]
        if None in rings:
            continue
        faces[side] = {
            who: {"front": rings[0][key], "back": rings[1][key],
                  "back_over_front": rings[1][key] / rings[0][key] if rings[0][key] > 0 else None}
            for who, key in (("measured", "measured"), ("twin", "simulated"))}
    out["faces"] = {"incidence_deg": float(normal), **faces}
    return out


#: The sets the twin (and each baseline) is scored on: name -> (side, which lights: "train", "held" or "all").
SCORED_SETS = {"train": ("T", "train"), "held_out": ("T", "held"), "reflection": ("R", "all")}
#: The sets a baseline is compared with the twin on: what the twin was not trained on.
HELD_OUT_SETS = ("held_out", "reflection")


def _set_points(ctx: CalibrationContext, which: str, side: SideData) -> np.ndarray:
    """Mask of ``side``'s points on the lights of ``which`` (:data:`SCORED_SETS`)."""
    m = ctx.measurement
    lights = {"train": ctx.train, "held": np.flatnonzero(m.incidence_deg > ctx.settings.train_max_deg + 1e-9),
              "all": np.arange(len(m.lights))}[which]
    return side.points_of(lights)


def score_sets(values: dict, ctx: CalibrationContext, within: dict | None = None) -> dict:
    """:func:`side_metrics` of per-point ``values`` (side -> (n,), sr⁻¹) on each of :data:`SCORED_SETS` the
    measurement and ``values`` have, restricted to the points of ``within`` (side -> mask) where given:
    the same points and metric for the twin and the baselines."""
    out = {}
    for name, (side_name, which) in SCORED_SETS.items():
        side = ctx.measurement.side(side_name)
        if side is None or side_name not in values:
            continue
        points = _set_points(ctx, which, side) & (within[side_name] if within else True)
        pred = Prediction(value=np.asarray(values[side_name], dtype=float), stderr=np.zeros(side.data.value.size))
        out[name] = side_metrics(pred, side, points, ctx.options)
    return out


#: Outgoing directions within this angle of the straight-through direction (T) or the mirror direction (R), the
#: peak's own patch aside, are the halo in the scores by part (:func:`point_parts`).
HALO_DEG = 15.0


def point_parts(measurement: Measurement, side_name: str) -> np.ndarray:
    """Each point's part of the outgoing hemisphere, (n,) str: ``"peak"`` (T: the straight-through patch, where the
    ballistic part lands; R: the patch nearest the mirror direction), ``"halo"`` (other patches within
    :data:`HALO_DEG` of that direction) or ``"rest"``. ``side_name``: a side (the front's) or a block (a back
    block's directions are in the turned-over frame, its lights too)."""
    side = measurement.side(side_name)
    transmission = block_name(side_name).endswith("T")
    light = measurement.lights[side.light_index]
    if transmission:
        centre = -light
    else:
        centre = light * np.array([-1.0, -1.0, 1.0])
    cos = np.clip(np.einsum("nk,nk->n", side.cameras[side.camera_index], centre), -1.0, 1.0)
    if transmission:
        peak = side.ballistic_weight > 0
    else:
        nearest = np.full(len(measurement.lights), -np.inf)
        np.maximum.at(nearest, side.light_index, cos)
        peak = cos >= nearest[side.light_index]
    halo = ~peak & (cos >= math.cos(math.radians(HALO_DEG)))
    return np.where(peak, "peak", np.where(halo, "halo", "rest"))


def score_parts(values: dict, ctx: CalibrationContext) -> dict:
    """:func:`score_sets` of ``values`` in each part (:func:`point_parts`): part -> set -> log10 RMS (None: no
    usable point there)."""
    parts = {name: point_parts(ctx.measurement, name) for name in ("T", "R") if ctx.measurement.side(name) is not None}
    out = {}
    for part in ("peak", "halo", "rest"):
        figures = score_sets(values, ctx, within={name: labels == part for name, labels in parts.items()})
        out[part] = {k: v.get("log10_rms") for k, v in figures.items()}
    return out


def baseline_scores(ctx: CalibrationContext, baselines: list) -> dict:
    """Each baseline's report entry: name -> ``parameters``, ``note``, ``metrics`` (the twin's keys, the same
    points: :func:`score_sets`, with ``blocks``: :func:`block_scores`) and ``parts`` (:func:`score_parts`)."""
    return {b.name: {"parameters": b.parameters, "note": b.note,
                     "metrics": {**score_sets(b.values, ctx), "blocks": block_scores(b.values, ctx)},
                     "parts": score_parts(b.values, ctx)} for b in baselines}


#: A comparison is a tie when the twin's and the baseline's log10 RMS differ by less than this many of the twin's
#: standard errors (its own Monte Carlo noise: :func:`log10_rms_stderr`).
TIE_STDERRS = 2.0


def log10_rms_stderr(simulated, stderr, measured) -> float:
    """The standard error of the log₁₀ RMS of ``simulated`` against ``measured`` (same points, (n,), sr⁻¹) that the
    simulation's own noise (each point's Monte Carlo standard error ``stderr``) gives, by first-order propagation:
    r_i = log₁₀ s_i − log₁₀ m_i carries e_i / (s_i ln 10), the RMS ρ = √(Σ r_i² / n) moves by r_i / (n ρ) per unit
    of r_i, so SE(ρ) = √(Σ (r_i e_i / (s_i ln 10))²) / (n ρ). A point simulated below its own standard error counts
    s_i = e_i (its log error then 1 / ln 10, about 0.43 decades, not unbounded). Points are independent (the final
    simulation's walks are shared between cameras, whose correlation this leaves out). 0 for no point or ρ = 0."""
    s, e, m = (np.asarray(a, dtype=float) for a in (simulated, stderr, measured))
    if s.size == 0:
        return 0.0
    e = np.nan_to_num(e)
    r = log10_residual(np.maximum(s, 1e-300), m)
    rho = float(np.sqrt(np.mean(r ** 2)))
    if rho == 0.0:
        return 0.0
    log_err = e / (np.maximum(np.maximum(s, e), 1e-300) * math.log(10.0))
    return float(np.sqrt(np.sum((r * log_err) ** 2)) / (s.size * rho))


def set_stderr(prediction: Prediction, side: SideData, points: np.ndarray,
               options: ObjectiveOptions = ObjectiveOptions()) -> float | None:
    """:func:`log10_rms_stderr` over the points :func:`side_metrics` scores on ``points`` (the same usable,
    uncensored points); None where it scores none."""
    from fit.objective import censored_points

    if not points.any():
        return None
    data = side.data.subset(points)
    use = usable_points(data, options) & ~censored_points(data)
    if not use.any():
        return None
    return log10_rms_stderr(prediction.value[points][use], prediction.stderr[points][use], data.value[use])


def twin_stderrs(measurement: Measurement, prediction: dict, settings: CalibrationSettings,
                 options: ObjectiveOptions = ObjectiveOptions()) -> dict:
    """The twin's standard error (:func:`set_stderr`) on each of :data:`SCORED_SETS`, and on each block's
    ``held_out`` and ``predicted`` sets (keyed ``"back T predicted"``, :func:`comparison`), from the final
    simulation's ``prediction`` (keyed by :func:`value_key`, of :class:`Prediction`): set -> SE (None: no points)."""
    train = measurement.incidence_deg <= settings.train_max_deg + 1e-9
    lights = {"train": np.flatnonzero(train), "held": np.flatnonzero(~train), "all": np.arange(len(measurement.lights))}
    out = {}
    for name, (side_name, which) in SCORED_SETS.items():
        side = measurement.side(side_name)
        if side is None or side_name not in prediction:
            continue
        out[name] = set_stderr(prediction[side_name], side, side.points_of(lights[which]), options)
    for block, side in measurement.blocks.items():
        if value_key(block) in prediction:
            for name, which in (("held_out", "held"), ("predicted", "all")):
                out[f"{block} {name}"] = set_stderr(prediction[value_key(block)], side, side.points_of(lights[which]),
                                                    options)
    return out


def comparison(metrics: dict, baselines: dict, stderr: dict | None = None) -> dict:
    """Per held-out set (:data:`HELD_OUT_SETS`) and baseline: ``twin`` and ``baseline`` (their log10 RMS),
    ``twin_stderr`` (the twin's own Monte Carlo noise on it, ``stderr[set]``: :func:`twin_stderrs`; None where not
    given, then taken as 0), ``verdict`` (``"better"`` where the twin's is lower by at least :data:`TIE_STDERRS`
    standard errors, ``"worse"`` where higher by that, else ``"tie"``) and ``twin_better`` (the verdict is
    ``"better"``); ``verdict`` and ``twin_better`` None where either has no figure. The baselines are
    deterministic (fixed starts, no Monte Carlo), so the twin's noise is all the difference carries.

    With per-block metrics (``metrics["blocks"]``, the baselines' too) also each block's set the twin was not
    trained on, keyed ``"<block> held_out"`` (a trained block's incidences above the training limit) or ``"<block>
    predicted"`` (a block not trained on, every incidence: the face-to-face prediction); ``reflection`` (the front
    reflection over every incidence) is then compared only where the front reflection was not trained on."""
    blocks = metrics.get("blocks") or {}
    sets = {name: (lambda figures, name=name: figures.get(name)) for name in HELD_OUT_SETS
            if not (name == "reflection" and (blocks.get("front R") or {}).get("trained"))}
    for block, entry in blocks.items():
        part = "held_out" if entry.get("trained") else "predicted"
        sets[f"{block} {part}"] = (lambda figures, block=block, part=part:
                                   ((figures.get("blocks") or {}).get(block) or {}).get(part))
    out = {}
    for name, pick in sets.items():
        twin = (pick(metrics) or {}).get("log10_rms")
        if twin is None:
            continue
        se = (stderr or {}).get(name)
        rows = {}
        for baseline, entry in baselines.items():
            theirs = (pick(entry["metrics"]) or {}).get("log10_rms")
            verdict = None
            if theirs is not None:
                margin = TIE_STDERRS * (se or 0.0)
                verdict = "better" if twin < theirs - margin else "worse" if twin > theirs + margin else "tie"
            rows[baseline] = {"twin": twin, "twin_stderr": se, "baseline": theirs, "verdict": verdict,
                              "twin_better": None if verdict is None else verdict == "better"}
        out[name] = rows
    return out


def point_table(ctx: CalibrationContext, twin: dict, baselines: list) -> list:
    """Every scored point of every block the twin predicts (``twin`` keyed by :func:`value_key`), a row each
    (CALIBRATED.points.csv): ``side``, ``block`` (``"front T"``, ...), the light (incidence, azimuth, Klems incident
    patch; a back block's azimuths in the turned-over frame), the camera (elevation, azimuth, Klems outgoing patch),
    ``part`` (:func:`point_parts`), ``set`` (a trained block's ``train`` or ``held_out``; a block not trained:
    ``predicted``), ``measured``, ``twin`` and one column per baseline, sr⁻¹ (``nan`` where a baseline has no
    value: the baselines are the front's)."""
    m, rows = ctx.measurement, []
    held = m.incidence_deg > ctx.settings.train_max_deg + 1e-9
    for side_name, value in twin.items():
        side, block = m.side(side_name), block_name(side_name)
        d, parts = side.data, point_parts(m, side_name)
        incident = d.meta.get("incident_patch", side.light_index)
        outgoing = d.meta.get("outgoing_patch", side.camera_index)
        for k in range(d.value.size):
            light = side.light_index[k]
            row = {"side": block[-1], "block": block,
                   "light_incidence_deg": round(float(m.incidence_deg[light]), 4),
                   "light_azimuth_deg": round(float(d.light_azimuth_deg[k]), 4), "incident_patch": int(incident[k]),
                   "camera_elevation_deg": round(float(d.camera_elevation_deg[k]), 4),
                   "camera_azimuth_deg": round(float(d.camera_azimuth_deg[k]), 4), "outgoing_patch": int(outgoing[k]),
                   "part": str(parts[k]),
                   "set": ("held_out" if held[light] else "train") if block in ctx.blocks else "predicted",
                   "measured": float(d.value[k]), "twin": float(value[k])}
            row.update({b.name: float(b.values[side_name][k]) if side_name in b.values else math.nan
                        for b in baselines})
            rows.append(row)
    return rows


def points_csv(rows: list) -> str:
    """The per-point table (:func:`point_table`) as CSV text, a header line first (values to 6 significant
    digits; ``nan`` where a light was not simulated)."""
    import csv
    import io

    if not rows:
        return ""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: f"{v:.6g}" if isinstance(v, float) else v for k, v in row.items()})
    return out.getvalue()


def _hemispherical(measurement: Measurement, final: dict) -> dict:
    """Hemispherical T and R per incidence ring of every block simulated (keyed by :func:`value_key`: ``"T"``,
    ``"R"``, ``"back T"``, ``"back R"``), measured against simulated (Klems files): ring -> ``measured``,
    ``simulated``, ``relative_difference``."""
    out = {}
    for side in final:
        data = measurement.side(side)
        if data is None or side not in final:
            continue
        measured = measurement.hemispherical(data.data.value, side)
        simulated = measurement.hemispherical(final[side].value, side)
        if measured is None:
            continue
        rings = {}
        for inc in np.unique(np.round(measurement.incidence_deg, 6)):
            sel = np.isclose(measurement.incidence_deg, inc)
            mv, sv = float(np.nanmean(measured[sel])), float(np.nanmean(simulated[sel]))
            rings[f"{inc:g}"] = {"measured": mv, "simulated": sv,
                                 "relative_difference": sv / mv - 1 if mv > 0 else None}
        out[side] = rings
    return out


def worst_ring(rings: dict, max_deg: float | None = None) -> tuple[float, str] | None:
    """The ring of one block's hemispherical figures (``rings``: one entry of :func:`_hemispherical`, incidence key
    -> ``relative_difference``, ...) farthest from the measurement, as (|relative difference|, its incidence key):
    the rings without a difference (nothing measured) left out, and those above ``max_deg`` degrees where it is
    given; of equal differences, the larger key. None where no ring is left."""
    off = [(abs(v["relative_difference"]), k) for k, v in rings.items()
           if v.get("relative_difference") is not None and (max_deg is None or float(k) <= max_deg + 1e-9)]
    return max(off) if off else None


def _table(measurement: Measurement, final: dict) -> dict:
    """The final simulated values per side, point by point beside the measured ones."""
    out = {}
    for side, pred in final.items():
        d = measurement.side(side).data
        out[side] = {"light_incidence_deg": (90.0 - d.light_elevation_deg).round(4).tolist(),
                     "light_azimuth_deg": d.light_azimuth_deg.round(4).tolist(),
                     "camera_elevation_deg": d.camera_elevation_deg.round(4).tolist(),
                     "camera_azimuth_deg": d.camera_azimuth_deg.round(4).tolist(),
                     "measured": d.value.tolist(), "simulated": np.nan_to_num(pred.value).tolist(),
                     "stderr": np.nan_to_num(pred.stderr).tolist()}
    return out
