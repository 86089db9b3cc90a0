"""The Henyey–Greenstein phase function in Dr.Jit: evaluation and sampling, in single precision.

The formula, its conventions (μ the cosine from the lobe's axis, g > 0 forwards) and its
numerics (the cancellation-free denominator :func:`sim.hg.hg_base`, the inverse CDF's small-g
form below :data:`sim.hg.G_SMALL`, the gloss lobe of a coating) are :mod:`sim.hg`'s, the numpy form;
``tests/test_phase.py`` holds the two together. Here they are written for Mitsuba's JIT arrays
(the tracer's kernels, the render plugin's lobes), with ``g`` a per-lane ``mi.Float`` or a
Python float. μ is not clipped (the floor :data:`sim.hg.BASE_FLOOR` guards d instead).

Rounding: sweeps and renders are pinned bit for bit, and the tracer and the render plugin
have always rounded differently. By default the quotients are taken as reciprocals
(``dr.rcp``), the tracer's rounding; ``divisions=True`` takes them as divisions and d^{−3/2}
as rsqrt(d) / d, the render plugin's. Both agree with :mod:`sim.hg` to float32 precision.
The evaluations also take numpy arrays, where the tracer combines its per-photon outputs
afterwards: the same operations then, in float64 (they round unlike :func:`sim.hg.hg`'s
(1 − g)(1 + g) / (4π d √d) in the last bit).
"""

from __future__ import annotations

from sim.variant import prepare_llvm

prepare_llvm()  # before Dr.Jit loads: it must pick libLLVM >= 16

import drjit as dr
import mitsuba as mi
import numpy as np

from sim.hg import BASE_FLOOR, FOUR_PI, G_SMALL, gloss_lobe, hg_base, inverse_cdf_small_g

INV_FOUR_PI = 1.0 / FOUR_PI

#: (where, square, sqrt, maximum, rcp) of numpy and of Dr.Jit, for the evaluations' two array kinds
_NUMPY_OPS = (np.where, np.square, np.sqrt, np.maximum, np.reciprocal)
_DRJIT_OPS = (dr.select, dr.square, dr.sqrt, dr.maximum, dr.rcp)


def _ops(x):
    return _NUMPY_OPS if isinstance(x, np.ndarray) else _DRJIT_OPS


def hg_from_distances(one_minus_mu, one_plus_mu, g, divisions: bool = False):
    """HG p(μ; g), sr⁻¹, from 1 − μ and 1 + μ (a caller that has them from squared distances
    never forms them by subtraction near the peak). Dr.Jit or numpy arrays; ``divisions``: the
    rounding (module docstring; Dr.Jit only)."""
    where, square, sqrt, maximum, rcp = _ops(one_minus_mu)
    d = maximum(hg_base(one_minus_mu, one_plus_mu, g, where=where, square=square), BASE_FLOOR)
    if divisions:
        return (1.0 - g * g) * INV_FOUR_PI * dr.rsqrt(d) / d
    return (1.0 - g * g) * rcp(FOUR_PI * d * sqrt(d))


def hg_eval(mu, g):
    """HG phase function value (sr⁻¹) for the cosine ``mu`` (:func:`sim.hg.hg`; Dr.Jit or numpy
    arrays, module docstring)."""
    return hg_from_distances(1.0 - mu, 1.0 + mu, g)


def hg_inverse_cdf(u, g, divisions: bool = False):
    """μ with cumulative probability ``u`` under HG(g): −1 at u = 0, 1 at u = 1
    (:func:`sim.hg.hg_inverse_cdf`, clipped to [−1, 1] against rounding as |g| → 1; the small-g
    form below :data:`sim.hg.G_SMALL`). ``divisions``: the rounding (module docstring)."""
    small = dr.abs(g) < G_SMALL
    gs = dr.select(small, 0.5, g)  # the usual form away from 0 only (0.5: no 0/0)
    quotient = (lambda a, b: a / b) if divisions else (lambda a, b: a * dr.rcp(b))
    t = quotient(1.0 - gs * gs, 1.0 - gs + 2.0 * gs * u)
    mu = quotient(1.0 + gs * gs - t * t, 2.0 * gs)
    return dr.clip(dr.select(small, inverse_cdf_small_g(u, g), mu), -1.0, 1.0)


def hg_sample(d_in, g, u1, u2):
    """Sample an outgoing direction around ``d_in`` (unit Vector3f) from HG(g).

    The scattering cosine is −:func:`hg_inverse_cdf` (u1, −g): HG(μ; g) = HG(−μ; −g), so that is
    μ distributed as HG(g), with u1 = 0 the forward peak (the tracer's map from u1 to μ, exactly:
    negation is exact); the azimuth about ``d_in`` is uniform in u2.
    """
    mu = -hg_inverse_cdf(u1, -g)
    sin_scatter = dr.safe_sqrt(1.0 - mu * mu)
    sin_az, cos_az = dr.sincos(2.0 * dr.pi * u2)  # azimuth about d_in
    local = mi.Vector3f(sin_scatter * cos_az, sin_scatter * sin_az, mu)
    return dr.normalize(mi.Frame3f(d_in).to_world(local))


def gloss_lobe_eval(cos_od, cos_on, cos_dn, g):
    """Gloss-lobe density (sr⁻¹, :func:`sim.hg.gloss_lobe`) towards o from the cosines o·d, o·n
    and d·n (Dr.Jit or numpy arrays, like :func:`hg_eval`)."""
    return gloss_lobe(cos_od, cos_on, cos_dn, g, phase=hg_eval, where=_ops(cos_od)[0])


def gloss_lobe_sample(d_in, n, g, u1, u2):
    """Sample a direction from the gloss lobe of a photon arriving along ``d_in`` at a surface of
    normal ``n`` on its side (unit Vector3f; :func:`sim.hg.gloss_lobe`)."""
    m = d_in - 2.0 * dr.dot(d_in, n) * n
    out = hg_sample(m, g, u1, u2)
    return dr.select(dr.dot(out, n) < 0, out - 2.0 * dr.dot(out, n) * n, out)
