"""Yarn streaks: light scattered by a yarn onto the cone about the yarn's axis.

A cylinder along the unit vector a scatters a ray of direction s into directions ω that
keep its component along the axis, ω·a = s·a (the Bravais / hair-fibre cone); the yarn's
fibre twist, crimp and roughness spread that cone. Round the cone, light scattered by a
cylinder favours the ray's own azimuth ψ_s about the axis (forward scattering). A *streak*
is the density on the sphere

    S(ω; t₀, w, r) = h(t; t₀, w) · N(ψ − ψ_s; r),
    h = exp(−(t − t₀)² / 2w²) / (√(2π) w · Z),   Z = Φ((1 − t₀)/w) − Φ((−1 − t₀)/w),
    N = (1 − r²) / (2π (1 + r² − 2r cos(ψ − ψ_s)))   (wrapped Cauchy),

with t = ω·a, t₀ = s·a, ψ the azimuth about a and Φ the normal CDF. h integrates to 1
over t ∈ [−1, 1] and N to 1 over ψ, and dω = dt dψ, so ∫ S dω = 1 for every t₀, w and
|r| < 1 (energy stays right); r > 0 favours forward azimuths, r = 0 spreads the cone
evenly. Weft yarns run along x, warp yarns along y (docs/formats.md), so a woven sheet has two
streaks, seen in measured BSDFs as a cross through the straight-through peak.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr, ndtri

from fit.hemisphere import HEMISPHERE_NODES, hemisphere_sum, unit_gauss_legendre

SQRT_2PI = np.sqrt(2.0 * np.pi)
YARN_AXES = {"x": 0, "y": 1}
"""Component index of each yarn system's axis: weft along x, warp along y."""


def _phi(z):
    return np.exp(-0.5 * z * z) / SQRT_2PI


def azimuth_cosine(outgoing, straight, k: int, norms=None) -> np.ndarray:
    """cos(ψ − ψ_s) (n,): the angle about the coordinate axis k between ω_o and s.

    ``norms``: the lengths (n,) of ω_o and s off the axis k where the caller has them
    (:func:`axis_normal_length`, as :meth:`fit.direction_pairs.DirectionPairs.product` does once per direction).
    """
    o, s = np.array(outgoing, dtype=float), np.array(straight, dtype=float)
    o[:, k] = 0.0
    s[:, k] = 0.0
    norm = np.linalg.norm(o, axis=1) * np.linalg.norm(s, axis=1) if norms is None else norms[0] * norms[1]
    return np.clip(np.einsum("ij,ij->i", o, s) / np.maximum(norm, 1e-12), -1.0, 1.0)


def axis_normal_length(vectors, k: int) -> np.ndarray:
    """|v| off the coordinate axis k (n,) of vectors (n, 3) (row by row: each row's length is the same
    whatever rows stand beside it)."""
    v = np.array(vectors, dtype=float)
    v[:, k] = 0.0
    return np.linalg.norm(v, axis=1)


def streak(t, t0, w, cos_dpsi, r, derivatives: bool = True):
    """Streak density S (sr⁻¹) and its derivatives in w and r (``derivatives=False``: the value
    alone, the same numbers, and None for each derivative).

    Parameters
    ----------
    t, t0 : (n,) float
        Outgoing and straight-through components along the yarn axis, in [−1, 1].
    w : float
        Width of the cone (standard deviation in t).
    cos_dpsi : (n,) float
        cos(ψ − ψ_s) (:func:`azimuth_cosine`).
    r : float
        Forwardness round the cone, |r| < 1.

    Returns
    -------
    value, d_dw, d_dr : (n,) float
    """
    t0 = np.clip(t0, -1.0, 1.0)
    hi, lo = (1.0 - t0) / w, (-1.0 - t0) / w
    z = ndtr(hi) - ndtr(lo)
    u = (t - t0) / w
    d = 1.0 + r * r - 2.0 * r * cos_dpsi
    azimuth = (1.0 - r * r) / d
    value = _phi(u) * azimuth / (2.0 * np.pi * w * z)
    if not derivatives:
        return value, None, None
    # ∂/∂w ln S = u²/w − 1/w − (∂Z/∂w)/Z,  ∂Z/∂w = −(φ(hi)·hi − φ(lo)·lo)/w
    dz = -(_phi(hi) * hi - _phi(lo) * lo) / w
    # ∂/∂r ln N = −2r/(1 − r²) − (2r − 2 cos)/d
    return value, value * ((u * u - 1.0) / w - dz / z), value * (-2.0 * r / (1.0 - r * r) - 2.0 * (r - cos_dpsi) / d)


def hemispherical_streak(axis: str, straight, w, r, side: str = "T", power: float = 1.0,
                         nodes: int = HEMISPHERE_NODES) -> np.ndarray:
    """∫ S(ω) |cos ϑ_ω|^power dω over the outgoing hemisphere (back for T, front for R;
    ϑ_ω the polar angle of ω from the normal), (m,).

    Nodes follow the streak's own distribution: t at the truncated normal's quantiles and
    ψ at the wrapped Cauchy's quantiles of Gauss–Legendre and midpoint rules, so narrow
    streaks are resolved.

    Parameters
    ----------
    axis : {"x", "y"}
        The yarn axis.
    straight : (m, 3) float
        Straight-through directions s (unit vectors).
    w, r : float
        Width and forwardness.
    side : "T" or "R"
    power : float
        Exponent of |cos ϑ_ω| (1: the directional-hemispherical integral).
    nodes : int
        Nodes in t (and 2·nodes in ψ).
    """
    if axis not in YARN_AXES:
        raise ValueError(f"yarn axis must be one of {tuple(YARN_AXES)}, got {axis!r}")
    k = YARN_AXES[axis]
    straight = np.atleast_2d(np.asarray(straight, dtype=float))
    t0 = np.clip(straight[:, k], -1.0, 1.0)
    # ω = t a + √(1 − t²)(cos ψ b₁ + sin ψ z), b₁ the other horizontal axis: ω_z = √(1 − t²) sin ψ
    psi_s = np.arctan2(straight[:, 2], straight[:, 1 - k])
    u, wu = unit_gauss_legendre(nodes)
    c_lo, c_hi = ndtr((-1.0 - t0) / w), ndtr((1.0 - t0) / w)
    t = np.clip(t0[:, None] + w * ndtri(c_lo[:, None] + u[None, :] * (c_hi - c_lo)[:, None]), -1.0, 1.0)
    v = (np.arange(2 * nodes) + 0.5) / (2 * nodes)
    dpsi = 2.0 * np.arctan((1.0 - r) / (1.0 + r) * np.tan(np.pi * (v - 0.5)))  # wrapped-Cauchy quantiles
    z = np.sqrt(1.0 - t * t)[:, :, None] * np.sin(psi_s[:, None, None] + dpsi[None, None, :])
    return hemisphere_sum(z, wu, side, power)
