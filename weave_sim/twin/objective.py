"""The calibration's objective: the draft simulated at a measurement's configurations (:class:`Simulator`,
:class:`Prediction`) and its log₁₀ residuals against the measured values, block by block
(:func:`block_groups`: the points, the straight-through peak, the hemispherical energy; :func:`peak_residuals`,
the geometry stage's), with the fitter's rules (:mod:`fit.objective`). The calibration that minimises it:
:mod:`weave_sim.twin.calibrate`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fit.objective import ObjectiveOptions, log10_residual, usable_points
from weave_sim.twin.measurement import BLOCKS, Measurement, SideData, block_name
from weave_sim.twin.parameters import calibrated_draft
from weave.draft import Draft

if TYPE_CHECKING:  # annotations only: the calibration imports this module
    from weave_sim.twin.calibrate import CalibrationSettings


def value_key(block: str) -> str:
    """The key of a block in per-point value dicts (predictions, baselines' values, the report's ``simulated`` and
    ``hemispherical``): a front block's by its side alone (``"T"``, ``"R"``, as they were keyed before the back
    blocks were read), a back block's by its name (``"back T"``)."""
    name = block_name(block)
    return name.split()[1] if name.startswith("front") else name


@dataclass
class Prediction:
    """Simulated values at a side's measured points (NaN where the light was not simulated)."""

    value: np.ndarray
    stderr: np.ndarray


class Simulator:
    """Simulates a draft, with parameter values, at a measurement's configurations."""

    def __init__(self, draft: Draft, measurement: Measurement, settings: CalibrationSettings,
                 variant: str | None = None):
        self.draft, self.measurement, self.settings, self.variant = draft, measurement, settings, variant

    def simulate(self, values: dict, lights: np.ndarray, walks: int, seed: int,
                 reflection: bool = False, blocks=None) -> dict:
        """``{"T": Prediction, "R": Prediction}`` (R only when asked and measured) for ``lights`` (indices): the
        front's; with ``blocks`` (names, :data:`weave_sim.twin.measurement.BLOCKS`) those of them the measurement
        holds, keyed by :func:`value_key` (``"T"``, ``"R"``, ``"back T"``, ``"back R"``). Each face is one trace
        with its T and R cameras together: the front on the draft with ``values``, the back on that draft
        turned over (:func:`weave.turnover.turned_over`), each built anew for these values."""
        m = self.measurement
        if blocks is None:
            blocks = ("front T", "front R") if reflection else ("front T",)
        wanted = [name for name in BLOCKS if name in {block_name(b) for b in blocks} and m.side(name) is not None]
        out = {}
        for face in ("front", "back"):
            sides = {value_key(name): m.side(name) for name in wanted if name.startswith(face)}
            if sides:
                out.update(self._simulate_face(values, face, sides, lights, walks, seed))
        return out

    def _simulate_face(self, values: dict, face: str, sides: dict, lights: np.ndarray, walks: int,
                       seed: int) -> dict:
        """One trace of ``face`` (its fabric: :meth:`_fabric`) with the cameras of ``sides`` (key -> SideData):
        key -> :class:`Prediction`."""
        from sim.ballistic import ballistic_transmittance
        from sim.tracer import trace  # loads Dr.Jit: here, so that `weave-sim calibrate --help` does not

        m = self.measurement
        fabric = self._fabric(values, face)
        samples = {name: side.samples() for name, side in sides.items()}
        cams = np.concatenate([directions for directions, _ in samples.values()])
        tally = trace(fabric.scene, m.lights[lights], cams, int(walks), seed=int(seed), lights="shared",
                      nee_cameras=min(self.settings.nee_cameras, len(cams)))
        t_b = np.asarray(ballistic_transmittance(fabric.scene, m.lights[lights], self.settings.ballistic_rays))
        local = np.full(len(m.lights), -1)
        local[lights] = np.arange(len(lights))
        out, offset = {}, 0
        for name, side in sides.items():
            directions, weights = samples[name]
            n_cams, q = weights.shape
            block = slice(offset, offset + n_cams * q)
            offset += n_cams * q
            # the patch average: weighted mean of its sample directions (their errors taken as independent)
            f = np.einsum("lcq,cq->lc", tally.f_scattered[:, block].reshape(-1, n_cams, q), weights)
            e = np.sqrt(np.einsum("lcq,cq->lc", tally.f_stderr[:, block].reshape(-1, n_cams, q) ** 2, weights ** 2))
            li = local[side.light_index]
            ok = li >= 0
            value, err = np.full(li.size, np.nan), np.full(li.size, np.nan)
            value[ok] = f[li[ok], side.camera_index[ok]] + side.ballistic_weight[ok] * t_b[li[ok]]
            err[ok] = e[li[ok], side.camera_index[ok]]
            out[name] = Prediction(value=value, stderr=err)
        return out

    def ballistic(self, values: dict, lights: np.ndarray, face: str = "front") -> np.ndarray:
        """T_b (the unscattered transmittance) of the tile with ``values`` for ``lights`` (indices), (len(lights),),
        light arriving at ``face``."""
        from sim.ballistic import ballistic_transmittance

        return np.asarray(ballistic_transmittance(self._fabric(values, face).scene, self.measurement.lights[lights],
                                                  self.settings.ballistic_rays))

    def _fabric(self, values: dict, face: str = "front"):
        """The draft with ``values`` (for the back, turned over: light on +z in the turned-over frame), prepared
        (tile and tracer scene; its default warnings silenced). Nothing is cached: the fabric depends on the values."""
        from sim.pipeline import prepare_fabric

        draft = calibrated_draft(self.draft, values)
        if face == "back":
            from weave.turnover import turned_over

            draft = turned_over(draft)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return prepare_fabric(draft, variant=self.variant)


def peak_residuals(t_b: np.ndarray, measurement: Measurement, lights: np.ndarray,
                   options: ObjectiveOptions, block: str = "front T") -> np.ndarray:
    """log₁₀ residuals of the ballistic part alone at each light's straight-through points (those
    where the ballistic weight is at least half its largest for that light) of a T ``block``: the
    geometry stage's.

    The scattered light there is left out: on a screen's straight-through patch it is a few per
    cent of the ballistic part's T_b / Λ, so this fits the openness and how it falls with incidence.
    """
    side = measurement.side(block)
    local = np.full(len(measurement.lights), -1)
    local[lights] = np.arange(len(lights))
    li = local[side.light_index]
    top = np.zeros(len(measurement.lights))
    np.maximum.at(top, side.light_index, side.ballistic_weight)
    points = (li >= 0) & (side.ballistic_weight > 0) & (side.ballistic_weight >= 0.5 * top[side.light_index])
    value = np.full(li.size, np.nan)
    value[points] = side.ballistic_weight[points] * t_b[li[points]]
    r = residuals(Prediction(value=value, stderr=np.zeros(li.size)), side, points, options)
    return r / math.sqrt(max(r.size, 1))


def residuals(prediction: Prediction, side: SideData, points: np.ndarray, options: ObjectiveOptions) -> np.ndarray:
    """log₁₀ residuals, simulated against measured, at ``points`` (a mask of measured points with
    a simulated value) above the measurement's noise floor.

    Unweighted, as the log₁₀ RMS the calibration is judged by: weighting by the simulation's own
    error would reward parameters whose simulation is noisier. A simulated value below its own
    standard error counts as that error (one photon's worth of evidence, not zero: its log stays
    finite). Censored measured points only count on their open side (:mod:`fit.objective`).
    """
    data = side.data
    use = points & usable_points(data, options)
    v = data.value[use]
    m, e = prediction.value[use], np.nan_to_num(prediction.stderr[use])
    floor = max(float(np.nanmax(prediction.value[points])) * 1e-9, 1e-300) if points.any() else 1e-300
    r = log10_residual(np.maximum(np.maximum(m, e), floor), v)
    r = np.where(data.clipped[use], np.minimum(r, 0.0), r)
    if data.below_floor is not None:
        r = np.where(data.below_floor[use], np.maximum(r, 0.0), r)
    return r


def objective_residuals(prediction: Prediction, measurement: Measurement, lights: np.ndarray,
                        options: ObjectiveOptions, reflection: Prediction | None = None) -> np.ndarray:
    """The calibration's residual vector on ``lights`` (:func:`objective_groups`, concatenated)."""
    return np.concatenate(list(objective_groups(prediction, measurement, lights, options, reflection).values()))


def objective_groups(prediction: Prediction, measurement: Measurement, lights: np.ndarray,
                     options: ObjectiveOptions, reflection: Prediction | None = None) -> dict:
    """:func:`block_groups` of the front transmission ``prediction`` and, where given, the front ``reflection``
    (trained as :func:`block_groups` says: a measured R block on its points and energy, a model one on its
    energy)."""
    predictions = {"T": prediction, **({"R": reflection} if reflection is not None else {})}
    blocks = ("front T",) + (("front R",) if reflection is not None and measurement.reflection is not None else ())
    return block_groups(predictions, measurement, lights, options, blocks)


#: Every trained block weighs this many groups' worth in the loss, shared equally by its groups: what the front
#: transmission's three (points, peak, energy) weigh, so that a file with a front transmission alone has the loss
#: it had before the other blocks were trained on.
BLOCK_WEIGHT = 3.0


def block_groups(predictions: dict, measurement: Measurement, lights: np.ndarray, options: ObjectiveOptions,
                 blocks) -> dict:
    """The calibration's residual vector on ``lights``, group by group (name -> residuals): ½ Σ of
    their squares is the loss.

    Per trained block (``blocks``, :data:`weave_sim.twin.measurement.BLOCKS`; ``predictions`` keyed by
    :func:`value_key`), each group divided by √(its size), so a mean square: ``points``, the point
    residuals (:func:`residuals`); for a T block ``peak``, those of the straight-through points alone
    (where the ballistic part lands: the peak that pins the openness, a few points among the ~145 of
    each light); and, for a Klems file, ``energy``, the log₁₀ ratio of simulated to measured
    hemispherical T or R per light. The front transmission's groups are named ``points``, ``peak``,
    ``energy``, another block's after it (``"back T points"``, ``"front R energy"``). Each block
    weighs the same (:data:`BLOCK_WEIGHT`), its groups equally, so the loss is
    ½ Σ_blocks (3 / groups) Σ_groups mean square. Where a block is a model
    (:attr:`Measurement.model_blocks`: a straight-through term plus uniform diffuse light) its
    angular points say nothing and are left out (no ``points``): a model T block keeps its peak and
    energy, a model R block its energy.
    """
    groups = {}
    for name in (block_name(b) for b in blocks):
        side, pred = measurement.side(name), predictions.get(value_key(name))
        if side is None or pred is None:
            continue
        points = side.points_of(lights)
        own = {}
        model = name in measurement.model_blocks or (name.startswith("front") and name[-1] in measurement.model_sides)
        if not model:
            r = residuals(pred, side, points, options)
            own["points"] = r / math.sqrt(max(r.size, 1))
        if name.endswith("T"):
            peak = residuals(pred, side, points & (side.ballistic_weight > 0), options)
            if peak.size:
                own["peak"] = peak / math.sqrt(peak.size)
        energy = _energy_residuals(pred, measurement, lights, name)
        if energy is not None:
            own["energy"] = energy
        scale = math.sqrt(BLOCK_WEIGHT / max(len(own), 1))
        for group, r in own.items():
            groups[group if name == "front T" else f"{name} {group}"] = r if scale == 1.0 else r * scale
    return groups


def _energy_residuals(prediction: Prediction, measurement: Measurement, lights: np.ndarray, side: str):
    """log₁₀ (simulated / measured) hemispherical T or R per light of ``lights`` (those measured above 0) of a
    side or block, divided by √(their number); None without patch solid angles (a sweep)."""
    measured = measurement.hemispherical(measurement.side(side).data.value, side)
    if measured is None:
        return None
    simulated = measurement.hemispherical(np.nan_to_num(prediction.value), side)
    m, s_ = measured[lights], simulated[lights]
    ok = m > 0
    return log10_residual(s_[ok], m[ok]) / math.sqrt(max(int(ok.sum()), 1))
