"""One side of a sweep file (docs/formats.md CSV layout, simulated or measured) as the fitters see it.

The file itself is read by :func:`sim.sweepfile.read_sweep`, the one reader of the format
(columns, flags, sidecar); this module turns one side of it into a :class:`SweepData`:
directions as unit vectors in the sample frame, azimuths in [0, 360), a standard error only
where the file gives one, and the sidecar's ballistic transmittance and instrument
(:class:`sim.sweepfile.BallisticTable`) as ``SweepData.ballistic``.
"""

from __future__ import annotations

import numpy as np

from fit.sweep_data import SweepData
from sim.sweepfile import SIDES, SweepFile, channel_column, read_sweep
from weave.errors import InputError
from weave.frame import direction


def sweep_data(sweep: SweepFile, side: str = "T", channel: str | None = None) -> SweepData:
    """Side ``side`` of a sweep table as :class:`SweepData`.

    Parameters
    ----------
    sweep : sim.sweepfile.SweepFile
        From :func:`sim.sweepfile.read_sweep` or :meth:`sim.sweep.SweepResult.as_sweep_file`.
    side : {"T", "R"}
    channel : str, optional
        One colour channel of a colour sweep (``"r"``, ``"g"``, ``"b"``: its ``bsstdf_c`` and
        ``stderr_c`` columns, :mod:`sim.sweepfile`); None: the standard columns (for a colour
        sweep, the channel mean).

    Returns
    -------
    SweepData
        Directions from :func:`weave.frame.direction`, the camera on the back side for T;
        ``stderr`` None when the file gives no positive standard error (a measured file),
        else with empty cells as 0; ``clipped`` all False and ``below_floor`` None where the
        file has no such column; ``meta`` the sidecar.

    Raises
    ------
    InputError
        An unknown side, or no rows of ``side``; a channel the sweep does not carry.
    """
    if channel is not None and channel not in sweep.channels:
        raise InputError(f"the sweep has no colour channel {channel!r} (it has {', '.join(sweep.channels) or 'none'})",
                         file=sweep.source or None, section=channel_column("bsstdf", channel))
    if side not in SIDES:
        raise InputError(f"side must be T or R, got {side!r}", section="--side")
    where = sweep.source or None
    keep = sweep.columns["side"] == side
    if not keep.any():
        raise InputError(f"no rows with side {side}", file=where)
    cols = {name: np.asarray(values)[keep] for name, values in sweep.columns.items()}
    value_column, stderr_column = ("bsstdf", "stderr") if channel is None else (
        channel_column("bsstdf", channel), channel_column("stderr", channel))
    stderr = cols[stderr_column]
    stderr = np.nan_to_num(stderr) if np.any(np.nan_to_num(stderr) > 0) else None
    return SweepData(
        incident=direction(cols["light_elevation_deg"], cols["light_azimuth_deg"]),
        outgoing=direction(cols["camera_elevation_deg"], cols["camera_azimuth_deg"], back=(side == "T")),
        value=cols[value_column],
        stderr=stderr,
        clipped=cols["clipped"] if "clipped" in cols else np.zeros(int(keep.sum()), dtype=bool),
        below_floor=cols.get("below_floor"),
        side=side,
        light_elevation_deg=cols["light_elevation_deg"],
        light_azimuth_deg=cols["light_azimuth_deg"] % 360.0,
        camera_elevation_deg=cols["camera_elevation_deg"],
        camera_azimuth_deg=cols["camera_azimuth_deg"] % 360.0,
        ballistic=sweep.ballistic,
        source=sweep.source,
        meta=sweep.sidecar,
    )


def read_sweep_data(path, side: str = "T") -> SweepData:
    """Read side ``side`` of a sweep CSV and its sidecar (:func:`sim.sweepfile.read_sweep`, :func:`sweep_data`)."""
    if side not in SIDES:
        raise InputError(f"side must be T or R, got {side!r}", section="--side")
    return sweep_data(read_sweep(path), side)
