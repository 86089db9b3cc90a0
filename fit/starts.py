"""Where multi-start runs begin: the data's amplitude scale, the start box and low-discrepancy points in it."""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from fit.objective import Objective
from fit.sweep_data import SweepData


def data_scale(data: SweepData) -> float:
    """Rough amplitude scale of a sweep, sr⁻¹·sr: 4π × its median positive value (a lobe amplitude's order)."""
    v = data.value[data.value > 0]
    return float(4.0 * np.pi * np.median(v)) if v.size else 1.0


def start_box(objective: Objective, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Internal-coordinate box (lower (k,), upper (k,)) that multi-start points are drawn from.

    Each free parameter's :attr:`fit.models.Parameter.start` range (amplitudes times
    ``scale``), clipped to its bounds.
    """
    lo_b, hi_b = objective.internal_bounds()
    lo, hi = [], []
    for p in objective.free_parameters:
        a, b = p.start
        if p.amplitude:
            a, b = a * scale, b * scale
        lo.append(p.to_internal(np.clip(a, p.lower, p.upper)))
        hi.append(p.to_internal(np.clip(b, p.lower, p.upper)))
    return np.maximum(np.array(lo), lo_b), np.minimum(np.array(hi), hi_b)


def start_points(objective: Objective, scale: float, count: int, seed: int) -> np.ndarray:
    """``count`` scrambled-Halton points (count, k) in the start box, internal coordinates."""
    lo, hi = start_box(objective, scale)
    unit = qmc.Halton(d=len(lo), scramble=True, seed=seed).random(max(count, 1))
    return lo + unit * (hi - lo)
