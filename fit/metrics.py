"""Residual figures of a prediction against a sweep, as PARAMS.json's ``metrics`` reports them."""

from __future__ import annotations

import numpy as np

from fit.objective import ObjectiveOptions, censored_points, log10_residual, log10_rms, usable_points
from fit.sweep_data import SweepData


def metrics(prediction, data: SweepData, options: ObjectiveOptions) -> dict:
    """Residual figures over the points above the noise floor (censored points left out).

    Parameters
    ----------
    prediction : (n,) float, sr⁻¹
        A model's prediction for every point of ``data``.
    data : SweepData
    options : ObjectiveOptions
        Its noise floor decides which points count.

    Returns
    -------
    dict
        ``log10_rms``, ``rel_rms`` (RMS of (prediction − value) / value), ``max_abs_log10``,
        the point counts (used, below the floor, clipped, at the exposure floor) and
        ``log10_rms_by_light_elevation`` (elevation in degrees, as text -> log₁₀ RMS).
    """
    usable = usable_points(data, options)
    use = usable & ~censored_points(data)
    v, m = data.value[use], np.asarray(prediction)[use]
    d = log10_residual(m, v)
    by_elev = {}
    for e in np.unique(data.light_elevation_deg[use]):
        sel = data.light_elevation_deg[use] == e
        by_elev[f"{e:g}"] = log10_rms(m[sel], v[sel])
    return {
        "log10_rms": log10_rms(m, v),
        "rel_rms": float(np.sqrt(np.mean(((m - v) / v) ** 2))),
        "max_abs_log10": float(np.max(np.abs(d))),
        "points": int(use.sum()),
        "points_below_floor": int((~usable).sum()),
        "points_clipped": int(data.clipped.sum()),
        "points_at_exposure_floor": int(data.below_floor.sum()) if data.below_floor is not None else 0,
        "log10_rms_by_light_elevation": by_elev,
    }
