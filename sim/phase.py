"""Henyey–Greenstein phase function in Dr.Jit: evaluation and sampling.

Convention: ``cos_theta = dot(d_in, d_out)`` between the propagation directions
before and after scattering, so g > 0 scatters forwards.

p(cos θ; g) = (1 − g²) / (4π (1 + g² − 2 g cos θ)^{3/2}), in sr⁻¹, normalised over
the sphere.
"""

from __future__ import annotations

from sim.variant import prepare_llvm

prepare_llvm()  # before Dr.Jit loads: it must pick libLLVM >= 16

import drjit as dr
import mitsuba as mi

#: Below this |g| the phase function is sampled as isotropic: the inverse-CDF
#: formula divides by 2g and loses all precision as g → 0.
G_ISOTROPIC = 1e-3


def hg_eval(cos_theta, g):
    """HG phase function value (sr⁻¹) for ``cos_theta`` and asymmetry ``g``."""
    # 1 + g² − 2gμ written as (1 − g)² + 2g(1 − μ): no cancellation near the forward peak as g → 1
    denom = dr.maximum(dr.square(1.0 - g) + 2.0 * g * (1.0 - cos_theta), 1e-12)
    return (1.0 - g * g) * dr.rcp(4.0 * dr.pi * denom * dr.sqrt(denom))


def hg_sample(d_in, g, u1, u2):
    """Sample an outgoing direction around ``d_in`` (unit Vector3f) from HG(g).

    Uses the exact inverse CDF
    cos θ = (1 + g² − ((1 − g²) / (1 + g − 2 g u))²) / (2 g), which gives
    cos θ = 1 at u = 0 and −1 at u = 1 for every g in (−1, 1), clamped to [−1, 1]
    against rounding as |g| → 1.
    """
    sq = (1.0 - g * g) * dr.rcp(1.0 + g - 2.0 * g * u1)
    cos_hg = (1.0 + g * g - sq * sq) * dr.rcp(2.0 * g)
    cos_t = dr.clip(dr.select(dr.abs(g) < G_ISOTROPIC, 1.0 - 2.0 * u1, cos_hg), -1.0, 1.0)
    sin_t = dr.safe_sqrt(1.0 - cos_t * cos_t)
    sin_p, cos_p = dr.sincos(2.0 * dr.pi * u2)
    local = mi.Vector3f(sin_t * cos_p, sin_t * sin_p, cos_t)
    return dr.normalize(mi.Frame3f(d_in).to_world(local))
