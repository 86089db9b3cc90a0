"""Input checks: reject a sweep that cannot determine a model before any optimiser runs."""

from __future__ import annotations

import numpy as np

from fit.models import Model
from fit.objective import ObjectiveOptions, censored_points, usable_points
from fit.sweep_data import SweepData
from weave.errors import InputError


def check_sweep(data: SweepData, model: Model, options: ObjectiveOptions) -> None:
    """Reject sweeps that cannot determine ``model``.

    Raises
    ------
    InputError
        (exit 2) for data of the other side, non-finite or all-zero values, too few points
        above the noise floor (at least 10, and 3 per parameter), only censored points, a
        constant sweep, or a single light direction.
    """
    where = data.source or None
    if data.side != model.side:
        hint = "reflect-lobe" if data.side == "R" else "a transmission model"
        raise InputError(f"model {model.name} describes side {model.side} but the data are side {data.side}; "
                         f"use {hint}", file=where, section="--model")
    v = data.value
    if not np.all(np.isfinite(v)):
        raise InputError("the sweep has non-finite values", file=where)
    if not np.any(v > 0):
        raise InputError("every value is zero (or negative): nothing to fit", file=where)
    use = usable_points(data, options)
    need = max(10, 3 * len(model.parameters))
    if use.sum() < need:
        raise InputError(f"only {int(use.sum())} points above the noise floor; a {model.name} fit needs "
                         f"at least {need}", file=where)
    exact = use & ~censored_points(data)
    if not np.any(exact):
        raise InputError("every point above the noise floor is censored (clipped or at the exposure floor): "
                         "nothing but bounds to fit", file=where)
    logs = np.log10(v[exact])
    if np.ptp(logs) < 1e-9:
        raise InputError("the sweep is constant: it cannot separate diffuse from directional transmission",
                         file=where)
    lights = np.unique(np.round(data.incident[use], 6), axis=0)
    if len(lights) < 2:
        raise InputError("the sweep has a single light direction: the lobes' dependence on the light "
                         "cannot be determined (need at least two)", file=where)
