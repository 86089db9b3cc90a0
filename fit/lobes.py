"""HG lobes about an axis, optionally stretched along the yarn directions, and their integrals.

An *isotropic* lobe about the unit axis s is p(ω·s; g). A *stretched* lobe measures the
angle in a frame stretched along the weft (x) and warp (y) directions: with the frame
e₁ ∥ (x̂ projected ⟂ s), e₂ = s × e₁ and components (a, b, c) = (ω·e₁, ω·e₂, ω·s),

    M = diag(e^{−η}, e^{η}, 1),   q = |Mω|² = a² e^{−2η} + b² e^{2η} + c²,
    μ' = c / √q,                  lobe(ω) = p(μ'; g) · q^{−3/2}.

q^{−3/2} = |det M| / |Mω|³ is the Jacobian of the sphere map ω → Mω/|Mω| (det M = 1),
so every stretched lobe still integrates to exactly 1 over the sphere: energy stays
right for any η. η > 0 makes the lobe wider along x (weft), η < 0 along y (warp).
"""

from __future__ import annotations

import numpy as np

from fit.hemisphere import HEMISPHERE_NODES, hemisphere_sum, unit_gauss_legendre
from sim.hg import hg, hg_derivatives, hg_inverse_cdf


def lobe_frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors e₁ (weft x projected ⟂ axis) and e₂ = axis × e₁, each (n, 3).

    Falls back to the warp (y) direction where the axis is (nearly) along x.
    """
    axis = np.asarray(axis, dtype=float)
    x = np.zeros_like(axis)
    x[..., 0] = 1.0
    e1 = x - axis[..., :1] * axis
    norm = np.linalg.norm(e1, axis=-1, keepdims=True)
    y = np.zeros_like(axis)
    y[..., 1] = 1.0
    e1_alt = y - axis[..., 1:2] * axis
    e1 = np.where(norm > 1e-6, e1, e1_alt)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    return e1, np.cross(axis, e1)


def lobe(outgoing, axis, g, eta=None):
    """A lobe's value and derivatives at unit ``outgoing`` directions, sr⁻¹.

    Parameters
    ----------
    outgoing, axis : (n, 3) float
        Unit vectors.
    g : float
        Asymmetry, |g| < 1.
    eta : float or None
        Log stretch (see module docstring); None for an isotropic lobe.

    Returns
    -------
    value, d_dg, d_deta : (n,) float
        ``d_deta`` is None for an isotropic lobe.
    """
    c = np.einsum("ij,ij->i", outgoing, axis)
    if eta is None:
        return lobe_in_frame(None, None, c, g)
    e1, e2 = lobe_frame(axis)
    return lobe_in_frame(np.einsum("ij,ij->i", outgoing, e1), np.einsum("ij,ij->i", outgoing, e2), c, g, eta)


def lobe_in_frame(a, b, c, g, eta=None, derivatives: bool = True):
    """:func:`lobe` from the outgoing direction's components (a, b, c) in the lobe frame.

    ``a`` and ``b`` may be None for an isotropic lobe (``eta`` None); see
    :class:`fit.direction_pairs.DirectionPairs`, which computes the components once per sweep.
    ``derivatives=False``: the value alone (the same numbers), the derivatives None.
    """
    if eta is None:
        if not derivatives:
            return hg(c, g), None, None
        p, _, dp_dg = hg_derivatives(c, g)
        return p, dp_dg, None
    ka, kb = np.exp(-2.0 * eta), np.exp(2.0 * eta)
    q = a * a * ka + b * b * kb + c * c
    rq = 1.0 / np.sqrt(q)
    mu = c * rq
    jac = rq ** 3
    if not derivatives:
        return hg(mu, g) * jac, None, None
    dq = -2.0 * a * a * ka + 2.0 * b * b * kb
    p, dp_dmu, dp_dg = hg_derivatives(mu, g)
    dmu = -0.5 * mu / q * dq
    djac = -1.5 * jac / q * dq
    return p * jac, dp_dg * jac, dp_dmu * dmu * jac + p * djac


def hemispherical_lobe(axis, g, eta=None, side: str = "T", nodes: int = HEMISPHERE_NODES,
                       power: float = 1.0) -> np.ndarray:
    """∫ lobe(ω) |cos ϑ_ω|^power dω over the outgoing hemisphere (back for T, front for R;
    ϑ_ω the polar angle of ω from the normal).

    ``power`` = 1 gives the directional-hemispherical integral; 1 + κ that of the lobe
    times an exit mask |cos ϑ_ω|^κ.

    Nodes are placed by the lobe's own distribution (inverse HG CDF at Gauss–Legendre
    points in u, uniform in azimuth about the axis, mapped back through the stretch),
    so the integral of the lobe itself is exact and a narrow lobe (g → 0.999) is
    resolved as well as a wide one.

    Parameters
    ----------
    axis : (m, 3) float
    g : float
    eta : float or None
    side : "T" or "R"
    nodes : int
        Nodes per dimension (nodes × 2·nodes per axis).
    power : float
        Exponent of |cos ϑ_ω| in the integrand (> 0).

    Returns
    -------
    (m,) float, dimensionless
    """
    u, wu = unit_gauss_legendre(nodes)
    mu = hg_inverse_cdf(u, g)
    sin = np.sqrt(np.clip(1.0 - mu * mu, 0.0, 1.0))
    phi = (np.arange(2 * nodes) + 0.5) * (np.pi / nodes)
    e1, e2 = lobe_frame(axis)
    # primed direction ω' = μ s + sinα (cosφ e₁ + sinφ e₂); shape (m, nodes, 2·nodes)
    ca = sin[:, None] * np.cos(phi)[None, :]
    cb = sin[:, None] * np.sin(phi)[None, :]
    cc = np.broadcast_to(mu[:, None], ca.shape)
    if eta is not None:  # ω ∝ M⁻¹ ω': scale the e₁ part by e^{η}, the e₂ part by e^{−η}
        ca, cb = ca * np.exp(eta), cb * np.exp(-eta)
        norm = np.sqrt(ca * ca + cb * cb + cc * cc)
        ca, cb, cc = ca / norm, cb / norm, cc / norm
    z = (ca[None] * e1[:, None, None, 2] + cb[None] * e2[:, None, None, 2]
         + cc[None] * axis[:, None, None, 2])
    return hemisphere_sum(z, wu, side, power)
