"""The sample frame of docs/formats.md and conversions between angles and unit vectors.

The sample lies in the xy-plane with its front (face) towards +z. A direction is
named by where the light or camera *is*, seen from the sample:

* elevation φ (deg) from the sample plane (90° = along the normal),
* azimuth θ (deg) from +x, counter-clockwise seen from +z,
* side ``"front"`` (+z hemisphere) or ``"back"`` (-z hemisphere).
"""

from __future__ import annotations

import numpy as np


def direction(elevation_deg, azimuth_deg, back: bool | np.ndarray = False) -> np.ndarray:
    """Unit vector(s) pointing from the sample towards (elevation, azimuth).

    Parameters
    ----------
    elevation_deg, azimuth_deg : float or array, degrees
    back : bool or bool array
        True for the back (-z) hemisphere.

    Returns
    -------
    (..., 3) float
    """
    phi = np.radians(np.asarray(elevation_deg, dtype=float))
    th = np.radians(np.asarray(azimuth_deg, dtype=float))
    z = np.sin(phi) * np.where(back, -1.0, 1.0)
    return np.stack(np.broadcast_arrays(np.cos(phi) * np.cos(th), np.cos(phi) * np.sin(th), z), axis=-1)


def angles(v) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`direction`: (elevation_deg, azimuth_deg in [0, 360), back bool)."""
    v = np.asarray(v, dtype=float)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    elev = np.degrees(np.arcsin(np.clip(np.abs(v[..., 2]), 0.0, 1.0)))
    az = np.degrees(np.arctan2(v[..., 1], v[..., 0])) % 360.0
    return elev, az, v[..., 2] < 0


def polar_deg(v) -> np.ndarray:
    """Angle (deg) of unit vector(s) ``v`` from the normal, on either side: 0 along ±z, 90 in
    the sample plane (90° − the elevation of :func:`angles`; the Klems polar angle)."""
    v = np.asarray(v, dtype=float)
    return np.degrees(np.arccos(np.clip(np.abs(v[..., 2]), 0.0, 1.0)))


def straight_through(light_elevation_deg, light_azimuth_deg) -> np.ndarray:
    """Unit vector(s) of the straight-through direction s on the back side (docs/formats.md).

    For a light at (φ_L, θ_L) on the front, s points to (φ_L, θ_L + 180°) on the back,
    which equals minus the light direction.
    """
    return -direction(light_elevation_deg, light_azimuth_deg, back=False)
