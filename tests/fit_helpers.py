"""Helpers shared by the fit tests: quadrature grids and the yarn-streak model's test parameters."""

from __future__ import annotations

import numpy as np

from fit.lobes import lobe_frame

STREAK_TRUTH = [0.3, 0.2, -0.4, 0.4, 0.9, 0.4, 0.1, 0.3, -0.2, 0.05, 0.15, 0.5, 0.5]
"""Physical parameters of ``two-lobe-streak`` used as the truth of its synthetic sweeps."""


def sphere_grid(n_theta=500, n_phi=1000, hemisphere=None):
    """Gauss–Legendre in cos(polar) × midpoint in azimuth: directions (N, 3) and solid-angle weights (N,)."""
    c, w = np.polynomial.legendre.leggauss(n_theta)
    if hemisphere is not None:  # cos in (0, 1) or (-1, 0)
        c, w = 0.5 * (c + 1.0) * hemisphere, 0.5 * w
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    cc, pp = np.meshgrid(c, phi, indexing="ij")
    s = np.sqrt(1 - cc ** 2)
    dirs = np.stack([s * np.cos(pp), s * np.sin(pp), cc], axis=-1).reshape(-1, 3)
    weights = (w[:, None] * np.full_like(pp, 2 * np.pi / n_phi)).reshape(-1)
    return dirs, weights


def patch_quadrature(data, radius_deg=6.0, rings=2, per_ring=6):
    """Outgoing nodes in a cone of ``radius_deg`` about each camera direction, weighted by solid angle."""
    e1, e2 = lobe_frame(data.outgoing)
    nodes, weights = [data.outgoing], [np.full(len(data), 1.0)]
    for k in range(1, rings + 1):
        a = np.radians(radius_deg) * k / rings
        for j in range(per_ring * k):
            phi = 2 * np.pi * (j + 0.5 * k) / (per_ring * k)
            d = np.cos(a) * data.outgoing + np.sin(a) * (np.cos(phi) * e1 + np.sin(phi) * e2)
            nodes.append(d)
            weights.append(np.full(len(data), np.sin(a) / (per_ring * k) * per_ring))
    q = np.stack(nodes, axis=1)
    w = np.stack(weights, axis=1)
    return q, w / w.sum(axis=1, keepdims=True)
