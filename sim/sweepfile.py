"""Sweep files, one module for the stage that writes them (``sim``) and those that read them (``fit``).

``SWEEP.csv``
    Header line, then one row per configuration: :data:`COLUMNS` in that order (docs/formats.md),
    then extras (``clipped``, ``below_floor`` as 0/1). Floats are written in Python's
    shortest round-trip form, so reading gives back the same numbers. Reading accepts
    measured files in the same layout: ``bsstdf_scattered`` and ``stderr`` may be empty
    (read as NaN), the flag columns may say 0/1, true/false or yes/no (empty reads as 0).
    *Colour* (a sweep traced in an RGB variant, :mod:`sim.colour`): after the standard columns, per
    channel ``c`` of :data:`CHANNELS` (``r``, ``g``, ``b``) the extra columns
    ``bsstdf_c, bsstdf_scattered_c, stderr_c`` (:func:`channel_column`; all nine or none),
    while ``bsstdf``, ``bsstdf_scattered`` and ``stderr`` hold the channel mean and its error,
    so a reader that knows nothing of colour reads the sweep as the monochrome one it
    averages. The ballistic peak is in every channel alike (unscattered light keeps its colour).
``SWEEP.json`` (same stem, the *sidecar*)
    Metadata, its keys named by the ``SIDECAR_*`` constants below: ``fabric`` (file, title,
    ends, picks, ``cover`` and ``optical_depth``: what the ``paper`` model's ρ and τ are
    fixed from), ``parameters``, ``seed``, ``photons``, ``batches``, ``instrument``
    (``aperture_deg``, ``source_radius_deg``), ``preset``, ``variant``, ``version``,
    ``timings``; ``ballistic``: per light direction (file order) a record
    ``{light_elevation_deg, light_azimuth_deg, T_b, T_b_sampled}`` with the exact ballistic
    transmittance (and the tracer's sampled estimate of it, a cross-check);
    ``hemispherical``: the same records with ``R``, ``T`` (total: ``T_scattered`` + ``T_b``),
    ``T_scattered``, ``A`` and their standard errors ``R_stderr``, ``T_stderr``, ``A_stderr``,
    and ``truncated`` (weight of walks cut at the tracer's collision bound, booked in ``A``);
    ``truncated``: the largest of those (:mod:`sim.truncation`: above 1e-4 the run warned);
    ``complete`` (false: stopped by the time limit or Ctrl-C before its budget, the error reached
    is ``median_rel_error``), ``stopped`` (``target``, ``budget``, ``time limit``, ``interrupted``),
    ``stderr`` (how the standard errors were made, and ``batch_spread_ratio``: the batch means'
    own variance over the per-photon one, root of the mean over the signal points, ≈ 1),
    ``resumed`` (``from_batches``, seconds before and in all) for a continued run;
    ``colour`` for a colour sweep: ``channels`` (``["r", "g", "b"]``), ``method`` (how the
    colours became albedos), ``albedo`` (``{system: {thread: [r, g, b]}}`` of the tile) and
    ``hemispherical`` (per light direction ``R``, ``T`` (total) and ``A`` as ``[r, g, b]`` lists).
    A measured sweep may come without a sidecar, or with one that gives only ``ballistic``
    (``T_b`` per light direction) and ``instrument``.
``SWEEP.resume.npz`` (same stem; only beside an incomplete sweep, ``complete: false``)
    What a run needs to continue it (:class:`sim.sweep.SweepState`: running means, pooled
    per-photon variances, batch count, T_b, settings, the fabric's fingerprint), written with
    the other files; ``files.state`` in the sidecar names it. When a later write of the same
    sweep is complete, a state left from before is removed.
``SWEEP.exr`` (same stem)
    One row per (side, light configuration) in file order, one column per camera
    configuration, so pixel (row, col) is CSV data row ``row * C + col``; float32
    channels ``total`` (= ``bsstdf``), ``scattered`` and ``stderr`` (and ``clipped``
    as 0/1 when present; of a colour sweep the channel mean only). String attributes
    ``weave_sim_rows`` / ``weave_sim_columns``
    hold the rows' (side, light elevation, light azimuth) and the columns' (camera
    elevation, camera azimuth) as JSON.

:func:`write_sweep` writes all of them whole or not at all; :func:`read_sweep` reads a CSV
and its sidecar into a :class:`SweepFile`. The module needs numpy and OpenEXR only (no
Mitsuba), so ``fit`` reads sweeps with it.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np

from sim.colour import CHANNELS  # colour channels of a colour sweep, in order (re-exported for readers)
from sim.instrument import Instrument
from weave.atomic import atomic_path
from weave.errors import InputError

COLUMNS = ("light_elevation_deg", "light_azimuth_deg", "camera_elevation_deg", "camera_azimuth_deg",
           "side", "bsstdf", "bsstdf_scattered", "stderr")
"""The columns every sweep file starts with, in this order (docs/formats.md)."""
OPTIONAL_COLUMNS = ("bsstdf_scattered", "stderr")
"""Columns a measured file may leave empty (read as NaN)."""
FLAG_COLUMNS = ("clipped", "below_floor")
"""Extra 0/1 columns: ``clipped`` (saturated: the true value is at least ``bsstdf``) and
``below_floor`` (at the exposure's floor: the true value is at most ``bsstdf``)."""
FLAG_WORDS = {"0": False, "1": True, "false": False, "true": True, "no": False, "yes": True, "": False}
"""What a flag cell may say (compared in lower case)."""
SIDES = ("T", "R")
ANGLE_RANGES = {"light_elevation_deg": (0.0, 90.0), "camera_elevation_deg": (0.0, 90.0),
                "light_azimuth_deg": (-360.0, 360.0), "camera_azimuth_deg": (-360.0, 360.0)}
"""Inclusive ranges of the angle columns, degrees."""
CHANNEL_VALUES = ("bsstdf", "bsstdf_scattered", "stderr")
"""The columns a colour sweep has once per channel (:func:`channel_column`)."""
EXR_CHANNELS = {"total": "bsstdf", "scattered": "bsstdf_scattered", "stderr": "stderr", "clipped": "clipped"}

# Sidecar keys that readers rely on, named once.
SIDECAR_FABRIC = "fabric"
FABRIC_COVER = "cover"
"""Cover factor of the draft (fraction of the sample plane covered by yarn), in ``fabric``."""
FABRIC_OPTICAL_DEPTH = "optical_depth"
"""Mean optical depth across one yarn (σ_t × mean thickness, warp and weft averaged), in ``fabric``."""
SIDECAR_BALLISTIC = "ballistic"
SIDECAR_HEMISPHERICAL = "hemispherical"
SIDECAR_INSTRUMENT = "instrument"
SIDECAR_TIMINGS = "timings"
SIDECAR_TRUNCATED = "truncated"
SIDECAR_COLOUR = "colour"
LIGHT_ELEVATION = "light_elevation_deg"
LIGHT_AZIMUTH = "light_azimuth_deg"
T_B = "T_b"
T_B_SAMPLED = "T_b_sampled"


def channel_column(name: str, channel: str) -> str:
    """The column of ``name`` (one of :data:`CHANNEL_VALUES`) for one colour channel: ``bsstdf_r``, ..."""
    return f"{name}_{channel}"


def sweep_channels(columns: dict, where: str = "") -> tuple:
    """The colour channels a sweep table carries: :data:`CHANNELS`, or ``()`` for a monochrome one.

    Raises
    ------
    InputError
        Some channel columns present and others missing (one line naming the first missing one).
    """
    wanted = [channel_column(n, c) for c in CHANNELS for n in CHANNEL_VALUES]
    present = [c for c in wanted if c in columns]
    if not present:
        return ()
    missing = [c for c in wanted if c not in columns]
    if missing:
        raise InputError(f"a colour sweep needs all of {', '.join(wanted)}: {missing[0]} is missing",
                         file=where or None, section=missing[0])
    return CHANNELS


def sidecar_path(csv_path) -> Path:
    """The sidecar JSON beside a sweep CSV (same stem)."""
    return Path(csv_path).with_suffix(".json")


def state_path(csv_path) -> Path:
    """The resume state beside a sweep CSV (same stem, ``.resume.npz``)."""
    return Path(csv_path).with_suffix(".resume.npz")


def exr_path(csv_path) -> Path:
    """The OpenEXR image beside a sweep CSV (same stem)."""
    return Path(csv_path).with_suffix(".exr")


def version() -> str:
    """The installed weave-sim version."""
    try:
        return importlib_metadata.version("weave-sim")
    except importlib_metadata.PackageNotFoundError:
        return "unknown"


@dataclass(frozen=True)
class BallisticTable:
    """The ballistic transmittance T_b per light direction and the instrument that smears its delta.

    Attributes
    ----------
    light_elevation_deg, light_azimuth_deg : (L,) float, degrees
        The light directions (azimuth in [0, 360)).
    t_ballistic : (L,) float
        T_b per light direction: the fraction of the incident power crossing unscattered.
    instrument : Instrument
        Aperture and source size of the instrument that recorded the sweep.
    """

    light_elevation_deg: np.ndarray
    light_azimuth_deg: np.ndarray
    t_ballistic: np.ndarray
    instrument: Instrument = field(default_factory=Instrument)

    @classmethod
    def from_sidecar(cls, sidecar: dict, where: str = "") -> "BallisticTable | None":
        """The table of a sidecar's ``ballistic`` records and ``instrument``; None when it has none.

        Raises
        ------
        InputError
            Records that are not ``{light_elevation_deg, light_azimuth_deg, T_b}`` objects with
            numbers, or an instrument out of range.
        """
        records = sidecar.get(SIDECAR_BALLISTIC)
        if not records:
            return None
        try:
            columns = [np.array([float(r[key]) for r in records]) for key in (LIGHT_ELEVATION, LIGHT_AZIMUTH, T_B)]
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"ballistic must be a list of {{{LIGHT_ELEVATION}, {LIGHT_AZIMUTH}, {T_B}}} "
                             f"records ({type(exc).__name__}: {exc})", file=where, section=SIDECAR_BALLISTIC) from None
        if not np.all(np.isfinite(columns[2]) & (columns[2] >= 0) & (columns[2] <= 1)):
            raise InputError(f"{T_B} must lie in [0, 1]", file=where, section=SIDECAR_BALLISTIC)
        entry = sidecar.get(SIDECAR_INSTRUMENT) or {}
        default = Instrument()
        try:
            instrument = Instrument(aperture_deg=float(entry.get("aperture_deg", default.aperture_deg)),
                                    source_radius_deg=float(entry.get("source_radius_deg",
                                                                      default.source_radius_deg)))
        except (TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"instrument must give aperture_deg and source_radius_deg as numbers ({exc})",
                             file=where, section=SIDECAR_INSTRUMENT) from None
        return cls(columns[0], columns[1] % 360.0, columns[2], instrument)

    def at(self, light_elevation_deg, light_azimuth_deg, tol_deg: float = 1e-2) -> np.ndarray:
        """T_b (n,) of each point's light direction: the tabulated one within ``tol_deg``, else 0."""
        el = np.asarray(light_elevation_deg, dtype=float)
        az = np.asarray(light_azimuth_deg, dtype=float) % 360.0
        d_el = np.abs(el[:, None] - self.light_elevation_deg[None, :])
        d_az = np.abs((az[:, None] - self.light_azimuth_deg[None, :] + 180.0) % 360.0 - 180.0)
        dist = d_el + d_az
        k = np.argmin(dist, axis=1)
        return np.where(dist[np.arange(len(k)), k] < tol_deg, self.t_ballistic[k], 0.0)

    def peak(self, light_elevation_deg, light_azimuth_deg, incident, outgoing) -> np.ndarray:
        """The instrument's view of the ballistic delta (n,), sr^-1, at each point
        (:meth:`sim.instrument.Instrument.ballistic_peak_at`)."""
        return self.instrument.ballistic_peak_at(self.at(light_elevation_deg, light_azimuth_deg), incident, outgoing)

    def to_records(self, t_ballistic_sampled=None) -> list:
        """The sidecar's ``ballistic`` records (with the tracer's sampled T_b when given)."""
        extra = {} if t_ballistic_sampled is None else {T_B_SAMPLED: t_ballistic_sampled}
        return light_records(self.light_elevation_deg, self.light_azimuth_deg, T_b=self.t_ballistic, **extra)


def light_records(light_elevation_deg, light_azimuth_deg, **values) -> list:
    """One JSON record per light direction: its angles and ``values`` (each (L,)), NaN as null."""
    return [{LIGHT_ELEVATION: float(el), LIGHT_AZIMUTH: float(az),
             **{key: _json_number(v[i]) for key, v in values.items()}}
            for i, (el, az) in enumerate(zip(light_elevation_deg, light_azimuth_deg))]


@dataclass(frozen=True)
class SweepFile:
    """A sweep table with its sidecar, as read from disk (or as a finished sweep would be written).

    Attributes
    ----------
    columns : dict of str -> (n,) array
        :data:`COLUMNS` and any extras: angles and values as float (degrees, sr^-1; NaN where a
        measured file left ``bsstdf_scattered`` or ``stderr`` empty), ``side`` as ``"T"``/``"R"``,
        the flag columns as bool, other extras as float (or str where not numeric).
    sidecar : dict
        The sidecar JSON; empty when the sweep has none (a measured file).
    source : str
        The CSV it came from ("" for a sweep not read from disk).
    """

    columns: dict
    sidecar: dict = field(default_factory=dict)
    source: str = ""

    def __len__(self) -> int:
        return len(self.columns["bsstdf"])

    @property
    def channels(self) -> tuple:
        """The colour channels (:data:`CHANNELS`) of a colour sweep, ``()`` for a monochrome one."""
        return sweep_channels(self.columns, self.source)

    @property
    def ballistic(self) -> BallisticTable | None:
        """The sidecar's ballistic transmittance and instrument, None when absent."""
        return BallisticTable.from_sidecar(self.sidecar, str(sidecar_path(self.source)) if self.source else "")


def write_sweep(result, csv_path, *, exr: bool = True, state: bool | None = None) -> dict:
    """Write a finished sweep's CSV, its sidecar JSON, (optionally) the EXR image and the resume
    state, all or nothing.

    Parameters
    ----------
    result : sim.sweep.SweepResult
    csv_path : path
        The CSV; the other files take its stem.
    exr : bool
    state : bool or None
        Write ``SWEEP.resume.npz`` (``result.state``): None (default) when the sweep is
        incomplete, True whenever it has a state, False never. When none is written, one
        left beside the CSV by an earlier write is removed.

    Returns
    -------
    dict of str -> Path : ``csv``, ``json``, ``exr`` and ``state`` (those written).

    Raises
    ------
    InputError
        A name that is not a .csv (the three files would collide).
    """
    paths = {"csv": Path(csv_path), "json": sidecar_path(csv_path)}
    if exr:
        paths["exr"] = exr_path(csv_path)
    keep_state = getattr(result, "state", None) is not None and (
        state if state is not None else not getattr(result, "complete", True))
    if keep_state:
        paths["state"] = state_path(csv_path)
    if len(set(paths.values())) != len(paths):
        raise InputError("the sweep file needs a .csv name (its sidecar and image take the same stem)",
                         file=str(csv_path))
    # Every file goes to a temporary name first; the renames happen only once all are written.
    with contextlib.ExitStack() as stack:
        tmp = {kind: stack.enter_context(atomic_path(path)) for kind, path in paths.items()}
        tmp["csv"].write_text(format_csv(result.columns), encoding="utf-8")
        tmp["json"].write_text(json.dumps(sidecar(result, paths), indent=2, allow_nan=False) + "\n",
                               encoding="utf-8")
        if exr:
            write_exr(tmp["exr"], result)
        if keep_state:
            with open(tmp["state"], "wb") as fh:
                result.state.save(fh)
    if not keep_state:  # a state left from an earlier, incomplete write of this sweep is stale now
        with contextlib.suppress(FileNotFoundError):
            state_path(csv_path).unlink()
    return paths


def format_csv(columns: dict) -> str:
    """The CSV text of a sweep table (:data:`COLUMNS` first, then extras)."""
    names = list(COLUMNS) + [c for c in columns if c not in COLUMNS]
    cells = []
    for name in names:
        col = np.asarray(columns[name])
        if col.dtype == bool:
            cells.append(col.astype(int).astype(str))
        elif col.dtype.kind in "US":
            cells.append(col.astype(str))
        else:
            cells.append(np.array([repr(float(v)) for v in col]))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(names)
    writer.writerows(zip(*cells))
    return buf.getvalue()


def sidecar(result, paths: dict) -> dict:
    """The sidecar record of a finished sweep (module docstring): its settings, ``result.meta``
    (fabric, parameters, variant, ... where the caller added them) and per-light records."""
    angles = result.light_angles
    per_light = {"light_elevation_deg": angles[:, 0], "light_azimuth_deg": angles[:, 1]}
    ballistic = BallisticTable(angles[:, 0], angles[:, 1], result.t_ballistic)
    truncated = getattr(result, "truncated", None)
    record = {
        "format": "weave-sim sweep", "version": version(),
        "files": {kind: Path(path).name for kind, path in paths.items()},
        "columns": list(COLUMNS) + [c for c in result.columns if c not in COLUMNS],
        "rows": len(result), "sides": list(result.sides),
        "photons": result.photons, "batches": result.batches,
        "median_rel_error": _json_number(result.median_rel_error), "converged": result.converged,
        SIDECAR_TRUNCATED: None if truncated is None else _json_number(np.max(truncated)),
        **result.meta,
        SIDECAR_BALLISTIC: ballistic.to_records(result.t_ballistic_sampled),
        SIDECAR_HEMISPHERICAL: light_records(**per_light, R=result.R, R_stderr=result.R_stderr, T=result.T,
                                             T_stderr=result.T_stderr, T_scattered=result.T_scattered,
                                             A=result.A, A_stderr=result.A_stderr,
                                             **({} if truncated is None else {SIDECAR_TRUNCATED: truncated})),
        SIDECAR_TIMINGS: dict(result.timings),
    }
    return record


def _json_number(x) -> float | None:
    """A float for strict JSON: None stands for NaN or infinity."""
    x = float(x)
    return x if np.isfinite(x) else None


def write_exr(path, result) -> None:
    """A finished sweep as an OpenEXR image (module docstring), written to ``path`` as it is."""
    import OpenEXR

    n_c = result.preset.n_cameras
    channels = {chan: np.ascontiguousarray(np.asarray(result.columns[col], dtype=np.float32).reshape(-1, n_c))
                for chan, col in EXR_CHANNELS.items() if col in result.columns}
    rows = [[str(s), float(el), float(az)] for s, el, az in
            zip(result.columns["side"][::n_c], result.columns["light_elevation_deg"][::n_c],
                result.columns["light_azimuth_deg"][::n_c])]
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "weave_sim_rows": json.dumps(rows),
              "weave_sim_columns": json.dumps(result.preset.camera_angles.tolist())}
    with OpenEXR.File(header, channels) as exr:
        exr.write(str(path))


def read_sweep_exr(path) -> tuple[dict, list, list]:
    """Read an image written by :func:`write_exr`.

    Returns
    -------
    channels : dict of str -> (rows, C) float32
    rows : list of [side, light_elevation_deg, light_azimuth_deg]
    columns : list of [camera_elevation_deg, camera_azimuth_deg]
    """
    import OpenEXR

    with OpenEXR.File(str(path)) as exr:  # header and pixels are only valid while the file is open
        header = exr.header()
        rows, columns = json.loads(header["weave_sim_rows"]), json.loads(header["weave_sim_columns"])
        channels = {name: np.array(ch.pixels) for name, ch in exr.channels().items()}
    return channels, rows, columns


def read_sidecar(csv_path) -> dict:
    """The sidecar JSON of a sweep CSV; ``{}`` when there is none (a measured sweep).

    Raises
    ------
    InputError
        A sidecar that is not valid JSON or does not hold an object.
    """
    path = sidecar_path(csv_path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return {}
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the sidecar: {exc}", file=str(path)) from None
    try:
        record = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg}", file=str(path), line=exc.lineno) from None
    if not isinstance(record, dict):
        raise InputError("the sidecar must hold a JSON object", file=str(path))
    return record


def read_sweep(path) -> SweepFile:
    """Read a sweep CSV (simulated or measured) and its sidecar.

    Parameters
    ----------
    path : str or Path
        The CSV (docs/formats.md layout); the sidecar is the JSON of the same stem, if any.

    Returns
    -------
    SweepFile

    Raises
    ------
    InputError
        Missing or unreadable file, a header not starting with :data:`COLUMNS`, a row of the
        wrong length, a value that is not a finite number (empty allowed only in
        :data:`OPTIONAL_COLUMNS`), an angle outside :data:`ANGLE_RANGES`, a negative ``stderr``,
        a side other than T or R, a flag other than :data:`FLAG_WORDS`, no data rows, or a
        bad sidecar; naming file, line and column.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no such sweep file", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the sweep: {exc}", file=str(path)) from None
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader, [])]
        if tuple(header[:len(COLUMNS)]) != COLUMNS:
            raise InputError(f"the header must start with {','.join(COLUMNS)}", file=str(path), line=1)
        raw = {name: [] for name in header}
        for row in reader:
            lineno = reader.line_num
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != len(header):
                raise InputError(f"{len(row)} values where the header has {len(header)}", file=str(path),
                                 line=lineno)
            for name, cell in zip(header, row):
                raw[name].append((cell.strip(), lineno))
    except csv.Error as exc:
        raise InputError(f"not a CSV file: {exc}", file=str(path), line=reader.line_num) from None
    if not raw["bsstdf"]:
        raise InputError("no data rows after the header", file=str(path))
    columns = {name: _column(name, cells, path) for name, cells in raw.items()}
    for channel in sweep_channels(columns, str(path)):  # a colour sweep's columns are values like the standard ones
        for name in CHANNEL_VALUES:
            _check_channel_column(channel_column(name, channel), name, columns, raw, path)
    return SweepFile(columns=columns, sidecar=read_sidecar(path), source=str(path))


def _check_channel_column(column: str, name: str, columns: dict, raw: dict, path: Path) -> None:
    """A colour column must read as its standard twin ``name`` would (numbers; empty only where that may be)."""
    values = columns[column]
    bad = ~np.isfinite(values) if values.dtype.kind == "f" else np.ones(len(values), dtype=bool)
    if name in OPTIONAL_COLUMNS and values.dtype.kind == "f":
        bad &= np.array([cell != "" for cell, _ in raw[column]])
    if name == "stderr" and values.dtype.kind == "f":
        bad |= values < 0
    if np.any(bad):
        cell, lineno = raw[column][int(np.argmax(bad))]
        raise InputError(f"{column} must be a finite number{' >= 0' if name == 'stderr' else ''}, not {cell!r}",
                         file=str(path), line=lineno, section=column)


def _column(name: str, cells: list, path: Path) -> np.ndarray:
    """One CSV column converted to its type, errors naming the line and the column."""
    def fail(message, lineno):
        raise InputError(message, file=str(path), line=lineno, section=name)

    if name == "side":
        for value, lineno in cells:
            if value not in SIDES:
                fail(f"side must be T or R, not {value!r}", lineno)
        return np.array([v for v, _ in cells], dtype="<U1")
    if name in FLAG_COLUMNS:
        for value, lineno in cells:
            if value.lower() not in FLAG_WORDS:
                fail(f"a flag is 0/1, true/false or yes/no, not {value!r}", lineno)
        return np.array([FLAG_WORDS[v.lower()] for v, _ in cells], dtype=bool)
    if name not in COLUMNS:  # an extra column: numbers where it holds numbers, else text
        try:
            return np.array([float(v) if v else math.nan for v, _ in cells])
        except ValueError:
            return np.array([v for v, _ in cells])
    out = np.empty(len(cells))
    lo_hi = ANGLE_RANGES.get(name)
    for i, (value, lineno) in enumerate(cells):
        if not value and name in OPTIONAL_COLUMNS:
            out[i] = math.nan
            continue
        try:
            out[i] = float(value)
        except ValueError:
            fail(f"{name} must be a number, not {value!r}", lineno)
        if not math.isfinite(out[i]):
            fail(f"{name} must be finite, not {value!r}", lineno)
        if lo_hi and not lo_hi[0] <= out[i] <= lo_hi[1]:
            fail(f"{name} must lie in [{lo_hi[0]:g}, {lo_hi[1]:g}], not {value}", lineno)
        if name == "stderr" and out[i] < 0:
            fail(f"stderr must not be negative, not {value}", lineno)
    return out
