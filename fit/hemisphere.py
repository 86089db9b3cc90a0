"""Quadrature pieces shared by the directional-hemispherical integrals of lobes and streaks."""

from __future__ import annotations

import numpy as np

#: Quadrature nodes per dimension of a directional-hemispherical integral (nodes × 2 nodes per axis).
HEMISPHERE_NODES = 96
#: Nodes of the energy closure of a Klems matrix (:func:`fit.klems.model_matrix`, 2320 directions):
#: against 96 they change a unit lobe's integral by at most 9e-5 (g −0.5 to 0.99, η up to 1, κ up to 1)
#: and a unit streak's by 5.5e-4, at a quarter of the cost.
KLEMS_CLOSURE_NODES = 48


def unit_gauss_legendre(nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre points and weights (nodes,) on [0, 1] (the weights sum to 1)."""
    u, w = np.polynomial.legendre.leggauss(nodes)
    return 0.5 * (u + 1.0), 0.5 * w


def hemisphere_sum(z, weights, side: str, power: float) -> np.ndarray:
    """Σ_i weights_i · mean_j h(z_mij), (m,), with h = |z|^power on the outgoing hemisphere, 0 off it.

    Parameters
    ----------
    z : (m, i, j) float
        cos ϑ (the z component) of the quadrature directions; ``i`` runs over the
        Gauss–Legendre points, ``j`` over the evenly weighted azimuth points.
    weights : (i,) float
        Gauss–Legendre weights (:func:`unit_gauss_legendre`).
    side : {"T", "R"}
        The hemisphere kept: z < 0 (back) for T, z > 0 (front) for R.
    power : float
        Exponent of |cos ϑ| (1: the directional-hemispherical integral).
    """
    h = np.where(z < 0.0, -z, 0.0) if side == "T" else np.where(z > 0.0, z, 0.0)
    if power != 1.0:
        h = h ** power
    return np.einsum("mij,i->m", h, weights) / z.shape[2]
