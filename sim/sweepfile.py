"""Sweep files: the CSV of SPEC.md, its sidecar JSON and an OpenEXR image of the sweep.

``SWEEP.csv``
    Header line, then one row per configuration: :data:`sim.sweep.COLUMNS` in that
    order, then extras (``clipped``, ``below_floor`` as 0/1). Floats are written in
    Python's shortest round-trip form, so reading gives back the same numbers.
``SWEEP.json`` (same stem)
    Metadata: fabric, parameters, seed, photons, batches, instrument, preset, variant,
    version, timings; ``ballistic``: per light direction (file order) a record
    ``{light_elevation_deg, light_azimuth_deg, T_b, T_b_sampled}`` with the exact ballistic
    transmittance (and the tracer's sampled estimate of it, a cross-check);
    ``hemispherical``: the same records with ``R``, ``T`` (total: ``T_scattered`` + ``T_b``),
    ``T_scattered``, ``A`` and their standard errors ``R_stderr``, ``T_stderr``, ``A_stderr``.
``SWEEP.exr`` (same stem)
    One row per (side, light configuration) in file order, one column per camera
    configuration, so pixel (row, col) is CSV data row ``row * C + col``; float32
    channels ``total`` (= ``bsstdf``), ``scattered`` and ``stderr`` (and ``clipped``
    as 0/1 when present). String attributes ``weave_sim_rows`` / ``weave_sim_columns``
    hold the rows' (side, light elevation, light azimuth) and the columns' (camera
    elevation, camera azimuth) as JSON.

:func:`write_sweep` writes all of them whole or not at all.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np

from sim.sweep import COLUMNS, SweepResult
from weave.atomic import atomic_path
from weave.errors import InputError

FLAG_COLUMNS = ("clipped", "below_floor")
EXR_CHANNELS = {"total": "bsstdf", "scattered": "bsstdf_scattered", "stderr": "stderr", "clipped": "clipped"}


def sidecar_path(csv_path) -> Path:
    """The sidecar JSON beside a sweep CSV (same stem)."""
    return Path(csv_path).with_suffix(".json")


def exr_path(csv_path) -> Path:
    """The OpenEXR image beside a sweep CSV (same stem)."""
    return Path(csv_path).with_suffix(".exr")


def version() -> str:
    """The installed weave-sim version."""
    try:
        return importlib_metadata.version("weave-sim")
    except importlib_metadata.PackageNotFoundError:
        return "unknown"


def write_sweep(result: SweepResult, csv_path, *, metadata: dict | None = None, exr: bool = True) -> dict:
    """Write the CSV, its sidecar JSON and (optionally) the EXR image, all or nothing.

    Parameters
    ----------
    result : SweepResult
    csv_path : path
        The CSV; the other files take its stem.
    metadata : dict, optional
        Merged into the sidecar (``fabric``, ``parameters``, ``variant``, more ``timings``).
    exr : bool

    Returns
    -------
    dict of str -> Path : ``csv``, ``json`` and ``exr`` (when written).
    """
    paths = {"csv": Path(csv_path), "json": sidecar_path(csv_path)}
    if exr:
        paths["exr"] = exr_path(csv_path)
    if len(set(paths.values())) != len(paths):
        raise InputError("the sweep file needs a .csv name (its sidecar and image take the same stem)",
                         file=str(csv_path))
    # Every file goes to a temporary name first; the renames happen only once all are written.
    with contextlib.ExitStack() as stack:
        tmp = {kind: stack.enter_context(atomic_path(path)) for kind, path in paths.items()}
        tmp["csv"].write_text(format_csv(result.columns), encoding="utf-8")
        tmp["json"].write_text(json.dumps(sidecar(result, paths, metadata), indent=2, allow_nan=False) + "\n",
                               encoding="utf-8")
        if exr:
            write_exr(tmp["exr"], result)
    return paths


def format_csv(columns: dict) -> str:
    """The CSV text of a sweep table (:data:`sim.sweep.COLUMNS` first, then extras)."""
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


def sidecar(result: SweepResult, paths: dict, metadata: dict | None = None) -> dict:
    """The sidecar record of a sweep (see the module docstring)."""
    def per_light(**values) -> list:
        return [{"light_elevation_deg": float(el), "light_azimuth_deg": float(az),
                 **{key: _json_number(v[i]) for key, v in values.items()}}
                for i, (el, az) in enumerate(result.light_angles)]

    record = {
        "format": "weave-sim sweep", "version": version(),
        "files": {kind: path.name for kind, path in paths.items()},
        "columns": list(COLUMNS) + [c for c in result.columns if c not in COLUMNS],
        "rows": len(result), "sides": list(result.sides),
        "photons": result.photons, "batches": result.batches,
        "median_rel_error": _json_number(result.median_rel_error), "converged": result.converged,
        **result.meta,
        "ballistic": per_light(T_b=result.t_ballistic, T_b_sampled=result.t_ballistic_sampled),
        "hemispherical": per_light(R=result.R, R_stderr=result.R_stderr, T=result.T, T_stderr=result.T_stderr,
                                   T_scattered=result.T_scattered, A=result.A, A_stderr=result.A_stderr),
        "timings": dict(result.timings),
    }
    for key, value in (metadata or {}).items():
        if key == "timings":
            record["timings"].update(value)
        else:
            record[key] = value
    return record


def _json_number(x) -> float | None:
    """A float for strict JSON: None stands for NaN or infinity."""
    x = float(x)
    return x if np.isfinite(x) else None


def write_exr(path, result: SweepResult) -> None:
    """The sweep as an OpenEXR image (module docstring), written to ``path`` as it is."""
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
    """The sidecar JSON of a sweep CSV."""
    path = sidecar_path(csv_path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise InputError("no sidecar JSON beside the sweep", file=str(path)) from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg}", file=str(path), line=exc.lineno) from exc


def read_sweep_csv(path) -> dict:
    """Read a sweep CSV (simulated or measured) into columns.

    Returns
    -------
    dict of str -> (n,) array
        Angles and values as float (an empty cell, as measured files may have in
        ``bsstdf_scattered`` and ``stderr``, reads as NaN), ``side`` as str, the flag
        columns as bool, other extras as float.

    Raises
    ------
    InputError
        Missing file, header not starting with :data:`sim.sweep.COLUMNS`, a row of the wrong
        length, a value that is not a number, a side other than T or R; naming file and line.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise InputError("no such sweep file", file=str(path)) from exc
    reader = csv.reader(io.StringIO(text))
    header = [h.strip() for h in next(reader, [])]
    if tuple(header[:len(COLUMNS)]) != COLUMNS:
        raise InputError(f"the header must start with {','.join(COLUMNS)}", file=str(path), line=1)
    raw = {name: [] for name in header}
    for lineno, row in enumerate(reader, start=2):
        if not row:
            continue
        if len(row) != len(header):
            raise InputError(f"{len(row)} values where the header has {len(header)}", file=str(path), line=lineno)
        for name, cell in zip(header, row):
            raw[name].append((cell.strip(), lineno))
    return {name: _column(name, cells, path) for name, cells in raw.items()}


def _column(name: str, cells: list, path: Path) -> np.ndarray:
    """One CSV column converted to its type, errors naming the line."""
    if name == "side":
        for value, lineno in cells:
            if value not in ("T", "R"):
                raise InputError(f"side must be T or R, not {value!r}", file=str(path), line=lineno, section=name)
        return np.array([v for v, _ in cells], dtype="<U1")
    if name in FLAG_COLUMNS:
        truth = {"0": False, "1": True, "false": False, "true": True}
        for value, lineno in cells:
            if value.lower() not in truth:
                raise InputError(f"a flag is 0 or 1, not {value!r}", file=str(path), line=lineno, section=name)
        return np.array([truth[v.lower()] for v, _ in cells], dtype=bool)
    out = np.empty(len(cells))
    for i, (value, lineno) in enumerate(cells):
        try:
            out[i] = float(value) if value else np.nan
        except ValueError as exc:
            raise InputError(f"not a number: {value!r}", file=str(path), line=lineno, section=name) from exc
    return out
