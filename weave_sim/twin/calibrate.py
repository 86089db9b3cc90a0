"""Calibrate a draft's yarns to a measured fabric: the simulated twin of a measurement.

``calibrate(measured, draft)`` fits the draft's yarn parameters with nlopt so that the
simulated BSSTDF at the measured configurations (:mod:`weave_sim.twin.measurement`) matches the
measured one, with the fitter's rules (:mod:`fit.objective`): log₁₀ residuals
r = log₁₀ m − log₁₀ v, the measurement's noise floor and censoring, least squares; the loss
adds to their mean square that of the straight-through points and that of the hemispherical
transmittance (or reflectance) per light, for every block it trains on
(:attr:`CalibrationSettings.train_blocks`: by default every block the file has, front and back,
T and R, each weighing the same: :func:`block_groups`; the back face simulated on the draft
turned over). The ballistic part comes from the geometry
(:func:`sim.ballistic.ballistic_transmittance`), so the straight-through peak pins the openness.

Parameters (:data:`PARAMETERS`): the cover of each yarn system (thickness / spacing), and
σ_t, albedo and g shared by both systems; on request the fill, the flattening (the yarns'
width-to-height ratio) and the section exponent (how square the yarns' shoulders are), which set
how the openness falls with incidence, and the fibre fuzz (:class:`sim.optics.Fuzz`: its optical
depth and layer height in mean yarn thicknesses, its g; its albedo is the yarns') and the coating
(:class:`sim.optics.Coating`: the index and the gloss of a thin film that reflects light off the
yarns). The scattered part of a Klems patch is the mean over a few directions across it
(:data:`weave_sim.twin.measurement.CAMERA_QUADRATURE`), as the measured patch average is. The
BSSTDF is unchanged when every length is scaled by s and σ_t by 1/s, so the spacing and σ_t are
not separately determined: the draft's spacing is kept and σ_t is relative to it (the report
says so).

The objective is stochastic. Every evaluation of one stage uses the same seed (common random
numbers, so the optimiser sees a function, not noise), and the photon budget rises as the
search narrows: first, deterministic, the geometry stage (:func:`_geometry_stage`: the gap
parameters fitted to the straight-through points by the ballistic part of opaque yarns), with σ_t free
the gaps along the straight-through valley (:func:`weave_sim.twin.gap_valley.valley_stage`: the gaps that fit
those points at each optical depth of the yarns, which the points alone do not fix), then a
quasi-random design of the optics at each gap geometry it carried on, the gaps riding its valley
(:func:`_design_stage`), then
BOBYQA over the optics from each of the design's best few points (:func:`_local_searches`: the
loss can have more than one basin), with the fuzz or the coating free BOBYQA over them alone from
the best of them (:func:`_surface_stage`: the bare yarns first, which they extend), then BOBYQA
over every free parameter from the best point, with more walks and a smaller step
(:func:`_refinement`; :attr:`CalibrationSettings.hold_geometry`). While searching, only a subset
of the training lights is simulated (the normal and four azimuths per training ring:
:func:`search_lights`). σ_t moves as the optical depth across a mean yarn
(:data:`~weave_sim.twin.parameters.OPTICAL_DEPTH_BOX`), which keeps it from trading with the covers. At the optimum
(:func:`_uncertainty`): the residual Jacobian (forward differences, common random numbers) gives
the standard errors and the identifiability (:mod:`fit.identifiability`); the residuals with other
seeds show how far the optimum moves with the twin's own noise (:func:`_seed_spread`: the reported
standard error combines both); a parameter the data do not determine is flagged and given no value in
the report (the written draft keeps the value the search ended at); and one final simulation
of every light up to ``incidence_max_deg`` and every block the file has gives the training and
held-out figures, per block too, and, trained on the front alone, the back face predicted
(:func:`_final_simulation`, :func:`block_scores`, :func:`face_to_face`). Each stage is a function of the
:class:`CalibrationContext` (the simulator, the measurement, the coordinates, the settings and
the evaluation log), which :func:`calibrate` drives. The searches are :func:`fit.optimizer.minimize`,
the parameters :class:`fit.parameters.Parameter`, their boxes the ranges of
:data:`weave.yarn_schema.QUANTITIES` (narrowed where :data:`~weave_sim.twin.parameters.NARROWED` says why).

The parts live in modules of their own: the parameters, their boxes and the draft they are written into in
:mod:`weave_sim.twin.parameters` (:data:`PARAMETERS`, :data:`DEFAULT_FREE`, :func:`draft_values`,
:func:`calibrated_draft`, :class:`Coordinates`); the simulation at the measured configurations and the loss's
residuals in :mod:`weave_sim.twin.objective` (:class:`Simulator`, :func:`block_groups`); the scores, the
comparison with the baselines and the per-point table in :mod:`weave_sim.twin.scores`. This module holds the
settings (:class:`CalibrationSettings`), the stages, the result (:class:`CalibrationResult`) and :func:`calibrate`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fit.identifiability import RANK_TOL, analyse, covariance
from fit.objective import ObjectiveOptions
from fit.optimizer import OptimizerRun, minimize
from weave_sim.twin.gap_valley import valley_stage
from weave_sim.twin.measurement import BLOCKS, Measurement, load_measurement
from weave_sim.twin.objective import Simulator, block_groups, peak_residuals, value_key
from weave_sim.twin.parameters import (DEFAULT_FREE, FIBRES, FUZZ, GEOMETRY, PARAMETERS, SURFACE,
                                       Coordinates, calibrated_draft, draft_values, reported_parameters, unused_free)
from weave_sim.twin.scores import (_hemispherical, _table, baseline_scores, block_scores, comparison, face_to_face,
                                   point_table, score_parts, score_sets, twin_stderrs, worst_ring)
from weave.draft import Draft
from weave.errors import InputError
from weave.wif import read_wif


#: A calibration matches when its training log₁₀ RMS is at most this ...
MATCH_LOG10_RMS = 0.25
#: ... and its hemispherical T is within this fraction of the measured one at every training incidence.
MATCH_ENERGY = 0.10
SCALE_NOTE = ("the BSSTDF is unchanged when every length is scaled by s and sigma_t by 1/s: spacing and sigma_t are "
              "not separately determined, so the draft's spacing is kept and sigma_t is relative to it")


#: The baselines a twin can be scored beside (:mod:`weave_sim.twin.baselines`).
BASELINE_NAMES = ("lambertian", "woven-shade", "two-lobe")


@dataclass
class CalibrationSettings:
    """How hard the calibration works (defaults sized for ≤ 10 minutes on 2 cores).

    Attributes
    ----------
    train_max_deg, incidence_max_deg : float, degrees
        Lights up to ``train_max_deg`` train the parameters; those above it, up to
        ``incidence_max_deg``, are held out and predicted.
    geometry_evaluations : int
        Most evaluations of the geometry stage (0: none): the openness parameters fitted to the
        straight-through points by the ballistic part alone (:data:`GEOMETRY`), before the design.
    walks : (int, int, int)
        Shared-light walks per evaluation in the design, search and refine stages.
    final_walks : int
        Walks of the final simulation (every light, both sides).
    design_points : int or None
        Quasi-random design points (default 4k + 2 for the k parameters the design moves; held, at
        each gap geometry the geometry stage carried on), besides each start (its gaps with the
        draft's optics).
    starts : int
        Searches, each from one of the best design points (split ``search_evaluations``).
    search_evaluations, refine_evaluations : int
        Most BOBYQA evaluations of the searches together and of the refinement.
    gap_evaluations : int
        Most BOBYQA evaluations of the gap stage (0: none): where the searches held the gaps, the gaps
        alone (not the flattening) on the full loss from their optimum, before the refinement
        (:func:`_gap_stage`: the split of the openness between warp and weft).
    fuzz_evaluations : int
        Most BOBYQA evaluations of the surface stage, where the fuzz or the coating is free
        (:data:`SURFACE`): the design and the searches fit the bare yarns (these at the draft's),
        then this stage them from their best point, before the refinement frees everything (they
        extend the smaller model; for the fuzz:
        searched together from the start, the design missed the basin the smaller model's optimum
        leads to: Satiné 5500, held-out log₁₀ RMS 0.21 against 0.11 there).
    seeds : int
        Extra seeds of the twin's walks at the optimum, one evaluation each, beside the Jacobian's two: the
        spread of the optimum over them is the standard error's Monte Carlo part (:func:`_seed_spread`).
    max_seconds : float or None
        Time limit of the search (the final simulation and the report come after it).
    hold_geometry : bool
        After the geometry stage, the design and the searches move the optics only (σ_t, albedo,
        g), at the gap geometries it carried on (:data:`GEOMETRY_CARRIED`), the gaps riding each one's
        valley where σ_t is free (:mod:`weave_sim.twin.gap_valley`: the straight-through points kept at
        every optical depth); the refinement frees every parameter. Otherwise they span the whole box. Held, the twin keeps the openness the
        straight-through points fix, and the optics fit the scattered light: free, the search trades
        the gaps against the optics (denser gaps, darker yarns) for a closer scattered profile on the
        training lights, a twin whose
        transmission falls too fast at the held-out incidences and whose reflection is far too low
        (bench/bench_calibrate.py).
    nee_cameras : int
        Shadow rays per collision (a subset of the measurement's cameras, :func:`sim.tracer.trace`).
    ballistic_rays : int
        Lattice rays per light of the ballistic part.
    seed : int
    baselines : tuple of str
        The models the twin is scored beside (:mod:`weave_sim.twin.baselines`: ``lambertian``,
        ``woven-shade``, ``two-lobe``), fitted to the same training lights and scored on the same points
        (Klems measurements read from a file; ``woven-shade`` runs pywincalc, a minute or two).
    train_blocks : tuple of str or None
        The measured blocks the loss trains on (:data:`weave_sim.twin.measurement.BLOCKS`: ``"front T"``,
        ``"front R"``, ``"back T"``, ``"back R"``); None: every block the file has (those it lacks are
        skipped, and the report's notes say so). Named blocks must all be in the file. The others are
        predicted and scored (:func:`block_scores`); trained on the front's alone, the report's
        ``face_to_face`` gives the back predicted (:func:`face_to_face`).
    """

    train_max_deg: float = 30.0
    incidence_max_deg: float = 50.0
    geometry_evaluations: int = 200
    walks: tuple = (4096, 8192, 16384)
    final_walks: int = 32768
    design_points: int | None = None
    starts: int = 3
    search_evaluations: int = 90
    refine_evaluations: int = 25
    fuzz_evaluations: int = 30
    gap_evaluations: int = 20
    seeds: int = 3
    max_seconds: float | None = 600.0
    hold_geometry: bool = True
    nee_cameras: int = 12
    ballistic_rays: int = 4096
    seed: int = 0
    baselines: tuple = BASELINE_NAMES
    train_blocks: tuple | None = None


def trained_blocks(measurement: Measurement, train_blocks) -> tuple[tuple, list]:
    """The blocks a calibration trains on (:attr:`CalibrationSettings.train_blocks`) and what the report says of
    those skipped: (names in :data:`BLOCKS` order, notes).

    Raises
    ------
    InputError
        An unknown block name, or one the measurement does not hold (one line, naming the file).
    """
    have = measurement.blocks
    if train_blocks is None:
        missing = [name for name in BLOCKS if name not in have]
        notes = [f"the file has no {', '.join(missing)} block{'s' if len(missing) > 1 else ''}: "
                 f"not trained on, not scored"] if missing and measurement.kind == "klems" else []
        return tuple(have), notes
    names = [str(n).strip() for n in train_blocks]
    unknown = [n for n in names if n not in BLOCKS]
    if unknown or not names:
        raise InputError(f"--train-blocks takes a comma-separated list of {', '.join(BLOCKS)}, got "
                         f"{','.join(names)!r}", section="--train-blocks")
    absent = [n for n in names if n not in have]
    if absent:
        raise InputError(f"--train-blocks names {', '.join(absent)}, which the measurement does not hold (it has "
                         f"{', '.join(have)})", file=measurement.source, section="--train-blocks")
    return tuple(n for n in BLOCKS if n in names), []


def search_lights(measurement: Measurement, train_max_deg: float, per_ring: int = 4) -> np.ndarray:
    """Indices of the lights simulated while searching: up to ``per_ring`` evenly spread azimuths
    of every incidence ring within ``train_max_deg`` (the normal's one light included)."""
    chosen = []
    for inc in np.unique(np.round(measurement.incidence_deg, 6)):
        if inc > train_max_deg + 1e-9:
            continue
        ring = np.flatnonzero(np.isclose(measurement.incidence_deg, inc))
        step = max(1, int(math.ceil(ring.size / per_ring)))
        chosen.extend(ring[::step][:per_ring])
    return np.array(sorted(chosen), dtype=int)


#: A parameter whose Jacobian column differs between two seeds by more than this fraction of its
#: size has an effect below the Monte Carlo noise: not determined.
NOISE_RATIO = 0.5


@dataclass
class Stage:
    """One stage of the search and what it did."""

    name: str
    walks: int
    evaluations: int = 0
    best_loss: float = math.inf
    best_x: list | None = None  # unit coordinates of the stage's best point
    stopped: str = ""


class TimeUp(Exception):
    """The search reached its time limit (the best point so far stands)."""


@dataclass
class CalibrationResult:
    """What :func:`calibrate` found; :meth:`report` is CALIBRATED.json's content."""

    draft: Draft
    values: dict
    free: tuple
    stderr: dict
    stderr_jacobian: dict
    identifiability: dict
    metrics: dict
    hemispherical: dict
    seeds: dict
    stages: list
    trace: list
    final: dict
    seconds: float
    stopped: str
    settings: CalibrationSettings
    measurement: Measurement
    notes: list = field(default_factory=list)
    parts: dict = field(default_factory=dict)
    baselines: dict = field(default_factory=dict)
    points: list = field(default_factory=list)
    face_to_face: dict | None = None
    valleys: list = field(default_factory=list)  # GapValley.table of each carried gap geometry

    def comparison(self) -> dict:
        """Whether the twin beats each baseline on each held-out set, beyond its own Monte Carlo noise
        (:func:`comparison`, the standard errors of :func:`twin_stderrs` from the final simulation)."""
        stderr = twin_stderrs(self.measurement, self.final.get("prediction") or {}, self.settings)
        return comparison(self.metrics, self.baselines, stderr)

    def verdict(self) -> str:
        """``"match"``, or ``"misfit: ..."`` with what is off, on every trained block (the front transmission
        where the metrics hold no blocks): its training log₁₀ RMS above :data:`MATCH_LOG10_RMS`, its hemispherical
        T or R off by more than :data:`MATCH_ENERGY` at a training incidence."""
        problems = []
        blocks = {b: f for b, f in (self.metrics.get("blocks") or {}).items() if f.get("trained")}
        for block, figures in (blocks or {"front T": self.metrics}).items():
            rms = (figures.get("train") or {}).get("log10_rms")
            if rms is None or not rms <= MATCH_LOG10_RMS:
                problems.append(f"training log10 RMS of {block} {rms:.3f} > {MATCH_LOG10_RMS}" if rms is not None
                                else f"no training points in {block}")
            rings = self.hemispherical.get(value_key(block), {})
            worst = worst_ring(rings, self.settings.train_max_deg)
            if worst and worst[0] > MATCH_ENERGY:
                value, inc = worst
                problems.append(f"hemispherical {block} {rings[inc]['simulated']:.4f} against "
                                f"{rings[inc]['measured']:.4f} measured at {inc}° ({value:.0%} off)")
        return "match" if not problems else "misfit: " + "; ".join(problems) + (
            ": this draft's weave and yarn parameters cannot reproduce the measurement within the bounds")

    def determined(self, name: str) -> bool:
        """Whether the data fix ``name`` (finite standard error, not in a weak combination)."""
        err = self.stderr.get(name, math.inf)
        p = PARAMETERS[name]
        return (name not in self.identifiability.get("poorly_determined_parameters", [])
                and math.isfinite(err) and err < 0.5 * (p.upper - p.lower))

    def report(self) -> dict:
        params = {}
        for name in reported_parameters(self.draft):
            p, free = PARAMETERS[name], name in self.free
            known = not free or self.determined(name)
            params[name] = {"value": self.values[name] if known else None, "value_written": self.values[name],
                            "stderr": self.stderr.get(name) if free else None,
                            "stderr_jacobian": self.stderr_jacobian.get(name) if free else None,
                            "seed_std": (self.seeds.get("parameter_std") or {}).get(name) if free else None,
                            "noise_floor": (self.seeds.get("noise_floor") or {}).get(name) if free else None,
                            "determined": self.determined(name) if free else None, "free": free,
                            "unit": p.unit, "what": p.description, "bounds": [p.lower, p.upper]}
        return _json_ready({
            "measurement": self.measurement.source, "kind": self.measurement.kind, "draft": self.draft.source,
            "verdict": self.verdict(), "parameters": params, "identifiability": self.identifiability,
            "metrics": self.metrics, "parts": self.parts, "baselines": self.baselines,
            "comparison": self.comparison(), "hemispherical": self.hemispherical,
            "blocks": {"measured": list(self.measurement.blocks), "trained": [
                n for n, entry in self.metrics.get("blocks", {}).items() if entry.get("trained")]},
            "face_to_face": self.face_to_face, "seeds": self.seeds,
            "search": {"stages": [dataclasses.asdict(s) for s in self.stages], "trace": self.trace,
                       "valleys": self.valleys,
                       "lights": _light_list(self.measurement, self.final["search_lights"])},
            "evaluations": len(self.trace), "seconds": self.seconds, "stopped": self.stopped,
            "settings": dataclasses.asdict(self.settings), "notes": self.notes, "simulated": self.final["table"]})


def _json_ready(value):
    """``value`` with numpy scalars and arrays as Python numbers and lists, and non-finite numbers
    (an undetermined parameter's infinite standard error) as None: strict JSON."""
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_json_ready(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _light_list(measurement: Measurement, lights) -> list:
    v = measurement.lights[np.asarray(lights, dtype=int)]
    return [{"incidence_deg": round(float(np.degrees(np.arccos(z))), 4),
             "azimuth_deg": round(float(np.degrees(np.arctan2(y, x)) % 360.0), 4)} for x, y, z in v]


def calibrate(measured, draft, *, free=DEFAULT_FREE, settings: CalibrationSettings | None = None,
              variant: str | None = None, progress=None) -> CalibrationResult:
    """Fit a draft's yarn parameters to a measured fabric (module docstring).

    A driver over the stages: the search (:func:`_search_stages`: geometry, design, local
    searches, surface, refinement), the uncertainty at its optimum (:func:`_uncertainty`), the
    final simulation (:func:`_final_simulation`) and the result (:func:`_result`), each given the
    :class:`CalibrationContext`.

    Parameters
    ----------
    measured : str, Path or Measurement
        A Klems XML or sweep CSV (:func:`weave_sim.twin.measurement.load_measurement`).
    draft : str, Path or weave.draft.Draft
        The weave whose yarns are calibrated (its spacing is kept).
    free : sequence of str
        The parameters to fit (:data:`PARAMETERS`); the others keep the draft's values.
    settings : CalibrationSettings, optional
    variant : str, optional
        Mitsuba variant.
    progress : callable, optional
        Called as ``progress(stage, evaluation, loss)`` after every evaluation.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        An unknown parameter, a measurement without transmission or without training lights.
    """
    settings = settings or CalibrationSettings()
    started = time.perf_counter()
    free = _checked_free(free, settings)
    ctx = CalibrationContext.prepare(measured, draft, free, settings, variant, progress, started)
    x_best, stopped = _search_stages(ctx)
    values = ctx.coords.values(x_best)
    errors = _uncertainty(ctx, values)
    final = _final_simulation(ctx, values)
    baselines, notes = _baselines(ctx)
    return _result(ctx, values, errors, final, stopped, baselines, notes)


def _checked_free(free, settings: CalibrationSettings) -> tuple:
    """``free`` as a tuple, refused (:class:`InputError`) if it names no or an unknown parameter, as are
    an unknown baseline and training and held-out limits out of order."""
    free = tuple(free)
    unknown = [n for n in free if n not in PARAMETERS]
    if unknown or not free:
        raise InputError(f"--free takes a comma-separated list of {', '.join(PARAMETERS)}, got {','.join(free)!r}",
                         section="--free")
    unknown = [n for n in settings.baselines if n not in BASELINE_NAMES]
    if unknown:
        raise InputError(f"--baselines takes {', '.join(BASELINE_NAMES)} or none, got {','.join(unknown)!r}",
                         section="--baselines")
    if not 0 < settings.train_max_deg <= settings.incidence_max_deg < 90:
        raise InputError(f"need 0 < --train-max ({settings.train_max_deg}) <= --incidence-max "
                         f"({settings.incidence_max_deg}) < 90", section="--train-max")
    return free


@dataclass
class CalibrationContext:
    """What the stages of one calibration share: the request, the simulator, the coordinates and
    the evaluation log (:attr:`trace`, :attr:`stages`), which :meth:`evaluate` alone writes.

    Attributes
    ----------
    settings : CalibrationSettings
    measurement : Measurement
    draft : Draft
    free : tuple of str
    simulator : Simulator
    coords : Coordinates
        The unit box of the free parameters (:attr:`Coordinates.params`, in ``free`` order).
    train, lights : (n,) int
        The training lights, and those simulated while searching (:func:`search_lights`).
    started : float
        :func:`time.perf_counter` at the start (the time limit counts from it).
    progress : callable or None
    options : ObjectiveOptions
        The measurement's noise floor and censoring, as fit's.
    trace, stages : list
        One entry per evaluation; one :class:`Stage` per stage, in order.
    blocks : tuple of str
        The blocks the loss trains on (:func:`trained_blocks`).
    block_notes : list of str
        What the report says of the blocks skipped.
    free_notes : list of str
        What the report says of the parameters asked free that the draft does not use (:func:`unused_free`:
        left out of :attr:`free`).
    valleys : list of GapValley
        The gaps along the straight-through valley of each carried gap geometry
        (:func:`weave_sim.twin.gap_valley.valley_stage`; none where σ_t is not free or no geometry stage ran).
    """

    settings: CalibrationSettings
    measurement: Measurement
    draft: Draft
    free: tuple
    simulator: Simulator
    coords: Coordinates
    train: np.ndarray
    lights: np.ndarray
    started: float
    progress: Callable[[str, int, float], None] | None = None
    options: ObjectiveOptions = field(default_factory=ObjectiveOptions)
    trace: list = field(default_factory=list)
    stages: list = field(default_factory=list)
    blocks: tuple = ("front T",)
    block_notes: list = field(default_factory=list)
    free_notes: list = field(default_factory=list)
    valleys: list = field(default_factory=list)

    @classmethod
    def prepare(cls, measured, draft, free: tuple, settings: CalibrationSettings, variant: str | None, progress,
                started: float) -> "CalibrationContext":
        """Read the measurement and the draft (paths, or as given) and set up the calibration of ``free``.

        Raises
        ------
        InputError
            A measurement without training lights, ``train_blocks`` it does not hold (or one
            :func:`load_measurement` refuses).
        """
        measurement = measured if isinstance(measured, Measurement) else load_measurement(
            measured, settings.incidence_max_deg)
        draft = draft if isinstance(draft, Draft) else read_wif(draft)
        train = np.flatnonzero(measurement.incidence_deg <= settings.train_max_deg + 1e-9)
        if train.size == 0:
            raise InputError(f"no measured light within --train-max {settings.train_max_deg}°",
                             file=measurement.source, section="--train-max")
        lights = search_lights(measurement, settings.train_max_deg)
        blocks, block_notes = trained_blocks(measurement, settings.train_blocks)
        free, free_notes = unused_free(free, draft)
        coords = Coordinates([PARAMETERS[n] for n in free], draft_values(draft), draft)
        return cls(settings, measurement, draft, free, Simulator(draft, measurement, settings, variant), coords,
                   train, lights, started, progress, blocks=blocks, block_notes=block_notes, free_notes=free_notes)

    @property
    def params(self) -> list:
        return self.coords.params

    def indices(self, names) -> list:
        """Positions in the unit coordinates of the free parameters among ``names``."""
        return [k for k, p in enumerate(self.params) if p.name in names]

    def loss(self, x, walks: int, seed: int, lights: np.ndarray) -> float:
        """The loss at the unit point ``x``: ½ Σ :func:`objective_residuals` ² on ``lights``."""
        groups = self.residual_groups(self.coords.values(x), lights, walks, seed)
        return 0.5 * float(np.sum(np.concatenate(list(groups.values())) ** 2))

    def residual_groups(self, values: dict, lights: np.ndarray, walks: int, seed: int) -> dict:
        """:func:`block_groups` of the simulation at ``values`` on ``lights``, the trained blocks
        (:attr:`blocks`) simulated, each face one trace."""
        pred = self.simulator.simulate(values, lights, walks, seed, blocks=self.blocks)
        return block_groups(pred, self.measurement, lights, self.options, self.blocks)

    def geometry_loss(self, x, through_yarns: bool = False) -> float:
        """The geometry stage's loss at ``x``: the ballistic part of opaque yarns (σ_t at its upper
        bound; ``through_yarns``: with ``x``'s own σ_t, the valley's, :mod:`weave_sim.twin.gap_valley`) at the
        straight-through points (:func:`peak_residuals`) of the trained T blocks (the front transmission where
        none is trained)."""
        values = self.coords.values(x)
        if not through_yarns:
            values["sigma_t"] = PARAMETERS["sigma_t"].upper
        blocks = [b for b in self.blocks if b.endswith("T")] or ["front T"]
        r = [peak_residuals(self.simulator.ballistic(values, self.lights, b.split()[0]), self.measurement,
                            self.lights, self.options, b) for b in blocks]
        return 0.5 * float(np.sum(np.concatenate(r) ** 2))

    def new_stage(self, name: str, walks: int) -> Stage:
        stage = Stage(name, walks)
        self.stages.append(stage)
        return stage

    def evaluate(self, stage: Stage, x, seed: int, geometry: bool = False, through_yarns: bool = False) -> float:
        """One evaluation of ``stage`` at ``x`` (the :meth:`geometry_loss` if ``geometry``, with
        ``through_yarns``, else the :meth:`loss` on the search lights with the stage's walks), logged.

        Raises
        ------
        TimeUp
            Past :attr:`CalibrationSettings.max_seconds`.
        """
        limit = self.settings.max_seconds
        if limit is not None and time.perf_counter() - self.started > limit:
            raise TimeUp
        loss = self.geometry_loss(x, through_yarns) if geometry else self.loss(x, stage.walks, seed, self.lights)
        stage.evaluations += 1
        if loss < stage.best_loss:
            stage.best_loss, stage.best_x = loss, [float(u) for u in x]
        self.trace.append({"evaluation": len(self.trace) + 1, "stage": stage.name, "walks": stage.walks,
                           "loss": loss, "x": [None if v is None else float(v)
                                               for v in self.coords.values(x).values()]})
        if self.progress:
            self.progress(stage.name, len(self.trace), loss)
        return loss

    def search(self, stage: Stage, x0: np.ndarray, moving: list, evaluations: int, step: float,
               geometry: bool = False, through_yarns: bool = False,
               ride: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[OptimizerRun, np.ndarray]:
        """BOBYQA over the coordinates ``moving`` of ``x0`` (the others held, or set from the moving ones by
        ``ride``: a :meth:`GapValley.ride <weave_sim.twin.gap_valley.GapValley.ride>`), every evaluation one of
        ``stage`` (:meth:`evaluate`, the settings' seed): the run and its best point in full."""
        seed = self.settings.seed
        ride = ride or (lambda x: x)
        run = _search(lambda u: self.evaluate(stage, ride(_with(x0, moving, u)), seed, geometry, through_yarns),
                      np.asarray(x0)[moving], evaluations, step)
        return run, ride(_with(x0, moving, run.x))


def _search_stages(ctx: CalibrationContext) -> tuple[np.ndarray, str]:
    """The search from the draft's values: the geometry stage (where gap parameters are free), the
    design, the local searches from its best points, the surface stage (where the fuzz or the
    coating extends the bare yarns), the gap stage (where the gaps were held) and the refinement.
    Returns the unit point found and how the search stopped; at the time limit, the best point of the
    stage cut short (the point before it where that stage had none, or was the geometry stage's)."""
    settings = ctx.settings
    best = ctx.coords.unit(ctx.coords.base)
    geometric = _partition(ctx.params)[0]
    try:
        geometries = [np.array(best)]
        ran = bool(geometric) and settings.geometry_evaluations > 0
        if ran:
            geometries = _geometry_stage(ctx, geometries[0], geometric)
            if settings.hold_geometry:
                ctx.valleys = valley_stage(ctx, geometries, geometric)
        candidates, losses, moving, rides = _design_stage(ctx, geometries, best if ran else None)
        loss, best = _local_searches(ctx, candidates, losses, moving, rides)
        loss, best = _surface_stage(ctx, loss, best)
        if ran and settings.hold_geometry:
            loss, best = _gap_stage(ctx, loss, best, geometric)
        return _refinement(ctx, best)
    except TimeUp:
        last = ctx.stages[-1]
        last.stopped = "time limit"
        if last.best_x is not None and last.name not in ("geometry", "valley"):
            best = np.array(last.best_x)
        return best, "time limit"


def _partition(params: list) -> tuple[list, list, list]:
    """Positions of the free parameters by role: (gaps, optics, surface). The gaps are :data:`GEOMETRY`;
    the surface (:data:`SURFACE`: the fuzz, the coating) extends the bare yarns and has a stage of
    its own, unless it is all the optics there are."""
    geometric = [k for k, p in enumerate(params) if p.name in GEOMETRY]
    optics = [k for k in range(len(params)) if k not in geometric]
    surface = [k for k in optics if params[k].name in SURFACE]
    if len(surface) < len(optics):
        return geometric, [k for k in optics if k not in surface], surface
    return geometric, optics, []


def _design_stage(ctx: CalibrationContext, geometries: list, draft_x: np.ndarray | None) -> tuple[list, list, list,
                                                                                                     list]:
    """The quasi-random design: (its points, their losses, the coordinates it moved, each point's
    ride: the :meth:`GapValley.ride <weave_sim.twin.gap_valley.GapValley.ride>` its searches keep, or None).

    Held (:attr:`CalibrationSettings.hold_geometry`, after a geometry stage), it moves the optics
    only, the whole design at each gap geometry carried on (the full loss chooses among them; the
    optics have more than one basin, Mecho 6216: albedo 0.46 and 0.86, which half a design can
    miss), the gaps riding that geometry's valley (:attr:`CalibrationContext.valleys`, where σ_t is free:
    the gaps that fit the straight-through points at each point's optical depth); else the whole box
    but the surface, from the geometry stage's gaps, also evaluating the draft's own values
    (``draft_x``, where a geometry stage ran)."""
    settings = ctx.settings
    stage = ctx.new_stage("design", settings.walks[0])
    geometric, optics, surface = _partition(ctx.params)
    held = settings.hold_geometry and bool(optics) and draft_x is not None
    if held:
        moving = optics
        design_u = _halton(len(moving), settings.design_points or 4 * len(moving) + 2, settings.seed)
        rides = [v.ride for v in ctx.valleys] if ctx.valleys else [None] * len(geometries)
        candidates, point_rides = [], []
        for g, ride in zip(geometries, rides):
            for x in [g] + [_with(g, moving, u) for u in design_u]:
                candidates.append(ride(x) if ride else x)
                point_rides.append(ride)
    else:
        moving = [k for k in range(len(ctx.params)) if k not in surface]
        candidates = geometries[:1] + ([draft_x] if draft_x is not None else []) + [
            _with(geometries[0], moving, u)
            for u in _halton(len(moving), settings.design_points or 4 * len(moving) + 2, settings.seed)]
        point_rides = [None] * len(candidates)
    losses = [ctx.evaluate(stage, x, settings.seed) for x in candidates]
    stage.stopped = "design evaluated" + (f" (optics only, at the geometry stage's {len(geometries)} gap "
                                          f"geometries{', the gaps along their valleys' if ctx.valleys else ''})"
                                          if held else "")
    return candidates, losses, moving, point_rides


def _local_searches(ctx: CalibrationContext, candidates: list, losses: list, moving: list,
                    rides: list) -> tuple[float, np.ndarray]:
    """BOBYQA over the design's coordinates from each of its best :attr:`CalibrationSettings.starts`
    points (the loss may have more than one basin), sharing the search evaluations, each point's gaps
    riding as its design point's (``rides``, :func:`_design_stage`): the lowest (loss, unit point) found."""
    settings = ctx.settings
    order = np.argsort(losses)[:max(1, settings.starts)]
    found = []
    for rank, k in enumerate(order):
        stage = ctx.new_stage(f"search {rank + 1}", settings.walks[1])
        run, x = ctx.search(stage, candidates[k], moving,
                            max(2 * len(moving) + 2, settings.search_evaluations // len(order)), 0.15,
                            ride=rides[k])
        stage.stopped = run.reason
        found.append((run.loss, x))
    return min(found, key=lambda item: item[0])


def _surface_stage(ctx: CalibrationContext, loss: float, x: np.ndarray) -> tuple[float, np.ndarray]:
    """BOBYQA over the surface parameters alone (the fuzz, the coating: :func:`_partition`) from the
    bare yarns' optimum ``x``, which they extend: the better (loss, unit point) of it and ``x``."""
    surface = _partition(ctx.params)[2]
    if not surface:
        return loss, x
    stage = ctx.new_stage("surface", ctx.settings.walks[1])
    run, found = ctx.search(stage, x, surface, ctx.settings.fuzz_evaluations, 0.15)
    stage.stopped = run.reason
    return (run.loss, found) if run.loss < loss else (loss, x)


def _gap_stage(ctx: CalibrationContext, loss: float, x: np.ndarray, geometric: list) -> tuple[float, np.ndarray]:
    """BOBYQA over the gaps alone (the free gap parameters but the flattening, which the geometry stage
    chose among its basins) on the full loss from the optics' optimum ``x``, after the searches that held
    them (:attr:`CalibrationSettings.hold_geometry`): the better (loss, unit point) of it and ``x``.

    The straight-through points that placed the gaps do not show how the openness splits between warp
    and weft (the plain twin with covers 0.5 / 0.4: 0.40 / 0.51 fit them as well), the scattered light and
    the reflection do; the refinement that follows moves every parameter at once, and on its budget
    (BOBYQA's 2k + 1 first evaluations for k parameters) hardly moves along that weak direction."""
    gaps = [k for k in geometric if k not in ctx.indices(("flattening",))] or list(geometric)
    if not gaps or ctx.settings.gap_evaluations <= 0:
        return loss, x
    stage = ctx.new_stage("gaps", ctx.settings.walks[1])
    run, found = ctx.search(stage, x, gaps, max(2 * len(gaps) + 2, ctx.settings.gap_evaluations), 0.1)
    stage.stopped = run.reason
    return (run.loss, found) if run.loss < loss else (loss, x)


def _refinement(ctx: CalibrationContext, x: np.ndarray) -> tuple[np.ndarray, str]:
    """BOBYQA over every free parameter from ``x``, with more walks and a smaller step: (unit point,
    how the search stopped)."""
    stage = ctx.new_stage("refine", ctx.settings.walks[2])
    run, found = ctx.search(stage, x, list(range(len(ctx.params))), ctx.settings.refine_evaluations, 0.04)
    stage.stopped = run.reason
    return found, f"refinement: {stage.stopped}"


def _jacobian(ctx: CalibrationContext, values: dict, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The training residuals at ``values``, their Jacobian in the physical parameters, by forward
    differences with common random numbers (``seed``) on every training light, and each residual's
    group (its name in :func:`objective_groups`)."""
    walks = ctx.settings.walks[2]

    def train_residuals(v):
        return np.concatenate(list(ctx.residual_groups(v, ctx.train, walks, seed).values()))

    groups = ctx.residual_groups(values, ctx.train, walks, seed)
    r = np.concatenate(list(groups.values()))
    jac = np.zeros((r.size, len(ctx.params)))
    for k, p in enumerate(ctx.params):
        h = p.step(values[p.name])  # 8 % of the box: smaller steps drown in the walks' decorrelation
        jac[:, k] = (train_residuals({**values, p.name: values[p.name] + h}) - r) / h
    return r, jac, np.repeat(list(groups), [g.size for g in groups.values()])


def _uncertainty(ctx: CalibrationContext, values: dict) -> dict:
    """Standard errors and identifiability at the optimum: ``stderr``, ``stderr_jacobian``,
    ``identifiability`` and ``seeds`` (:func:`_seed_spread`).

    The Jacobian (:func:`_jacobian`) with two seeds: a parameter whose effect differs between them
    by more than :data:`NOISE_RATIO` of its size is not resolved above the noise. The standard error
    reported combines the Jacobian's (the measurement's noise) and the optimum's movement with the twin's
    own seeds (its Monte Carlo noise: their spread and the loss's noise floor, :func:`_seed_spread`)."""
    params, seed = ctx.params, ctx.settings.seed
    r0, jac_a, groups = _jacobian(ctx, values, seed)
    r1, jac_b, _ = _jacobian(ctx, values, seed + 7)
    jac = 0.5 * (jac_a + jac_b)
    noise = np.linalg.norm(jac_a - jac_b, axis=0) / np.maximum(np.linalg.norm(jac, axis=0), 1e-300)
    ident = analyse(jac, params, [values[p.name] for p in params])
    ident["noise_ratio"] = {p.name: float(q) for p, q in zip(params, noise)}
    unresolved = [p.name for p, q in zip(params, noise) if q > NOISE_RATIO]
    ident["below_noise"] = unresolved
    ident["poorly_determined_parameters"] = sorted(set(ident["poorly_determined_parameters"]) | set(unresolved))
    # the groups of the residual vector are weighted 1/√(size), each with its own noise: the sandwich
    # covariance with each group's variance (the residuals and the Jacobian both weighted, as the loss is)
    _, err, _ = covariance(jac, r0, groups)
    stderr_jacobian = {p.name: float(e) for p, e in zip(params, err)}
    # per measured point: the point group's residuals are weighted 1/√(its size) (none: a model block)
    points = groups == "points"
    ident["residual_variance"] = (float(np.sum(r0[points] ** 2) * points.sum() / max(points.sum() - len(params), 1))
                                  if points.any() else None)
    seeds = _seed_spread(ctx, values, jac, {seed: r0, seed + 7: r1})
    stderr = {n: float(math.hypot(e, seeds["parameter_std"][n], seeds["noise_floor"][n]))
              for n, e in stderr_jacobian.items()}
    return {"stderr": stderr, "stderr_jacobian": stderr_jacobian, "identifiability": ident, "seeds": seeds}


def _seed_spread(ctx: CalibrationContext, values: dict, jac: np.ndarray, residuals: dict) -> dict:
    """How far the optimum ``values`` moves when the twin's walks change seed: its Monte Carlo noise.

    For each seed (those of ``residuals``, the training residuals at the optimum by seed, and
    :attr:`CalibrationSettings.seeds` more, one evaluation each; none once 1.5 × the time limit has
    passed), the optimum of that seed's loss to first order, ``values − J⁺ r_seed`` (the Gauss–Newton
    step of ``jac``, the physical parameters' Jacobian): the walks' noise is shared by every point of a
    walk, so it does not average away over the points as the measurement's does, and it moves the optimum
    most along the directions the data fix least. ``parameter_std``: the spread of those optima.

    That is the noise the seeds share across the parameters; the walks also decorrelate as the parameters
    move, which makes the loss rough at the scale of its seed-to-seed spread s_L (``loss_std``): the search
    compares losses at points whose walks have decorrelated, a difference of two noises of s_L each, and cannot
    tell apart points whose losses differ by less than √2 s_L. ``noise_floor``: how far each parameter can
    move before the loss rises by that much, ``√(2 √2 s_L (JᵀJ)⁺ₖₖ)`` (the Gauss–Newton Hessian of ½‖r‖²)."""
    settings, params = ctx.settings, ctx.params
    residuals = dict(residuals)
    for k in range(settings.seeds):
        if settings.max_seconds is not None and time.perf_counter() - ctx.started > 1.5 * settings.max_seconds:
            break
        seed = settings.seed + 101 + k
        residuals[seed] = np.concatenate(list(ctx.residual_groups(values, ctx.train, settings.walks[2],
                                                                  seed).values()))
    step = np.linalg.pinv(jac, rcond=RANK_TOL)
    rows = [{"seed": s, "loss": 0.5 * float(np.sum(r ** 2)),
             "values": {p.name: float(values[p.name] - d) for p, d in zip(params, step @ r)}}
            for s, r in residuals.items()]
    spread = {p.name: float(np.std([r["values"][p.name] for r in rows], ddof=1)) for p in params}
    losses = [r["loss"] for r in rows]
    loss_std = float(np.std(losses, ddof=1))
    hessian_inverse = np.linalg.pinv(jac.T @ jac, rcond=RANK_TOL)
    floor = np.sqrt(2.0 * math.sqrt(2.0) * loss_std * np.clip(np.diag(hessian_inverse), 0.0, None))
    return {"runs": rows, "loss_mean": float(np.mean(losses)), "loss_std": loss_std, "parameter_std": spread,
            "noise_floor": {p.name: float(f) for p, f in zip(params, floor)},
            "at_optimum": {p.name: values[p.name] for p in params}}


def _final_simulation(ctx: CalibrationContext, values: dict) -> dict:
    """Every light up to ``incidence_max_deg``, every block the measurement holds (each face one trace):
    ``prediction`` (keyed by :func:`value_key`), the ``metrics`` on the training and held-out lights (and the
    reflection) with ``metrics["blocks"]`` (:func:`block_scores`), the ``hemispherical`` T and R per ring of
    every block, the ``table`` of simulated against measured values and ``face_to_face`` (:func:`face_to_face`)."""
    m, settings = ctx.measurement, ctx.settings
    everything = np.arange(len(m.lights))
    final = ctx.simulator.simulate(values, everything, settings.final_walks, settings.seed + 1, blocks=tuple(m.blocks))
    values_ = {k: p.value for k, p in final.items()}
    figures = score_sets(values_, ctx)
    figures["blocks"] = block_scores(values_, ctx)
    hemispherical = _hemispherical(m, final)
    return {"prediction": final, "metrics": figures, "hemispherical": hemispherical, "table": _table(m, final),
            "face_to_face": face_to_face(ctx, figures["blocks"], hemispherical)}


#: Baselines that are fitted from the Klems file itself (not only from the measurement read from it).
FROM_FILE = ("two-lobe",)


def _baselines(ctx: CalibrationContext) -> tuple[list, list]:
    """The baselines of :attr:`CalibrationSettings.baselines` fitted to the training lights
    (:func:`weave_sim.twin.baselines.fit_baselines`), and what the report says of those not fitted (an
    unknown name is refused)."""
    from pathlib import Path

    from weave_sim.twin.baselines import fit_baselines

    which, m = tuple(ctx.settings.baselines), ctx.measurement
    if not which:
        return [], []
    if m.kind != "klems":
        return [], ["no baselines: they need a Klems measurement (a basis to hold their matrices); this is a sweep"]
    notes = []
    if not Path(m.source).is_file():
        skipped = [w for w in which if w in FROM_FILE]
        which = tuple(w for w in which if w not in FROM_FILE)
        if skipped:
            notes.append(f"baseline(s) {', '.join(skipped)} not fitted: the measurement {m.source!r} is not read "
                         "from a file")
    fitted = []
    for name in which:  # one that cannot be fitted (one training light for the two-lobe model) is said, not fatal
        try:
            fitted += fit_baselines(m, ctx.train, ctx.options, which=(name,), blocks=ctx.blocks)
        except InputError as error:
            notes.append(f"baseline {name} not fitted: {error}")
    return fitted, notes


def _notes(ctx: CalibrationContext) -> list:
    """What the report says about the model and the search."""
    return [SCALE_NOTE, *_shared_note(ctx.free),
            *(["the fuzz's albedo is the yarns' (one fibre material); its depth and height are in mean yarn "
               "thicknesses"] if set(ctx.free) & set(FUZZ) else []),
            f"while searching, {len(ctx.lights)} of the {ctx.train.size} training lights are simulated "
            "(the normal and up to 4 azimuths per training ring: search.lights)",
            "a patch's scattered value is the mean over a few directions across it "
            "(twin.measurement.CAMERA_QUADRATURE); the ballistic part is the patch-averaged delta "
            "T_b / projected solid angle" if ctx.measurement.kind == "klems"
            else "the ballistic peak is smeared by the default instrument (1 deg aperture and source)",
            *_measurement_notes(ctx.measurement), *_block_notes(ctx), *ctx.free_notes]


def _shared_note(free) -> list:
    """The note naming the free optics that warp and weft share (``albedo`` not, where ``albedo_weft`` is free)."""
    shared = [n for n in ("sigma_t", "albedo", "g", *FIBRES)
              if n in free and not (n == "albedo" and "albedo_weft" in free)]
    if not shared:
        return []
    names = shared[0] if len(shared) == 1 else f"{', '.join(shared[:-1])} and {shared[-1]}"
    return [f"{names} {'is' if len(shared) == 1 else 'are'} shared by warp and weft"]


def _block_notes(ctx: CalibrationContext) -> list:
    """What the report says of the blocks: which are trained, which skipped, which predicted."""
    m = ctx.measurement
    if m.kind != "klems":
        return []
    rest = [n for n in m.blocks if n not in ctx.blocks]
    return [f"trained on the blocks {', '.join(ctx.blocks)} (each weighs the same in the loss)"
            + (f"; {', '.join(rest)} predicted, never trained on" if rest else ""), *ctx.block_notes]


def _measurement_notes(m: Measurement) -> list:
    """What the report says about what the measurement holds: model blocks (:attr:`Measurement.model_sides`),
    and no reflection."""
    notes = []
    if m.model_note:
        fitted = ["the straight-through fraction per incidence", "the hemispherical T"] if "T" in m.model_sides \
            else ["the transmission's points"]
        fitted += ["the hemispherical R"] if "R" in m.model_sides else []
        notes += [m.model_note, "so the calibration fits " + ", ".join(fitted) + (
            " alone: the transmission's angular points are left out of the loss (their figures are reported, "
            "not trained on)" if "T" in m.model_sides else "")]
    if m.reflection is None and m.back_reflection is None:
        notes.append("the measurement has no front reflection: calibrated on the transmission alone, no "
                     "reflection figure")
    return notes


def _result(ctx: CalibrationContext, values: dict, errors: dict, final: dict, stopped: str, baselines: list = (),
            baseline_notes: list = ()) -> CalibrationResult:
    """The :class:`CalibrationResult` of the stages' outcomes (the report's notes with it), the ``baselines``
    (:func:`_baselines`) scored beside the twin."""
    twin = {k: p.value for k, p in final["prediction"].items()}
    return CalibrationResult(draft=calibrated_draft(ctx.draft, values), values=values, free=ctx.free,
                             stderr=errors["stderr"], stderr_jacobian=errors["stderr_jacobian"],
                             identifiability=errors["identifiability"], metrics=final["metrics"],
                             hemispherical=final["hemispherical"], seeds=errors["seeds"], stages=ctx.stages,
                             trace=ctx.trace, final={"search_lights": ctx.lights, "table": final["table"],
                                                     "prediction": final["prediction"]},
                             seconds=time.perf_counter() - ctx.started, stopped=stopped, settings=ctx.settings,
                             measurement=ctx.measurement, notes=_notes(ctx) + list(baseline_notes),
                             parts=score_parts(twin, ctx), baselines=baseline_scores(ctx, baselines),
                             points=point_table(ctx, twin, baselines), face_to_face=final["face_to_face"],
                             valleys=[v.table(ctx.coords) for v in ctx.valleys])


#: Flattenings the geometry stage profiles over (unit coordinates of its log box): a thin flat yarn
#: and a thick round one of the same width leave the same openness along the normal, a long curved
#: valley a local search from a design point rarely follows to its end.
GEOMETRY_FLATTENINGS = 8
#: Gap geometries the geometry stage carries on to the design: its best point and the best of other
#: profiled flattenings whose straight-through RMS (√(2 loss), log₁₀) is within
#: :data:`GEOMETRY_TOLERANCE_LOG10` of the best. The training peaks often leave the flattening open
#: (Satiné 5500: flattenings 3.6, 5.5 and 13 fit them to 0.011–0.013); the scattered light and the
#: energy, which the full loss sees, choose.
GEOMETRY_CARRIED = 3
GEOMETRY_TOLERANCE_LOG10 = 0.01


def _geometry_stage(ctx: CalibrationContext, x0: np.ndarray, geometric: list) -> list:
    """Fit the free parameters of the gaps (indices ``geometric`` of the unit coordinates) to the
    straight-through points with the T_b of opaque yarns alone (:func:`peak_residuals`). With the
    flattening free the loss is profiled over it: at each of :data:`GEOMETRY_FLATTENINGS` values
    BOBYQA fits the other gap parameters, then BOBYQA over all of them from the best; else a
    quasi-random design of their box, then BOBYQA from its best point. The light scattered into
    the straight-through patch is left out, so where the yarns pass much of it (thin, bright,
    forward-scattering yarns) the openness comes out too large and too steep: the refinement frees
    the gaps again. Deterministic (lattice rays) and about a tenth of a full evaluation.

    Returns the gap geometries carried on (:func:`_carried_geometries`)."""
    settings = ctx.settings
    stage = ctx.new_stage("geometry", 0)
    budget = int(settings.geometry_evaluations)
    flattening = next(iter(ctx.indices(("flattening",))), None)
    profile = []
    if flattening is not None:
        per_value = max(1, budget // GEOMETRY_FLATTENINGS)
        for u in np.linspace(0.0, 1.0, GEOMETRY_FLATTENINGS):
            stage.stopped, loss, x = _geometry_fit(ctx, stage, geometric, {flattening: float(u)},
                                                   np.array(x0, dtype=float), per_value)
            profile.append((loss, x))
        stage.stopped = _geometry_fit(ctx, stage, geometric, {}, np.asarray(stage.best_x), per_value)[0]
    else:
        points = [np.asarray(x0)[geometric]] + list(_halton(len(geometric), max(1, budget // 2), settings.seed + 1))
        losses = [ctx.evaluate(stage, _with(x0, geometric, u), settings.seed, geometry=True) for u in points]
        start = _with(x0, geometric, points[int(np.argmin(losses))])
        stage.stopped = _geometry_fit(ctx, stage, geometric, {}, start, budget - len(points))[0]
    carried = _carried_geometries(stage, x0, geometric, profile, flattening)
    stage.stopped += f"; {len(carried)} gap geometr{'y' if len(carried) == 1 else 'ies'} carried on"
    return carried


def _geometry_fit(ctx: CalibrationContext, stage: Stage, geometric: list, fixed: dict, start: np.ndarray,
                  evaluations: int) -> tuple[str, float, np.ndarray]:
    """BOBYQA over the gap coordinates ``geometric`` not in ``fixed`` (index -> unit value) from
    ``start``, on the geometry loss: (stopping reason, best loss, best point)."""
    moving = [k for k in geometric if k not in fixed]
    x0 = np.array(start, dtype=float)
    for k, v in fixed.items():
        x0[k] = v
    if not moving:
        return "evaluated", ctx.evaluate(stage, x0, ctx.settings.seed, geometry=True), x0
    run, x = ctx.search(stage, x0, moving, max(2 * len(moving) + 2, evaluations), 0.1, geometry=True)
    return run.reason, run.loss, x


def _carried_geometries(stage: Stage, x0: np.ndarray, geometric: list, profile: list, flattening: int | None) -> list:
    """The gap geometries the geometry ``stage`` carries on: ``x0`` with the gap coordinates replaced
    by the stage's best point, then (profiled) by up to :data:`GEOMETRY_CARRIED` − 1 profile points
    (``profile``: (loss, point) per flattening) of other flattenings that fit nearly as well
    (:data:`GEOMETRY_TOLERANCE_LOG10`)."""
    carried = [_with(x0, geometric, np.asarray(stage.best_x)[geometric])]
    limit = math.sqrt(2.0 * stage.best_loss) + GEOMETRY_TOLERANCE_LOG10
    spacing = 0.5 / max(GEOMETRY_FLATTENINGS - 1, 1)
    for loss, x in sorted(profile, key=lambda item: item[0]):
        if len(carried) >= GEOMETRY_CARRIED or math.sqrt(2.0 * loss) > limit:
            break
        if all(abs(x[flattening] - c[flattening]) > spacing for c in carried):
            carried.append(_with(x0, geometric, x[geometric]))
    return carried


def _with(x: np.ndarray, indices: list, u) -> np.ndarray:
    """``x`` with the coordinates ``indices`` replaced by ``u`` (a copy)."""
    out = np.array(x, dtype=float)
    out[indices] = u
    return out


def _halton(dim: int, n: int, seed: int) -> np.ndarray:
    """``n`` scrambled Halton points in [0, 1]^dim (a space-filling design of the box)."""
    from scipy.stats import qmc

    return qmc.Halton(d=dim, scramble=True, seed=seed).random(n)


#: The searches' tolerances in the unit box: a step of 0.2 % of a box, a relative change of the loss of 10⁻⁴.
SEARCH_XTOL, SEARCH_FTOL = 2e-3, 1e-4


def _search(f, x0, max_evaluations: int, step: float) -> OptimizerRun:
    """Minimise ``f`` over [0, 1]^k with BOBYQA from ``x0``, its initial step ``step`` (a fraction of
    every box, :mod:`fit.parameters`), the start evaluated first (:func:`fit.optimizer.minimize`)."""
    k = len(x0)
    return minimize(f, x0, np.zeros(k), np.ones(k), algorithm="LN_BOBYQA", max_evaluations=max_evaluations,
                    xtol_abs=SEARCH_XTOL, ftol_rel=SEARCH_FTOL, initial_step=step, evaluate_start=True, retries=0)

