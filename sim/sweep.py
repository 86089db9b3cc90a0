"""The virtual gonioreflectometer's sweep: independent batches, error control, progress.

A sweep traces every light direction of a :class:`~sim.presets.Preset` against every
camera direction of the chosen side(s) in independent *batches*. Batch ``i`` uses the
seed :func:`batch_seed` ``(seed, i)``, so the same seed gives the same numbers (for the
same variant), and the batches are statistically independent. The estimate is the mean
over batches, its standard error the batches' sample standard deviation over √n: honest
as long as each batch is an unbiased, independent estimate, whatever the tracer does
inside (next-event estimation, Russian roulette).

Budget (exactly one of):

* ``photons=N``: N photons per light direction in all, split into at least
  :data:`MIN_BATCHES` equal batches;
* ``rel_error=E``: batches of ``batch_photons`` until the median relative standard error
  over the points carrying at least 1 % of the sweep's peak scattered value
  (:func:`median_relative_error`) is at most E, after at least :data:`MIN_BATCHES`
  batches (fewer give no honest error bar), or until ``max_seconds``.

The ballistic transmittance T_b comes from the exact ballistic routine, not from the
photons, and becomes a finite peak only through the :class:`~sim.instrument.Instrument`.

Rows (SPEC.md): for each side (``T`` block first when both), light elevation, light
azimuth, camera elevation, camera azimuth, outer to inner.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from sim.ballistic import DEFAULT_BALLISTIC_RAYS  # rays per light of the exact T_b
from sim.instrument import Instrument
from sim.presets import Preset
from sim.sweepfile import COLUMNS, SweepFile, sidecar, write_sweep
from weave.errors import InputError

MIN_BATCHES = 4  # fewest batches behind a reported standard error
DEFAULT_REL_ERROR = 0.02  # median relative standard error of a default sweep
DEFAULT_BATCH_PHOTONS = 1024  # photons per light direction per batch
SIGNAL_FRACTION = 0.01  # points below this fraction of the peak scattered value do not steer --rel-error
SIDES = {"T": ("T",), "R": ("R",), "both": ("T", "R")}
TALLIED = ("f_scattered", "R", "T", "A", "t_ballistic_sampled")  # tracer Tally fields averaged over batches


@dataclass
class SweepResult:
    """A finished sweep.

    Attributes
    ----------
    columns : dict of str -> (n,) array
        The per-row table: :data:`COLUMNS` in file order (angles in degrees, values in
        sr^-1, ``side`` as ``"T"``/``"R"``), then extras: ``clipped`` and ``below_floor``
        (bool) when an exposure was emulated.
    preset : Preset
    sides : tuple of str
    light_angles : (L, 2) float, degrees
        (elevation, azimuth) per light configuration, row order.
    t_ballistic : (L,) float
        Exact ballistic transmittance per light direction.
    R, T, A : (L,) float
        Hemispherical reflectance, transmittance and absorptance per light direction.
        ``T = T_scattered + t_ballistic`` is the total (R + T + A = 1 in expectation);
        R, A and T_scattered are the tracer's tallies (mean over batches).
    T_scattered : (L,) float
        The scattered part of T.
    R_stderr, T_stderr, A_stderr : (L,) float
        Standard errors over batches (T's is T_scattered's: T_b is exact).
    t_ballistic_sampled : (L,) float
        The tracer's own sampled ballistic fraction (a cross-check on ``t_ballistic``).
    photons : int
        Photons per light direction, all batches together.
    batches : int
    seconds : float
        Wall time of the sweep (ballistic part and batches).
    median_rel_error : float
        The error-control figure (:func:`median_relative_error`) reached.
    converged : bool
        False when ``rel_error`` was asked for and ``max_seconds`` stopped the run first.
    timings : dict of str -> float, seconds
        ``ballistic``, ``first_batch``, ``batch_median``, ``jit`` (the first batch's excess
        over a typical batch: compilation), ``tracing`` (the rest), ``total``.
    meta : dict
        Settings (seed, budget, instrument, preset) for the sidecar file.
    """

    columns: dict
    preset: Preset
    sides: tuple
    light_angles: np.ndarray
    t_ballistic: np.ndarray
    R: np.ndarray
    T: np.ndarray
    A: np.ndarray
    T_scattered: np.ndarray
    R_stderr: np.ndarray
    T_stderr: np.ndarray
    A_stderr: np.ndarray
    t_ballistic_sampled: np.ndarray
    photons: int
    batches: int
    seconds: float
    median_rel_error: float
    converged: bool
    timings: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.columns["bsstdf"])

    def write(self, csv_path, *, exr: bool = True) -> dict:
        """Write ``SWEEP.csv`` with its sidecar ``SWEEP.json`` and image ``SWEEP.exr``, all or nothing
        (:func:`sim.sweepfile.write_sweep`).

        Returns
        -------
        dict of str -> Path : the files written (``csv``, ``json``, ``exr``).
        """
        return write_sweep(self, csv_path, exr=exr)

    def time_breakdown(self, write_seconds: float = 0.0) -> dict:
        """Where the time went, seconds: ``JIT``, ``tracing``, ``ballistic``, ``start+geometry+scene``
        (Mitsuba start, the tile, the scene: 0 for a sweep of a ready scene) and ``I/O`` (reading the
        draft and ``write_seconds`` of writing)."""
        t = self.timings
        return {"JIT": t["jit"], "tracing": t["tracing"], "ballistic": t["ballistic"],
                "start+geometry+scene": t.get("start", 0.0) + t.get("geometry", 0.0) + t.get("scene", 0.0),
                "I/O": t.get("read", 0.0) + write_seconds}

    def as_sweep_file(self) -> SweepFile:
        """The sweep as :func:`sim.sweepfile.read_sweep` would read it back from disk (no files written)."""
        return SweepFile(columns=dict(self.columns), sidecar=sidecar(self, {}))

    def side_block(self, name: str, side: str) -> np.ndarray:
        """Column ``name`` of one side as an (L, C) array (light configuration x camera configuration)."""
        mask = self.columns["side"] == side
        return np.asarray(self.columns[name])[mask].reshape(self.preset.n_lights, self.preset.n_cameras)


class BatchMean:
    """Running mean and standard error over equally weighted batches (Welford, vectorised)."""

    def __init__(self):
        self.n = 0
        self._mean = None
        self._m2 = None

    def add(self, x) -> None:
        x = np.asarray(x, dtype=float)
        self.n += 1
        if self._mean is None:
            self._mean, self._m2 = x.copy(), np.zeros_like(x)
            return
        delta = x - self._mean
        self._mean += delta / self.n
        self._m2 += delta * (x - self._mean)

    @property
    def mean(self) -> np.ndarray:
        return self._mean

    @property
    def stderr(self) -> np.ndarray:
        """Sample standard deviation over √n; NaN with fewer than 2 batches."""
        if self.n < 2:
            return np.full_like(self._mean, np.nan)
        return np.sqrt(self._m2 / (self.n - 1) / self.n)


def batch_seed(seed: int, index: int) -> int:
    """The tracer seed of batch ``index`` of a run with ``seed``: independent 32-bit streams."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1, dtype=np.uint32)[0])


def median_relative_error(mean, stderr, fraction: float = SIGNAL_FRACTION) -> float:
    """Median of stderr/mean over the points with mean >= ``fraction`` x the peak mean.

    0 when nothing is scattered at all (no point carries signal, nothing to refine).
    """
    mean = np.asarray(mean, dtype=float).ravel()
    stderr = np.asarray(stderr, dtype=float).ravel()
    peak = float(np.max(mean)) if mean.size else 0.0
    if not peak > 0:
        return 0.0
    keep = mean >= fraction * peak
    return float(np.median(stderr[keep] / mean[keep]))


def check_budget(*, side: str = "T", photons=None, rel_error=None, seed: int = 0,
                 batch_photons: int = DEFAULT_BATCH_PHOTONS, max_seconds=None) -> tuple:
    """Validate the run settings of :func:`simulate_sweep` (the CLI calls it before any work).

    Returns
    -------
    (photons, rel_error) : the budget, ``rel_error`` defaulting to :data:`DEFAULT_REL_ERROR`
        when neither is given.

    Raises
    ------
    InputError
        Both budgets given, or a value out of range; the section names the CLI option.
    """
    if side not in SIDES:
        raise InputError(f"side must be one of {', '.join(SIDES)}, not {side!r}", section="--side")
    if photons is not None and rel_error is not None:
        raise InputError("give either a photon budget or a relative-error target, not both",
                         section="--photons/--rel-error")
    if photons is None and rel_error is None:
        rel_error = DEFAULT_REL_ERROR
    if photons is not None and not (isinstance(photons, (int, np.integer)) and photons > 0):
        raise InputError(f"photons must be a positive integer, not {photons!r}", section="--photons")
    if rel_error is not None and not (0 < rel_error < 1):
        raise InputError(f"the relative-error target must lie in (0, 1), not {rel_error!r}", section="--rel-error")
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise InputError(f"seed must be a non-negative integer, not {seed!r}", section="--seed")
    if not (isinstance(batch_photons, (int, np.integer)) and batch_photons >= 2):
        raise InputError(f"batch_photons must be an integer >= 2, not {batch_photons!r}", section="--batch-photons")
    if max_seconds is not None and not max_seconds >= 0:
        raise InputError(f"max_seconds must be >= 0, not {max_seconds!r}", section="--max-seconds")
    return photons, rel_error


def _default_trace():
    from sim.tracer import trace

    return trace


def _default_ballistic():
    from sim.ballistic import ballistic_transmittance

    return ballistic_transmittance


def simulate_sweep(scene, preset: Preset, *, side: str = "T", photons: int | None = None,
                   rel_error: float | None = None, seed: int = 0, batch_photons: int = DEFAULT_BATCH_PHOTONS,
                   instrument: Instrument | None = None, max_seconds: float | None = None,
                   progress: bool = True, estimator: str = "nee", ballistic_rays: int = DEFAULT_BALLISTIC_RAYS,
                   trace=None, ballistic=None) -> SweepResult:
    """Run the sweep of ``preset`` on ``scene``.

    Parameters
    ----------
    scene : TracerScene
        From :func:`sim.scene.build_scene`.
    preset : Preset
    side : {"T", "R", "both"}
        Transmission (cameras on the back), reflection (front) or both.
    photons : int, optional
        Fixed budget: photons per light direction over all batches.
    rel_error : float in (0, 1), optional
        Target of the error control; default :data:`DEFAULT_REL_ERROR` when neither
        budget is given. Giving both is an error.
    seed : int >= 0
    batch_photons : int
        Photons per light direction in one batch (``rel_error`` mode).
    instrument : Instrument, optional
        Default ``Instrument()`` (1° aperture, 1° source, no exposure).
    max_seconds : float, optional
        Stop adding batches after this wall time (once :data:`MIN_BATCHES` are done);
        the result then says ``converged=False``.
    progress : bool
        A tqdm bar on stderr with the time left (only when stderr is a terminal).
    estimator : str
        Passed to the tracer (``"nee"``; the tracer may offer a bin-counting baseline).
    ballistic_rays : int
        Rays per light direction of the exact ballistic transmittance.
    trace, ballistic : callable, optional
        The tracer and the exact ballistic routine; default :func:`sim.tracer.trace` and
        :func:`sim.ballistic.ballistic_transmittance` (tests pass stand-ins).

    Returns
    -------
    SweepResult
    """
    photons, rel_error = check_budget(side=side, photons=photons, rel_error=rel_error, seed=seed,
                                      batch_photons=batch_photons, max_seconds=max_seconds)
    instrument = instrument or Instrument()
    trace = trace or _default_trace()
    ballistic = ballistic or _default_ballistic()
    sides = SIDES[side]

    if photons is not None:
        n_planned = max(MIN_BATCHES, math.ceil(photons / batch_photons))
        per_batch = math.ceil(photons / n_planned)
    else:
        n_planned, per_batch = MIN_BATCHES, batch_photons

    light_dirs = preset.light_dirs
    camera_dirs = np.concatenate([preset.camera_dirs(s) for s in sides])
    n_lights, n_cams = len(light_dirs), len(camera_dirs)

    start = time.perf_counter()
    t_ballistic = np.asarray(ballistic(scene, light_dirs, rays_per_light=ballistic_rays), dtype=float)
    ballistic_s = time.perf_counter() - start

    stats = {name: BatchMean() for name in TALLIED}
    f_stats = stats["f_scattered"]
    batch_seconds = []
    segments = 0
    rel = math.inf
    converged = True
    bar = _progress_bar(progress, n_planned, "photons" if photons is not None else f"rel-error {rel_error:g}")
    try:
        while True:
            t0 = time.perf_counter()
            tally = trace(scene, light_dirs, camera_dirs, per_batch, seed=batch_seed(seed, f_stats.n),
                          estimator=estimator, aperture_half_angle_deg=instrument.aperture_deg)
            batch_seconds.append(time.perf_counter() - t0)
            f = np.asarray(tally.f_scattered, dtype=float)
            _check_tally(f, (n_lights, n_cams))
            for name, stat in stats.items():
                stat.add(getattr(tally, name))
            segments += int(np.sum(tally.segments))
            n = f_stats.n
            if n >= 2:
                rel = median_relative_error(f_stats.mean, f_stats.stderr)
            bar.update(1)
            if photons is not None:
                if n >= n_planned:
                    break
                continue
            if np.isfinite(rel):
                bar.set_postfix_str(f"median rel. error {rel:.4f}")
            if n >= MIN_BATCHES and rel <= rel_error:
                break
            if n >= MIN_BATCHES and max_seconds is not None and time.perf_counter() - start >= max_seconds:
                converged = False
                break
            # rel ∝ 1/√n: project the batches still needed for the time-left estimate
            if np.isfinite(rel) and rel > 0:
                bar.total = max(n + 1, math.ceil(n * (rel / rel_error) ** 2), MIN_BATCHES)
                bar.refresh()
    finally:
        bar.close()
    seconds = time.perf_counter() - start

    columns, saturation = _table(preset, sides, f_stats.mean, f_stats.stderr,
                                 instrument.ballistic_peak(t_ballistic, light_dirs, camera_dirs), instrument)
    first = batch_seconds[0]
    typical = float(np.median(batch_seconds[1:])) if len(batch_seconds) > 1 else first
    jit = max(first - typical, 0.0)
    timings = {"ballistic": ballistic_s, "first_batch": first, "batch_median": typical, "jit": jit,
               "tracing": float(np.sum(batch_seconds)) - jit, "total": seconds}
    meta = {"preset": preset.to_dict(), "side": side, "seed": int(seed), "estimator": estimator,
            "ballistic_rays": ballistic_rays,
            "budget": {"photons": photons, "rel_error": rel_error, "batch_photons": per_batch,
                       "max_seconds": max_seconds, "min_batches": MIN_BATCHES,
                       "signal_fraction": SIGNAL_FRACTION},
            "instrument": instrument.to_dict(), "exposure_saturation": saturation, "segments": segments}
    r, t, a = stats["R"], stats["T"], stats["A"]
    return SweepResult(columns=columns, preset=preset, sides=sides, light_angles=preset.light_angles,
                       t_ballistic=t_ballistic, R=r.mean, T=t.mean + t_ballistic, A=a.mean, T_scattered=t.mean,
                       R_stderr=r.stderr, T_stderr=t.stderr, A_stderr=a.stderr,
                       t_ballistic_sampled=stats["t_ballistic_sampled"].mean, photons=per_batch * f_stats.n,
                       batches=f_stats.n,
                       seconds=seconds, median_rel_error=rel, converged=converged, timings=timings, meta=meta)


def _check_tally(f: np.ndarray, shape: tuple) -> None:
    """A tracer bug must not pass silently into a sweep file."""
    if f.shape != shape:
        raise RuntimeError(f"tracer returned f_scattered of shape {f.shape}, expected {shape}")
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise RuntimeError("tracer returned a negative or non-finite scattered value")


def _table(preset: Preset, sides: tuple, scattered: np.ndarray, stderr: np.ndarray, peak: np.ndarray,
           instrument: Instrument) -> tuple[dict, float | None]:
    """The per-row columns (side blocks in order, each (L, C) block raveled row-major: SPEC order)
    and the exposure's saturation level, sr^-1 (None without exposure emulation)."""
    rows = preset.rows(sides[0])
    k = len(sides)
    total = scattered + peak
    columns = {
        **{axis: np.tile(rows[axis], k) for axis in COLUMNS[:4]},
        "side": np.repeat(np.array(sides), len(preset)),
        # (L, k*C) -> side blocks of (L, C), each raveled light-major
        "bsstdf": _side_major(total, k),
        "bsstdf_scattered": _side_major(scattered, k),
        "stderr": _side_major(stderr, k),
    }
    if instrument.exposure is None:
        return columns, None
    reading, clipped, below, saturation = instrument.exposure.apply(columns["bsstdf"], columns["bsstdf_scattered"])
    columns.update(bsstdf=reading, clipped=clipped, below_floor=below)
    return columns, saturation


def _side_major(a: np.ndarray, k: int) -> np.ndarray:
    """(L, k*C) with the k sides' cameras side by side -> (k*L*C,) in side, light, camera order."""
    n_l = a.shape[0]
    return a.reshape(n_l, k, -1).transpose(1, 0, 2).ravel()


def _progress_bar(enabled: bool, total: int, what: str):
    """tqdm on stderr with a time-left estimate; silent when disabled or not on a terminal."""
    from tqdm import tqdm

    return tqdm(total=total, desc=f"sweep ({what})", unit="batch", file=sys.stderr, leave=False,
                disable=not (enabled and sys.stderr.isatty()))
