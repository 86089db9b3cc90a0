"""Henyey–Greenstein phase function in Dr.Jit: evaluation and sampling.

Convention: ``mu = dot(d_in, d_out)``, the cosine of the scattering angle between the
propagation directions before and after scattering, so g > 0 scatters forwards.

p(μ; g) = (1 − g²) / (4π (1 + g² − 2 g μ)^{3/2}), in sr⁻¹, normalised over the sphere.

The *gloss lobe* of a coating's surface event (:class:`sim.optics.Coating`) is HG(g) about the
mirror direction m = d − 2 (d·n) n, folded onto the side the photon came from (``n``, the surface
normal on that side, d·n < 0): a direction drawn on the far side is mirrored about the surface.
The fold maps m onto d, so its density is p(o·m) + p(o·d) for o·n > 0, 0 for o·n <= 0,
normalised over that hemisphere; as g → 1 it is the mirror.
"""

from __future__ import annotations

from sim.variant import prepare_llvm

prepare_llvm()  # before Dr.Jit loads: it must pick libLLVM >= 16

import drjit as dr
import mitsuba as mi
import numpy as np

#: Below this |g| the phase function is sampled as isotropic: the inverse-CDF
#: formula divides by 2g and loses all precision as g → 0.
G_ISOTROPIC = 1e-3


def hg_eval(mu, g):
    """HG phase function value (sr⁻¹) for scattering-angle cosine ``mu`` and asymmetry ``g``.

    Dr.Jit arrays in the kernels; numpy arrays (broadcast) where the tracer combines its
    per-photon outputs afterwards.
    """
    xp = np if isinstance(mu, np.ndarray) else dr
    # 1 + g² − 2gμ written as (1 − g)² + 2g(1 − μ): no cancellation near the forward peak as g → 1
    denom = xp.maximum(xp.square(1.0 - g) + 2.0 * g * (1.0 - mu), 1e-12)
    norm = 4.0 * np.pi * denom * xp.sqrt(denom)
    return (1.0 - g * g) * (dr.rcp(norm) if xp is dr else 1.0 / norm)


def hg_sample(d_in, g, u1, u2):
    """Sample an outgoing direction around ``d_in`` (unit Vector3f) from HG(g).

    Uses the exact inverse CDF
    μ = (1 + g² − ((1 − g²) / (1 + g − 2 g u))²) / (2 g) for the scattering-angle cosine,
    which gives μ = 1 at u = 0 and −1 at u = 1 for every g in (−1, 1), clamped to [−1, 1]
    against rounding as |g| → 1; the azimuth about ``d_in`` is uniform.
    """
    sq = (1.0 - g * g) * dr.rcp(1.0 + g - 2.0 * g * u1)
    cos_hg = (1.0 + g * g - sq * sq) * dr.rcp(2.0 * g)
    mu = dr.clip(dr.select(dr.abs(g) < G_ISOTROPIC, 1.0 - 2.0 * u1, cos_hg), -1.0, 1.0)
    sin_scatter = dr.safe_sqrt(1.0 - mu * mu)
    sin_az, cos_az = dr.sincos(2.0 * dr.pi * u2)  # azimuth about d_in
    local = mi.Vector3f(sin_scatter * cos_az, sin_scatter * sin_az, mu)
    return dr.normalize(mi.Frame3f(d_in).to_world(local))


def gloss_lobe_eval(cos_od, cos_on, cos_dn, g):
    """Gloss-lobe density (sr⁻¹, module docstring) towards o from the cosines o·d, o·n and d·n
    (numpy or Dr.Jit arrays, like :func:`hg_eval`)."""
    xp = np if isinstance(cos_od, np.ndarray) else dr
    value = hg_eval(cos_od - 2.0 * cos_dn * cos_on, g) + hg_eval(cos_od, g)
    return np.where(cos_on > 0, value, 0.0) if xp is np else dr.select(cos_on > 0, value, 0.0)


def gloss_lobe_sample(d_in, n, g, u1, u2):
    """Sample a direction from the gloss lobe of a photon arriving along ``d_in`` at a surface of
    normal ``n`` on its side (unit Vector3f; module docstring)."""
    m = d_in - 2.0 * dr.dot(d_in, n) * n
    out = hg_sample(m, g, u1, u2)
    return dr.select(dr.dot(out, n) < 0, out - 2.0 * dr.dot(out, n) * n, out)
