"""Read a sweep in SPEC.md's CSV layout (simulated or measured) into :class:`SweepData`.

Columns, in this order, after a header line::

    light_elevation_deg, light_azimuth_deg, camera_elevation_deg, camera_azimuth_deg,
    side, bsstdf, bsstdf_scattered, stderr [, clipped] [, anything else]

``bsstdf_scattered`` and ``stderr`` may be empty (measured data); optional ``clipped`` and
``below_floor`` columns (0/1, true/false) mark points read at the exposure's saturation
(true value at least ``bsstdf``) or floor (true value at most ``bsstdf``).
A sidecar JSON of the same stem (``SWEEP.json`` beside ``SWEEP.csv``) is read into
``SweepData.meta`` when present; its ballistic transmittance per light direction
(``ballistic``: a list of ``{light_elevation_deg, light_azimuth_deg, T_b}`` records or a
mapping ``"φ,θ" -> T_b``) and instrument (``instrument``: ``aperture_deg``,
``source_radius_deg`` or ``source_deg``) become ``SweepData.ballistic``.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from fit.ballistic import DEFAULT_APERTURE_DEG, DEFAULT_SOURCE_DEG
from fit.sweep_data import SweepData
from weave.errors import InputError
from weave.frame import direction

COLUMNS = ("light_elevation_deg", "light_azimuth_deg", "camera_elevation_deg", "camera_azimuth_deg",
           "side", "bsstdf", "bsstdf_scattered", "stderr")
_ANGLE_RANGES = {"light_elevation_deg": (0.0, 90.0), "camera_elevation_deg": (0.0, 90.0),
                 "light_azimuth_deg": (-360.0, 360.0), "camera_azimuth_deg": (-360.0, 360.0)}
FLAG_COLUMNS = ("clipped", "below_floor")
_TRUE, _FALSE = {"1", "true", "yes", "t", "y"}, {"0", "false", "no", "f", "n", ""}


def _number(text: str, path, line: int, column: str, *, optional: bool = False) -> float:
    text = text.strip()
    if optional and text == "":
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{column} must be a number, got {text!r}", file=str(path), line=line,
                         section=column) from None
    if not math.isfinite(value):
        raise InputError(f"{column} must be finite, got {text!r}", file=str(path), line=line, section=column)
    return value


def _flag(text: str, path, line: int, column: str) -> bool:
    t = text.strip().lower()
    if t in _TRUE:
        return True
    if t in _FALSE:
        return False
    raise InputError(f"{column} must be 0/1 or true/false, got {text!r}", file=str(path), line=line,
                     section=column)


def _read_sidecar(csv_path: Path) -> dict:
    path = csv_path.with_suffix(".json")
    if not path.is_file():
        return {}
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"sidecar JSON unreadable: {exc}", file=str(path)) from None
    if not isinstance(meta, dict):
        raise InputError("sidecar JSON must hold an object", file=str(path))
    meta["sidecar"] = str(path)
    return meta


def ballistic_from_meta(meta: dict, where: str) -> dict | None:
    """``SweepData.ballistic`` from a sidecar's ``ballistic`` and ``instrument`` entries, or None."""
    entry = meta.get("ballistic")
    if not entry:
        return None
    try:
        if isinstance(entry, dict):
            keys = [tuple(float(v) for v in k.split(",")) for k in entry]
            elev, az = (np.array(v, dtype=float) for v in zip(*keys))
            t_b = np.array([float(v) for v in entry.values()])
        else:
            elev = np.array([float(r["light_elevation_deg"]) for r in entry])
            az = np.array([float(r["light_azimuth_deg"]) for r in entry])
            t_b = np.array([float(r["T_b"]) for r in entry])
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise InputError(f"ballistic entries must be {{light_elevation_deg, light_azimuth_deg, T_b}} "
                         f"records or '\u03c6,\u03b8' -> T_b ({exc})", file=where, section="ballistic") from None
    instrument = meta.get("instrument") or {}
    return {"light_elevation_deg": elev, "light_azimuth_deg": az % 360.0, "T_b": t_b,
            "aperture_deg": float(instrument.get("aperture_deg", DEFAULT_APERTURE_DEG)),
            "source_deg": float(instrument.get("source_radius_deg", instrument.get("source_deg", DEFAULT_SOURCE_DEG)))}


def read_sweep(path, side: str = "T") -> SweepData:
    """Read one side of a SPEC.md sweep CSV.

    Parameters
    ----------
    path : str or Path
    side : {"T", "R"}

    Returns
    -------
    SweepData
        Directions from :func:`weave.frame.direction`; the camera on the back side for T.

    Raises
    ------
    InputError
        Missing file, wrong header, a non-numeric or non-finite value (with line and
        column), an angle out of range, an unknown side, or no rows of ``side``.
    """
    path = Path(path)
    if side not in ("T", "R"):
        raise InputError(f"side must be T or R, got {side!r}", section="--side")
    try:
        handle = path.open(newline="", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read sweep: {exc.strerror}", file=str(path)) from None
    with handle:
        reader = csv.reader(handle)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise InputError("empty file (expected a header line)", file=str(path), line=1) from None
        except (csv.Error, UnicodeDecodeError) as exc:
            raise InputError(f"not a CSV file: {exc}", file=str(path), line=1) from None
        if tuple(header[:len(COLUMNS)]) != COLUMNS:
            raise InputError(f"header must start with {','.join(COLUMNS)}; got {','.join(header)}",
                             file=str(path), line=1)
        flag_at = {name: header.index(name) for name in FLAG_COLUMNS if name in header}
        cols = {name: [] for name in COLUMNS if name != "side"}
        flags = {name: [] for name in flag_at}
        try:
            for row in reader:
                line = reader.line_num
                if not row or all(not c.strip() for c in row):
                    continue
                if len(row) < len(COLUMNS):
                    raise InputError(f"expected at least {len(COLUMNS)} columns, got {len(row)}",
                                     file=str(path), line=line)
                row_side = row[4].strip()
                if row_side not in ("T", "R"):
                    raise InputError(f"side must be T or R, got {row_side!r}", file=str(path), line=line,
                                     section="side")
                if row_side != side:
                    continue
                for k, name in enumerate(COLUMNS):
                    if name == "side":
                        continue
                    value = _number(row[k], path, line, name, optional=name in ("bsstdf_scattered", "stderr"))
                    lo_hi = _ANGLE_RANGES.get(name)
                    if lo_hi and not lo_hi[0] <= value <= lo_hi[1]:
                        raise InputError(f"{name} must lie in [{lo_hi[0]:g}, {lo_hi[1]:g}], got {value:g}",
                                         file=str(path), line=line, section=name)
                    cols[name].append(value)
                for name, k in flag_at.items():
                    flags[name].append(_flag(row[k], path, line, name) if k < len(row) else False)
        except (csv.Error, UnicodeDecodeError) as exc:
            raise InputError(f"not a CSV file: {exc}", file=str(path), line=reader.line_num) from None
    if not cols["bsstdf"]:
        raise InputError(f"no rows with side {side}", file=str(path))
    arr = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    stderr = arr["stderr"]
    if np.any(stderr < 0):
        raise InputError("stderr must not be negative", file=str(path), section="stderr")
    stderr = None if not np.any(np.nan_to_num(stderr) > 0) else np.nan_to_num(stderr)
    meta = _read_sidecar(path)
    return SweepData(
        incident=direction(arr["light_elevation_deg"], arr["light_azimuth_deg"]),
        outgoing=direction(arr["camera_elevation_deg"], arr["camera_azimuth_deg"], back=(side == "T")),
        value=arr["bsstdf"],
        stderr=stderr,
        clipped=np.asarray(flags.get("clipped", np.zeros(len(arr["bsstdf"]))), dtype=bool),
        below_floor=np.asarray(flags["below_floor"], dtype=bool) if "below_floor" in flags else None,
        side=side,
        light_elevation_deg=arr["light_elevation_deg"],
        light_azimuth_deg=arr["light_azimuth_deg"] % 360.0,
        camera_elevation_deg=arr["camera_elevation_deg"],
        camera_azimuth_deg=arr["camera_azimuth_deg"] % 360.0,
        ballistic=ballistic_from_meta(meta, meta.get("sidecar", str(path))),
        source=str(path),
        meta=meta,
    )
