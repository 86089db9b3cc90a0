"""The virtual gonioreflectometer's sweep: independent batches, error control, time limit, resume.

A sweep traces every light direction of a :class:`~sim.presets.Preset` against every
camera direction of the chosen side(s) in independent *batches*. Batch ``i`` uses the
seed :func:`batch_seed` ``(seed, i)``, so the same seed gives the same numbers (for the
same variant), and the batches are statistically independent. The estimate is the mean
over batches.

Standard errors come from the photons, not from the batches: the tracer reports each
batch mean's standard error from the photon-to-photon spread inside the batch
(``Tally.f_stderr``, ``R_stderr``, ...; its photons are independent), and for B equal
batches the mean's variance is Σ_b stderr_b² / B². With ~1000 photons per batch this is
far steadier than the spread of a handful of batch means (with 9 batches that one
scatters by about 25 %), and it exists from the first batch on. The batches' own spread
is kept as a cross-check (sidecar ``stderr.batch_spread_ratio``, ≈ 1 when all is well).

Budget (exactly one of):

* ``photons=N``: N photons per light direction in all, split into at least
  :data:`SPLIT_BATCHES` equal batches (so a fixed budget has points at which Ctrl-C and
  the time limit can stop it);
* ``rel_error=E``: batches of ``batch_photons`` until the median relative standard error
  over the points carrying at least 1 % of the sweep's peak scattered value
  (:func:`median_relative_error`) is at most E, after at least :data:`MIN_BATCHES`
  batches.

Time limit (``max_seconds``, default :data:`DEFAULT_MAX_SECONDS`; None: none). Once a
batch time free of compilation is known (after the second batch, or at once when resuming)
the time to the budget is estimated (error ∝ 1/√photons): a run whose estimate exceeds the
limit is refused there and then with :class:`BudgetExceeded` (an :class:`InputError`;
nothing is returned, nothing written). That check is made once. A run that passed it but
would overrun later (the estimate was optimistic) stops before the batch that would end past
the limit and returns what it has, marked incomplete (``stopped="time limit"``,
``converged=False``), with the state to resume it.

Ctrl-C (KeyboardInterrupt) during the batches raises :class:`SweepInterrupted` (a
KeyboardInterrupt) carrying the sweep of the batches finished so far, marked incomplete
(``stopped="interrupted"``); before the first batch finished it is a plain KeyboardInterrupt.

Resume: every result carries its :class:`SweepState` (the running means, the pooled
per-photon variances, the batch count, the exact T_b, the settings and the fabric's
fingerprint); :meth:`SweepResult.write` stores it beside an incomplete sweep as
``SWEEP.resume.npz`` (:mod:`sim.sweepfile`). ``simulate_sweep(..., resume_from=...)`` continues
from it: batch i is still traced with ``batch_seed(seed, i)`` and added in the same order, so
a resumed run ends with exactly the numbers (every column, bit for bit) of an uninterrupted
run that ends at the same batch count. Everything that fixes the batches' numbers (preset
axes, side, seed, photons per batch, estimator and light sharing, instrument, ballistic rays, the fabric) must
match, or the resume is refused; the budget and the time limit may change.

The ballistic transmittance T_b comes from the exact ballistic routine, not from the
photons, and becomes a finite peak only through the :class:`~sim.instrument.Instrument`.

Rows (docs/formats.md): for each side (``T`` block first when both), light elevation, light
azimuth, camera elevation, camera azimuth, outer to inner.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from sim.ballistic import DEFAULT_BALLISTIC_RAYS, ballistic_transmittance  # the exact T_b (no Dr.Jit import)
from sim.instrument import Instrument
from sim.presets import Preset
from sim.truncation import check_truncated
from sim.sweepfile import (CHANNEL_VALUES, CHANNELS, COLUMNS, SIDECAR_COLOUR, SweepFile, channel_column, read_sidecar,
                           sidecar, state_path, write_sweep)
from weave.errors import InputError
from weave.turnover import check_face

MIN_BATCHES = 2  # fewest batches before the error control may stop (the 2nd gives a batch time free of JIT)
SPLIT_BATCHES = 4  # a photon budget is split into at least this many batches (points to stop and resume at)
DEFAULT_MAX_SECONDS = 600.0  # time limit of a sweep, seconds (None: no limit)
DEFAULT_REL_ERROR = 0.02  # median relative standard error of a default sweep
DEFAULT_LIGHTS = "shared"  # one walk serves every light (sim.tracer.trace, lights=); "separate": a beam per light
#: Photons per light direction in one batch, by light sharing: with shared lights each of these
#: walks serves every light (one batch of a real draft about 1-2 s on 2 cores), with separate
#: lights each light gets its own (48 x as many walks at OGM-3).
BATCH_PHOTONS = {"shared": 16384, "separate": 1024}
SIGNAL_FRACTION = 0.01  # points below this fraction of the peak scattered value do not steer --rel-error
TRUNCATION_REMEDY = ("lower the yarns' albedo (--albedo) or σ_t (--sigma-t), or raise the tracer's "
                     "collision bound (sim.tracer.MAX_COLLISIONS)")  # what a refused sweep is told
SIDES = {"T": ("T",), "R": ("R",), "both": ("T", "R")}
TALLIED = ("f_scattered", "R", "T", "A", "t_ballistic_sampled", "truncated")  # Tally fields averaged over batches
STDERR_FIELDS = {"f_scattered": "f_stderr", "R": "R_stderr", "T": "T_stderr", "A": "A_stderr"}
"""Tally fields whose per-photon standard error (the Tally field named by the value) is pooled over batches."""
CHANNEL_TALLIED = ("f_channels", "R_channels", "T_channels", "A_channels")
"""Tally fields of a colour trace (:attr:`sim.tracer.Tally.f_channels`, ...), averaged over batches when present."""
CHANNEL_STDERR_FIELDS = {"f_channels": "f_channels_stderr"}
"""Their fields with a per-photon standard error, pooled like :data:`STDERR_FIELDS`."""
STATE_FORMAT = "weave-sim sweep state 1"


@dataclass(frozen=True)
class SweepOptions:
    """How :func:`simulate_sweep` runs a sweep: its side, budget, seed, batches, instrument and time limit.

    Checked when made (InputError, one line; the section names the command-line option).

    Attributes
    ----------
    side : {"T", "R", "both"}
        Transmission (cameras on the back), reflection (front) or both.
    photons : int > 0, optional
        Fixed budget: photons per light direction over all batches (split into at least
        :data:`SPLIT_BATCHES` equal batches).
    rel_error : float in (0, 1), optional
        Target of the error control: batches until the median relative standard error
        (:func:`median_relative_error`) is at most this. :data:`DEFAULT_REL_ERROR` (0.02) when
        neither budget is given; giving both is an error.
    seed : int >= 0
        Same seed, same variant: the same numbers (batch ``i`` traces with :func:`batch_seed`).
    batch_photons : int >= 2, optional
        Photons per light direction in one batch (default :data:`BATCH_PHOTONS` of ``lights``).
    instrument : sim.instrument.Instrument
        Camera aperture, source size and exposure emulation (default ``Instrument()``: 1°, 1°, none).
    max_seconds : float >= 0 or None, seconds
        Time limit of the sweep (ballistic part and batches, not the tile and scene built before
        it; default :data:`DEFAULT_MAX_SECONDS`, 600; None: none). A run estimated to exceed it is
        refused (:class:`BudgetExceeded`) as soon as the estimate exists; one that still runs into
        it stops before the batch that would end past it and returns an incomplete sweep
        (``converged=False``, ``stopped="time limit"``).
    progress : bool
        A tqdm bar on stderr with the time left (only when stderr is a terminal; default off).
    estimator : str
        Passed to the tracer (``"nee"``; the tracer may offer a bin-counting baseline).
    lights : {"shared", "separate"}
        One walk serves every light (default, :data:`DEFAULT_LIGHTS`; "photons per light" then
        counts walks, each a weighted sample of every light) or each light its own photons
        (:func:`sim.tracer.trace`); the same sweep in expectation, the shared walks 3-7x faster at
        equal error (README, Benchmarks).
    ballistic_rays : int
        Rays per light direction of the exact ballistic transmittance.
    face : {"front", "back"}
        The face the light arrives at (default front). ``"back"`` traces the draft turned over
        (:func:`weave.turnover.turned_over`), so a back sweep's angles are in the turned-over frame
        (docs/formats.md); :func:`sim.pipeline.simulate_draft` turns the draft, :func:`simulate_sweep`
        traces the scene it is given.

    Examples
    --------
    >>> SweepOptions(rel_error=0.05, seed=3).budget
    (None, 0.05)
    >>> SweepOptions().budget
    (None, 0.02)
    >>> SweepOptions(photons=1000, rel_error=0.05)
    Traceback (most recent call last):
    ...
    weave.errors.InputError: [--photons/--rel-error]: give either a photon budget or a relative-error target, not both
    """

    side: str = "T"
    photons: int | None = None
    rel_error: float | None = None
    seed: int = 0
    batch_photons: int | None = None
    instrument: Instrument = field(default_factory=Instrument)
    max_seconds: float | None = DEFAULT_MAX_SECONDS
    progress: bool = False
    estimator: str = "nee"
    lights: str = DEFAULT_LIGHTS
    ballistic_rays: int = DEFAULT_BALLISTIC_RAYS
    face: str = "front"

    def __post_init__(self):
        if self.instrument is None:
            object.__setattr__(self, "instrument", Instrument())
        if self.side not in SIDES:
            raise InputError(f"side must be one of {', '.join(SIDES)}, not {self.side!r}", section="--side")
        check_face(self.face)
        photons, rel_error = self.photons, self.rel_error
        if photons is not None and rel_error is not None:
            raise InputError("give either a photon budget or a relative-error target, not both",
                             section="--photons/--rel-error")
        if photons is not None and not (isinstance(photons, (int, np.integer)) and photons > 0):
            raise InputError(f"photons must be a positive integer, not {photons!r}", section="--photons")
        if rel_error is not None and not (0 < rel_error < 1):
            raise InputError(f"the relative-error target must lie in (0, 1), not {rel_error!r}",
                             section="--rel-error")
        if not (isinstance(self.seed, (int, np.integer)) and self.seed >= 0):
            raise InputError(f"seed must be a non-negative integer, not {self.seed!r}", section="--seed")
        if self.lights not in BATCH_PHOTONS:
            raise InputError(f"lights must be one of {', '.join(BATCH_PHOTONS)}, not {self.lights!r}",
                             section="--lights")
        batch = self.batch_photons
        if batch is not None and not (isinstance(batch, (int, np.integer)) and batch >= 2):
            raise InputError(f"batch_photons must be an integer >= 2, not {batch!r}", section="--batch-photons")
        if self.max_seconds is not None and not self.max_seconds >= 0:
            raise InputError(f"max_seconds must be >= 0, not {self.max_seconds!r}", section="--max-seconds")

    @property
    def budget(self) -> tuple:
        """(photons, rel_error): the budget, ``rel_error`` :data:`DEFAULT_REL_ERROR` when neither is given."""
        if self.photons is None and self.rel_error is None:
            return None, DEFAULT_REL_ERROR
        return self.photons, self.rel_error

    def per_batch(self) -> tuple:
        """(batches planned or None, photons per light direction in one batch) (:func:`plan_batches`)."""
        return plan_batches(self.photons, self.batch_photons or BATCH_PHOTONS[self.lights])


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
        Standard errors from the per-photon spread, pooled over batches (T's is
        T_scattered's: T_b is exact).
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
        True when the run reached its budget (the ``rel_error`` target, or all ``photons``);
        False when the time limit or Ctrl-C stopped it first (an incomplete sweep).
    timings : dict of str -> float, seconds
        ``ballistic``, ``first_batch``, ``batch_median``, ``jit`` (the first batch's excess
        over a typical batch: compilation), ``tracing`` (the rest), ``total``.
    meta : dict
        Settings (seed, budget, instrument, preset) for the sidecar file.
    stopped : str
        Why the batches ended: ``"target"`` (``rel_error`` reached), ``"budget"`` (all
        ``photons`` traced), ``"time limit"`` or ``"interrupted"`` (Ctrl-C).
    state : SweepState or None
        What a later run needs to continue this one (``resume_from``).
    truncated : (L,) float or None
        Weight of the walks cut at the tracer's collision bound (booked in A), per light
        direction (:mod:`sim.truncation`: a warning above 1e-4, an error above 1e-2).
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
    stopped: str = "budget"
    state: "SweepState | None" = None
    truncated: "np.ndarray | None" = None

    @property
    def complete(self) -> bool:
        """False for a sweep stopped by the time limit or Ctrl-C before its budget."""
        return self.converged

    def __len__(self) -> int:
        return len(self.columns["bsstdf"])

    def write(self, csv_path, *, exr: bool = True, state: bool | None = None) -> dict:
        """Write ``SWEEP.csv`` with its sidecar ``SWEEP.json`` and image ``SWEEP.exr``, all or nothing
        (:func:`sim.sweepfile.write_sweep`); an incomplete sweep also gets ``SWEEP.resume.npz``, its
        :class:`SweepState` (``state=True``: whatever the sweep, ``False``: never).

        Returns
        -------
        dict of str -> Path : the files written (``csv``, ``json``, ``exr``, ``state``).
        """
        return write_sweep(self, csv_path, exr=exr, state=state)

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


class BudgetExceeded(InputError):
    """A run refused because its estimated time exceeds the time limit (:func:`simulate_sweep`).

    Attributes
    ----------
    estimated_seconds : float
        The estimated time of the whole run (elapsed + still to trace), seconds.
    max_seconds : float
    """

    def __init__(self, message: str, *, estimated_seconds: float, max_seconds: float):
        self.estimated_seconds, self.max_seconds = estimated_seconds, max_seconds
        super().__init__(message, section="--max-seconds")


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep's batches; ``result`` is the sweep of the batches finished before it
    (``stopped="interrupted"``, ``converged=False``), ready to write and to resume."""

    def __init__(self, result: "SweepResult"):
        super().__init__(f"sweep interrupted after {result.batches} batches")
        self.result = result


@dataclass(frozen=True)
class SweepState:
    """Everything a sweep needs to go on where it stopped (``resume_from`` of :func:`simulate_sweep`).

    Each batch gives a new state (:meth:`added`); the old one is left as it was, so a Ctrl-C
    anywhere leaves a consistent state of whole batches.

    Attributes
    ----------
    settings : dict
        What fixes every batch's numbers (:func:`run_settings`); a resume must match it.
    fabric_id : str or None
        Fingerprint of the scene's fabric (:meth:`sim.pipeline.PreparedFabric.fingerprint`);
        None when the caller gave none (then a resume cannot check it).
    batches : int
    mean, m2 : dict of str -> array
        Per :data:`TALLIED` field: the running mean over batches and the sum of squared
        deviations from it (Welford; ``m2`` gives the batches' own spread, a cross-check).
    var_sum : dict of str -> array
        Per :data:`STDERR_FIELDS` field: Σ over batches of the batch mean's per-photon variance
        (the tracer's standard error squared); the mean's variance is ``var_sum / batches²``.
    t_ballistic : (L,) array
        The exact ballistic transmittance (computed once, reused on resume).
    ballistic_seconds : float
    batch_seconds : tuple of float
        Wall time of every batch, all sessions.
    session_starts : tuple of int
        Index of each session's first batch (its time includes the kernels' compilation).
    segments : int
        Ray segments traced in all.
    seconds : float
        Wall time of all sessions before the current one.
    """

    settings: dict
    fabric_id: str | None
    batches: int
    mean: dict
    m2: dict
    var_sum: dict
    t_ballistic: np.ndarray
    ballistic_seconds: float = 0.0
    batch_seconds: tuple = ()
    session_starts: tuple = ()
    segments: int = 0
    seconds: float = 0.0

    @classmethod
    def empty(cls, settings: dict, fabric_id, t_ballistic, ballistic_seconds: float = 0.0) -> "SweepState":
        return cls(settings=settings, fabric_id=fabric_id, batches=0, mean={}, m2={}, var_sum={},
                   t_ballistic=np.asarray(t_ballistic, dtype=float), ballistic_seconds=float(ballistic_seconds))

    def added(self, tally, seconds: float) -> "SweepState":
        """The state with one more batch (``tally``, traced in ``seconds``)."""
        n = self.batches + 1
        mean, m2, var_sum = dict(self.mean), dict(self.m2), dict(self.var_sum)
        colour = tuple(name for name in CHANNEL_TALLIED if getattr(tally, name, None) is not None)
        for name in TALLIED + colour:
            x = np.asarray(getattr(tally, name), dtype=float)
            if n == 1:
                mean[name], m2[name] = x.copy(), np.zeros_like(x)
            else:  # Welford, as before per-photon errors: the means are bit for bit those of earlier versions
                delta = x - self.mean[name]
                mean[name] = self.mean[name] + delta / n
                m2[name] = self.m2[name] + delta * (x - mean[name])
        errors = {**STDERR_FIELDS, **{k: v for k, v in CHANNEL_STDERR_FIELDS.items() if k in colour}}
        for name, err in errors.items():
            v = np.asarray(getattr(tally, err), dtype=float) ** 2
            var_sum[name] = v if n == 1 else self.var_sum[name] + v
        return replace(self, batches=n, mean=mean, m2=m2, var_sum=var_sum,
                       batch_seconds=self.batch_seconds + (float(seconds),),
                       segments=self.segments + int(np.sum(tally.segments)))

    def new_session(self) -> "SweepState":
        """The state at the start of a run that continues it (its next batch compiles the kernels)."""
        return replace(self, session_starts=self.session_starts + (self.batches,))

    def stderr(self, name: str) -> np.ndarray:
        """Standard error of the mean of ``name`` from the per-photon spread, pooled over batches."""
        return np.sqrt(self.var_sum[name]) / self.batches

    def batch_stderr(self, name: str) -> np.ndarray:
        """Standard error from the spread of the batch means (NaN with fewer than 2 batches)."""
        if self.batches < 2:
            return np.full_like(self.mean[name], np.nan)
        return np.sqrt(self.m2[name] / (self.batches - 1) / self.batches)

    def rel_error(self) -> float:
        """The error-control figure (:func:`median_relative_error`); inf before the first batch."""
        if self.batches == 0:
            return math.inf
        return median_relative_error(self.mean["f_scattered"], self.stderr("f_scattered"))

    def batch_spread_ratio(self) -> float | None:
        """√(mean over the signal points of (batch-spread variance) / (per-photon variance)): ≈ 1 when
        the per-photon errors are honest (both variances are unbiased); None under 2 batches."""
        if self.batches < 2:
            return None
        f, e, b = self.mean["f_scattered"], self.stderr("f_scattered"), self.batch_stderr("f_scattered")
        peak = float(np.max(f)) if f.size else 0.0
        keep = (f >= SIGNAL_FRACTION * peak) & (e > 0) if peak > 0 else np.zeros(f.shape, bool)
        return float(np.sqrt(np.mean((b[keep] / e[keep]) ** 2))) if np.any(keep) else None

    def typical_batch_seconds(self) -> float | None:
        """Median time of the batches that compiled nothing (not a session's first); None before one."""
        starts = set(self.session_starts)
        times = [t for i, t in enumerate(self.batch_seconds) if i not in starts]
        return float(np.median(times)) if times else None

    # ---- file form: one .npz, arrays as they are (float64: exact), the rest as JSON
    def save(self, file) -> None:
        """Write the state as ``.npz`` to a path or binary file object (exact: a resume continues bit for bit)."""
        header = {"format": STATE_FORMAT, "settings": self.settings, "fabric_id": self.fabric_id,
                  "batches": self.batches, "ballistic_seconds": self.ballistic_seconds,
                  "batch_seconds": list(self.batch_seconds), "session_starts": list(self.session_starts),
                  "segments": self.segments, "seconds": self.seconds}
        arrays = {"t_ballistic": self.t_ballistic}
        for kind in ("mean", "m2", "var_sum"):
            arrays.update({f"{kind}.{name}": a for name, a in getattr(self, kind).items()})
        np.savez(file, header=np.array(json.dumps(header, allow_nan=False)), **arrays)

    @classmethod
    def load(cls, path) -> "SweepState":
        """Read a state written by :meth:`save`.

        Raises
        ------
        InputError
            A missing, unreadable or foreign file.
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                header = json.loads(str(data["header"]))
                arrays = {k: data[k] for k in data.files if k != "header"}
        except FileNotFoundError:
            raise InputError("no resume state beside this sweep (only an incomplete sweep keeps one)",
                             file=str(path)) from None
        except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
            raise InputError(f"not a sweep resume state ({type(exc).__name__}: {exc})", file=str(path)) from None
        if not isinstance(header, dict) or header.get("format") != STATE_FORMAT:
            raise InputError(f"not a {STATE_FORMAT} file", file=str(path))
        parts = {kind: {k.split(".", 1)[1]: v for k, v in arrays.items() if k.startswith(kind + ".")}
                 for kind in ("mean", "m2", "var_sum")}
        try:
            return cls(settings=header["settings"], fabric_id=header["fabric_id"], batches=int(header["batches"]),
                       t_ballistic=arrays["t_ballistic"], ballistic_seconds=float(header["ballistic_seconds"]),
                       batch_seconds=tuple(header["batch_seconds"]), session_starts=tuple(header["session_starts"]),
                       segments=int(header["segments"]), seconds=float(header["seconds"]), **parts)
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"incomplete sweep resume state ({type(exc).__name__}: {exc})", file=str(path)) from None


def run_settings(preset: Preset, side: str, seed: int, batch_photons: int, estimator: str, lights: str,
                 instrument: Instrument, ballistic_rays: int) -> dict:
    """What fixes the numbers of every batch of a sweep (a resume must match it), JSON-ready.

    ``batch_photons`` is the photons per light direction of one batch as traced (for a photon
    budget: ``ceil(photons / batches)``, :func:`plan_batches`). The budget itself is not part
    of it: a resume may aim further or stop earlier.
    """
    axes = {k: v for k, v in preset.to_dict().items() if k not in ("name", "description")}
    record = {"preset": axes, "side": side, "seed": int(seed), "batch_photons": int(batch_photons),
              "estimator": estimator, "lights": lights, "instrument": instrument.to_dict(),
              "ballistic_rays": int(ballistic_rays),
              "tallied": list(TALLIED)}
    return json.loads(json.dumps(record))  # as a file would give it back (lists, floats)


SETTING_NAMES = {"preset": "preset", "side": "--side", "seed": "--seed", "batch_photons": "photons per batch",
                 "estimator": "estimator", "lights": "light sharing (--lights)",
                 "instrument": "instrument (--aperture-deg, --source-radius-deg, --dynamic-range-db)",
                 "ballistic_rays": "ballistic rays", "tallied": "tallied fields"}


def check_resume(state: SweepState, settings: dict, fabric_id=None, *, where: str = "") -> None:
    """Refuse to continue ``state`` with other ``settings`` (:func:`run_settings`) or another fabric.

    ``fabric_id`` None skips the fabric check (a caller that has no fingerprint).

    Raises
    ------
    InputError
        One line naming what differs.
    """
    differ = [k for k in sorted(set(settings) | set(state.settings)) if state.settings.get(k) != settings.get(k)]
    if differ:
        def show(v):
            return json.dumps(v)
        what = "; ".join(f"{SETTING_NAMES.get(k, k)} differs" if isinstance(state.settings.get(k), dict)
                         else f"{SETTING_NAMES.get(k, k)} {show(state.settings.get(k))} there, "
                              f"{show(settings.get(k))} now" for k in differ)
        raise InputError(f"cannot resume: it was traced with other settings ({what}); give the same "
                         "settings, or run afresh without resuming", file=where or None, section="--resume")
    if fabric_id is not None and state.fabric_id is not None and fabric_id != state.fabric_id:
        raise InputError("cannot resume: it was traced on another fabric (draft, optics, tile or variant "
                         "differ); resume with the fabric it was made from, or run afresh", file=where or None,
                         section="--resume")


def load_state(source) -> SweepState:
    """The :class:`SweepState` to resume from: a state, a :class:`SweepResult` (its ``state``), or
    the path of a sweep CSV written by :meth:`SweepResult.write` (its ``SWEEP.resume.npz``).

    Raises
    ------
    InputError
        No such sweep, a complete sweep (it keeps no state), or a state that does not belong
        to its sidecar.
    """
    if isinstance(source, SweepState):
        return source
    if isinstance(source, SweepResult):
        if source.state is None:
            raise InputError("this sweep result carries no state to resume from", section="--resume")
        return source.state
    csv_path = Path(source)
    if not csv_path.is_file():
        raise InputError("no such sweep to resume", file=str(csv_path), section="--resume")
    record = read_sidecar(csv_path)
    if record.get("format") != "weave-sim sweep":
        raise InputError("not a simulated sweep (its sidecar is missing or foreign): nothing to resume",
                         file=str(csv_path), section="--resume")
    if record.get("complete", True) and not (record.get("files") or {}).get("state"):
        rel = record.get("median_rel_error")
        raise InputError(f"the sweep is complete ({record.get('batches')} batches, median rel. error "
                         f"{rel if rel is None else f'{rel:.4g}'}) and keeps no resume state: nothing to resume",
                         file=str(csv_path), section="--resume")
    state = SweepState.load(state_path(csv_path))
    if state.batches != record.get("batches"):
        raise InputError(f"the resume state holds {state.batches} batches, the sweep {record.get('batches')}: "
                         "they do not belong together", file=str(state_path(csv_path)), section="--resume")
    return state


def sweep_settings(preset: Preset, options: SweepOptions) -> tuple:
    """(batches planned or None, photons per light per batch, :func:`run_settings`) of a run of
    :func:`simulate_sweep` with ``options``."""
    n_planned, per_batch = options.per_batch()
    o = options
    return n_planned, per_batch, run_settings(preset, o.side, o.seed, per_batch, o.estimator, o.lights,
                                              o.instrument, o.ballistic_rays)


def resumable_state(resume_from, settings: dict, fabric_id=None, *, n_planned: int | None = None,
                    photons: int | None = None) -> SweepState:
    """The state of ``resume_from`` (:func:`load_state`), refused (InputError naming the sweep file)
    unless it was traced with ``settings`` on the fabric ``fabric_id`` (:func:`check_resume`) and
    holds no more batches than a photon budget plans (``n_planned``)."""
    state = load_state(resume_from)
    where = "" if isinstance(resume_from, (SweepState, SweepResult)) else str(resume_from)
    check_resume(state, settings, fabric_id, where=where)
    if n_planned is not None and state.batches > n_planned:
        raise InputError(f"cannot resume: the sweep has {state.batches} batches already, more than the "
                         f"{n_planned} that --photons {photons} plans", file=where or None, section="--resume")
    return state


def plan_batches(photons: int | None, batch_photons: int) -> tuple:
    """(batches planned or None, photons per light per batch) of a budget."""
    if photons is None:
        return None, int(batch_photons)
    n_planned = max(SPLIT_BATCHES, math.ceil(photons / batch_photons))
    return n_planned, math.ceil(photons / n_planned)


def format_duration(seconds: float) -> str:
    """A duration for messages: ``45 s``, ``12 min``, ``5.3 h``, ``41 days``, ``3.2e+04 years``."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 172800:
        return f"{seconds / 3600:.1f} h"
    days = seconds / 86400
    return f"{days:.0f} days" if days < 1000 else f"{days / 365.25:.2g} years"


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


def _default_trace():
    from sim.tracer import trace

    return trace


def simulate_sweep(scene, preset: Preset, options: SweepOptions | None = None, *, resume_from=None,
                   fabric_id: str | None = None, trace=None, ballistic=None, clock=None) -> SweepResult:
    """Run the sweep of ``preset`` on ``scene``.

    Parameters
    ----------
    scene : TracerScene
        From :func:`sim.scene.build_scene`.
    preset : Preset
    options : SweepOptions, optional
        Side, budget, seed, batches, instrument, time limit (default ``SweepOptions()``: T, the
        default error target, seed 0).
    resume_from : SweepState, SweepResult or path, optional
        Continue that sweep (:func:`load_state`: a path is the sweep CSV of an incomplete
        sweep). Its settings and fabric must be this run's; the budget may differ. The
        result equals, bit for bit, that of one uninterrupted run ending at the same batch.
    fabric_id : str, optional
        Fingerprint of the scene's fabric, stored in the state and checked on resume
        (:func:`sim.simulate_draft` passes :meth:`~sim.pipeline.PreparedFabric.fingerprint`).
    trace, ballistic : callable, optional
        The tracer and the exact ballistic routine; default :func:`sim.tracer.trace` and
        :func:`sim.ballistic.ballistic_transmittance` (tests pass stand-ins). ``trace`` must
        return a Tally with the means and their per-photon standard errors
        (:data:`STDERR_FIELDS`).
    clock : callable, optional
        Seconds now (default :func:`time.perf_counter`; tests pass a fake one).

    Returns
    -------
    SweepResult

    Raises
    ------
    InputError
        Bad settings, a resume that does not match (before any tracing).
    BudgetExceeded
        The estimated time exceeds ``max_seconds`` (after the first batches; nothing returned).
    SweepInterrupted
        Ctrl-C after at least one batch: ``.result`` is the incomplete sweep so far.
    """
    options = options or SweepOptions()
    photons, rel_error = options.budget
    side, seed, instrument, max_seconds = options.side, options.seed, options.instrument, options.max_seconds
    trace = trace or _default_trace()
    ballistic = ballistic or ballistic_transmittance
    clock = clock or time.perf_counter
    sides = SIDES[side]
    n_planned, per_batch, settings = sweep_settings(preset, options)

    if getattr(scene, "channels", 1) > 1 and instrument.exposure is not None:
        raise InputError("the exposure emulation (--dynamic-range-db) meters one monochrome exposure; a colour "
                         "sweep (an RGB variant) cannot take it: drop one of them", section="--dynamic-range-db")
    light_dirs = preset.light_dirs
    camera_dirs = np.concatenate([preset.camera_dirs(s) for s in sides])
    n_lights, n_cams = len(light_dirs), len(camera_dirs)

    start = clock()
    if resume_from is not None:
        state = resumable_state(resume_from, settings, fabric_id, n_planned=n_planned, photons=photons).new_session()
        ballistic_s = 0.0
    else:
        t_ballistic = np.asarray(ballistic(scene, light_dirs, rays_per_light=options.ballistic_rays), dtype=float)
        ballistic_s = clock() - start
        state = SweepState.empty(settings, fabric_id, t_ballistic, ballistic_s).new_session()
    first_batch = state.batches  # this session's first batch (it compiles the kernels)
    earlier_seconds = state.seconds

    stopped = None
    estimate_checked = max_seconds is None
    bar = _progress_bar(options.progress, n_planned or MIN_BATCHES,
                        "photons" if photons is not None else f"rel-error {rel_error:g}")
    bar.update(state.batches)
    try:
        while True:
            n, rel = state.batches, state.rel_error()
            if photons is not None and n >= n_planned:
                stopped = "budget"
                break
            if photons is None and n >= MIN_BATCHES and rel <= rel_error:
                stopped = "target"
                break
            # batches still to trace: a photon budget's rest, or rel ∝ 1/√n projected
            if photons is not None:
                todo = n_planned - n
            elif np.isfinite(rel):
                todo = max(MIN_BATCHES - n, math.ceil(n * (rel / rel_error) ** 2) - n, 1)
                bar.total = n + todo
                bar.refresh()
            else:
                todo = None
            typical = state.typical_batch_seconds()
            if max_seconds is not None and typical is not None and todo is not None:
                elapsed = clock() - start
                if not estimate_checked:  # once, as soon as an estimate exists: refuse before wasting time
                    estimate_checked = True
                    estimate = elapsed + todo * typical
                    if estimate > max_seconds:
                        raise BudgetExceeded(_over_budget(photons, rel_error, rel, n, todo, per_batch, typical,
                                                          estimate, max_seconds),
                                             estimated_seconds=estimate, max_seconds=max_seconds)
                if n > 0 and elapsed + typical > max_seconds:  # the next batch would end past the limit
                    stopped = "time limit"
                    break
            elif max_seconds is not None and n > first_batch and clock() - start >= max_seconds:
                stopped = "time limit"  # over the limit before any batch time free of compilation
                break
            t0 = clock()
            tally = trace(scene, light_dirs, camera_dirs, per_batch, seed=batch_seed(seed, n),
                          estimator=options.estimator, aperture_half_angle_deg=instrument.aperture_deg,
                          lights=options.lights)
            seconds = clock() - t0
            _check_tally(tally, (n_lights, n_cams))
            state = state.added(tally, seconds)  # one assignment: a Ctrl-C leaves whole batches only
            bar.update(1)
            if photons is None:
                bar.set_postfix_str(f"median rel. error {state.rel_error():.4f}")
    except KeyboardInterrupt:
        if state.batches == 0:
            raise
        stopped = "interrupted"
    finally:
        bar.close()
    seconds = clock() - start
    state = replace(state, seconds=earlier_seconds + seconds)

    result = _result(state, preset, sides, side, instrument, light_dirs, camera_dirs, photons, rel_error,
                     max_seconds, per_batch, stopped, seconds, ballistic_s, first_batch)
    if stopped == "interrupted":  # Ctrl-C keeps what was traced; its sidecar carries the truncated weight
        raise SweepInterrupted(result)
    check_truncated(result.truncated, what="the sweep", remedy=TRUNCATION_REMEDY, section="optics")
    return result


def _over_budget(photons, rel_error, rel, n, todo, per_batch, typical, estimate, max_seconds) -> str:
    """The one line of a refused run (:class:`BudgetExceeded`)."""
    if photons is not None:
        return (f"--photons {photons} needs {todo} more batches of {per_batch} photons at {typical:.2g} s each: "
                f"an estimated {format_duration(estimate)} in all, over --max-seconds {max_seconds:g}; "
                "raise --max-seconds or lower --photons")
    return (f"reaching --rel-error {rel_error:g} (now {rel:.3g} after {n} batches) needs about {todo:.3g} more "
            f"batches of {per_batch} photons at {typical:.2g} s each: an estimated {format_duration(estimate)} in "
            f"all, over --max-seconds {max_seconds:g}; raise --max-seconds or loosen --rel-error")


def _result(state: SweepState, preset, sides, side, instrument, light_dirs, camera_dirs, photons, rel_error,
            max_seconds, per_batch, stopped, seconds, ballistic_s, first_batch) -> SweepResult:
    """The :class:`SweepResult` of ``state`` (its estimator, light sharing and ballistic rays from
    the state's settings)."""
    f_mean, f_err = state.mean["f_scattered"], state.stderr("f_scattered")
    t_ballistic = state.t_ballistic
    peak = instrument.ballistic_peak(t_ballistic, light_dirs, camera_dirs)
    columns, saturation = _table(preset, sides, f_mean, f_err, peak, instrument)
    colour = {}
    if "f_channels" in state.mean:  # a colour sweep: the standard columns hold the channel mean (sim.sweepfile)
        f_k, e_k = state.mean["f_channels"], state.stderr("f_channels")
        for k, channel in enumerate(CHANNELS):
            block, _ = _table(preset, sides, f_k[..., k], e_k[..., k], peak, instrument)
            columns.update({channel_column(name, channel): block[name] for name in CHANNEL_VALUES})
        per_channel = {"R": state.mean["R_channels"], "T": state.mean["T_channels"] + t_ballistic[:, None],
                       "A": state.mean["A_channels"]}  # (L, K) each; T total (T_b is every channel's)
        records = [{"light_elevation_deg": float(el), "light_azimuth_deg": float(az),
                    **{name: [float(v) for v in values[i]] for name, values in per_channel.items()}}
                   for i, (el, az) in enumerate(preset.light_angles)]
        colour = {SIDECAR_COLOUR: {"channels": list(CHANNELS), "hemispherical": records}}
    session = state.batch_seconds[first_batch:]
    first = session[0] if session else 0.0
    typical = float(np.median(session[1:])) if len(session) > 1 else (state.typical_batch_seconds() or first)
    jit = max(first - typical, 0.0)
    timings = {"ballistic": ballistic_s, "first_batch": first, "batch_median": typical, "jit": jit,
               "tracing": float(np.sum(session)) - jit, "total": seconds}
    converged = stopped in ("target", "budget")
    meta = {"preset": preset.to_dict(), "side": side, "seed": int(state.settings["seed"]),
            "estimator": state.settings["estimator"], "lights": state.settings["lights"],
            "ballistic_rays": state.settings["ballistic_rays"],
            "budget": {"photons": photons, "rel_error": rel_error, "batch_photons": per_batch,
                       "max_seconds": max_seconds, "min_batches": MIN_BATCHES, "split_batches": SPLIT_BATCHES,
                       "signal_fraction": SIGNAL_FRACTION},
            "complete": converged, "stopped": stopped,
            "stderr": {"method": "per-photon spread within each batch, pooled over batches",
                       "batch_spread_ratio": state.batch_spread_ratio()},
            "instrument": instrument.to_dict(), "exposure_saturation": saturation, "segments": state.segments,
            **colour}
    if first_batch > 0:
        meta["resumed"] = {"from_batches": first_batch, "seconds_before": state.seconds - seconds,
                           "seconds_all_runs": state.seconds}
    return SweepResult(columns=columns, preset=preset, sides=sides, light_angles=preset.light_angles,
                       t_ballistic=t_ballistic, R=state.mean["R"], T=state.mean["T"] + t_ballistic,
                       A=state.mean["A"], T_scattered=state.mean["T"], R_stderr=state.stderr("R"),
                       T_stderr=state.stderr("T"), A_stderr=state.stderr("A"),
                       t_ballistic_sampled=state.mean["t_ballistic_sampled"], photons=per_batch * state.batches,
                       batches=state.batches, seconds=seconds, median_rel_error=state.rel_error(),
                       converged=converged, timings=timings, meta=meta, stopped=stopped, state=state,
                       truncated=state.mean.get("truncated"))


def _check_tally(tally, shape: tuple) -> None:
    """A tracer bug must not pass silently into a sweep file."""
    missing = [e for e in STDERR_FIELDS.values() if not hasattr(tally, e)]
    if missing:
        raise RuntimeError(f"the tracer's tally lacks the per-photon standard errors {', '.join(missing)}")
    f, e = np.asarray(tally.f_scattered, dtype=float), np.asarray(tally.f_stderr, dtype=float)
    if f.shape != shape or e.shape != shape:
        raise RuntimeError(f"tracer returned f_scattered of shape {f.shape} (f_stderr {e.shape}), expected {shape}")
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise RuntimeError("tracer returned a negative or non-finite scattered value")
    if not np.all(np.isfinite(e)) or np.any(e < 0):
        raise RuntimeError("tracer returned a negative or non-finite standard error")
    channels = getattr(tally, "f_channels", None)
    if channels is not None:
        c, ce = np.asarray(channels, dtype=float), np.asarray(tally.f_channels_stderr, dtype=float)
        if c.shape[:2] != shape or ce.shape != c.shape:
            raise RuntimeError(f"tracer returned f_channels of shape {c.shape} (stderr {ce.shape}), expected {shape} + (K,)")
        if not (np.all(np.isfinite(c)) and np.all(c >= 0) and np.all(np.isfinite(ce)) and np.all(ce >= 0)):
            raise RuntimeError("tracer returned a negative or non-finite channel value or error")


def _table(preset: Preset, sides: tuple, scattered: np.ndarray, stderr: np.ndarray, peak: np.ndarray,
           instrument: Instrument) -> tuple[dict, float | None]:
    """The per-row columns (side blocks in order, each (L, C) block raveled row-major: the formats doc's row order)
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
