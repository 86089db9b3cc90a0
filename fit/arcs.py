"""The main camera arc of a sweep (the points figures draw as curves), chosen one way for every figure.

A gonioreflectometer sweep records each light direction on one or more camera arcs;
the *main* arc is the most common camera azimuth. Angles are compared with a tolerance
(:data:`ANGLE_TOL_DEG`, azimuths modulo 360°), not with ``==``, so that angles read from
text or resampled from another layout still match.
"""

from __future__ import annotations

import numpy as np

from fit.sweep_data import SweepData

ANGLE_TOL_DEG = 1e-3
"""Angles closer than this (degrees) are the same angle: far below any sweep's angular step,
far above the rounding of angles written as text."""


def angle_difference_deg(a, b) -> np.ndarray:
    """a − b wrapped to [−180°, 180°), degrees."""
    return (np.asarray(a, dtype=float) - b + 180.0) % 360.0 - 180.0


def camera_arc(data: SweepData, light_elevation_deg: float | None = None,
               light_azimuth_deg: float | None = None) -> np.ndarray:
    """Boolean mask (n,) of the points on the sweep's main camera arc.

    Parameters
    ----------
    data : SweepData
    light_elevation_deg, light_azimuth_deg : float, optional, degrees
        Keep only the points lit from this elevation and/or azimuth.

    Returns
    -------
    (n,) bool
        Points whose camera azimuth is the most common one (within :data:`ANGLE_TOL_DEG`),
        restricted to the given light direction.
    """
    azimuth = np.asarray(data.camera_azimuth_deg, dtype=float)
    values, counts = np.unique(np.round(azimuth % 360.0, 3) % 360.0, return_counts=True)
    arc = np.abs(angle_difference_deg(azimuth, values[np.argmax(counts)])) <= ANGLE_TOL_DEG
    if light_elevation_deg is not None:
        arc &= np.abs(data.light_elevation_deg - light_elevation_deg) <= ANGLE_TOL_DEG
    if light_azimuth_deg is not None:
        arc &= np.abs(angle_difference_deg(data.light_azimuth_deg, light_azimuth_deg)) <= ANGLE_TOL_DEG
    return arc
