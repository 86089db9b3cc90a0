"""The fitted models' building blocks in Dr.Jit: HG lobes (isotropic or stretched) and yarn streaks.

The same functions as :mod:`fit.lobes`, :mod:`sim.hg` and :mod:`fit.streaks` (which are the
reference: ``tests/test_render_bsdf.py`` holds these to them at 1e-5 relative), written for
Mitsuba's single-precision JIT arrays, and each with an exact sampler whose density is the
function itself (every lobe and streak integrates to 1 over the sphere).

Single precision is kept accurate near the peaks by never forming 1 − μ by subtraction:
the HG function and its sampler are :mod:`sim.phase`'s (the cancellation-free denominator of
:func:`sim.hg.hg_base`), fed 1 ∓ μ from squared distances (isotropic) or the stretched frame's
components.
Directions are unit ``mi.Vector3f`` in the sheet's frame: x along the weft (the mesh's u),
y along the warp, z the front normal.
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

from sim.hg import hg_base
from sim.phase import hg_from_distances, hg_inverse_cdf

INV_TWO_PI = 1.0 / (2.0 * math.pi)
SQRT_2PI = math.sqrt(2.0 * math.pi)


def lobe_frame(axis):
    """e₁ (weft x projected ⟂ axis, or warp y where the axis is along x) and e₂ = axis × e₁."""
    x = mi.Vector3f(1.0, 0.0, 0.0) - axis.x * axis
    y = mi.Vector3f(0.0, 1.0, 0.0) - axis.y * axis
    e1 = dr.normalize(dr.select(dr.norm(x) > 1e-6, x, y))
    return e1, dr.cross(axis, e1)


def lobe(w, axis, g: float, eta: float | None = None):
    """Lobe value (sr⁻¹) at unit ``w`` about unit ``axis``: HG, or HG in the frame stretched by
    e^{∓η} along e₁/e₂ times the Jacobian q^{−3/2} (:mod:`fit.lobes`). Integrates to 1."""
    if eta is None or eta == 0.0:
        diff, summ = w - axis, w + axis
        return hg_from_distances(0.5 * dr.squared_norm(diff), 0.5 * dr.squared_norm(summ), g, divisions=True)
    e1, e2 = lobe_frame(axis)
    a, b, c = dr.dot(w, e1), dr.dot(w, e2), dr.dot(w, axis)
    side = a * a * math.exp(-2.0 * eta) + b * b * math.exp(2.0 * eta)
    q = side + c * c
    root = dr.sqrt(q)
    ratio = c / root
    # 1 - μ' and 1 + μ' without cancellation: one of them is side / (√q (√q ± c))
    x = dr.select(c >= 0, side / (root * (root + c)), 1.0 - ratio)
    y = dr.select(c < 0, side / (root * dr.maximum(root - c, 1e-30)), 1.0 + ratio)
    return hg_from_distances(x, y, g, divisions=True) * dr.rsqrt(q) / q


def sample_lobe(sample, axis, g: float, eta: float | None = None):
    """A direction drawn from :func:`lobe` (its density) from ``sample`` (Point2f)."""
    mu = hg_inverse_cdf(sample.x, g, divisions=True)
    sin_t = dr.safe_sqrt(1.0 - mu * mu)
    s, c = dr.sincos(2.0 * math.pi * sample.y)
    e1, e2 = lobe_frame(axis)
    a, b = sin_t * c, sin_t * s
    if eta is not None and eta != 0.0:  # ω ∝ M⁻¹ ω', M = diag(e^{-η}, e^{η}, 1) (fit.lobes)
        a, b = a * math.exp(eta), b * math.exp(-eta)
        n = dr.rsqrt(a * a + b * b + mu * mu)
        a, b, mu = a * n, b * n, mu * n
    return dr.normalize(a * e1 + b * e2 + mu * axis)


def _phi(z):
    """Standard normal CDF Φ."""
    return 0.5 * (1.0 + dr.erf(z * (1.0 / math.sqrt(2.0))))


def _azimuth(w, k: int):
    """(component along axis k, the two others (b₁, z) as a 2-vector): ψ about axis k is atan2(z, b₁)."""
    other = 1 - k
    return w[k], mi.Vector2f(w[other], w.z)


def streak(w, straight, k: int, width: float, forward: float):
    """Streak density (sr⁻¹) at unit ``w`` for the straight-through ``straight`` and the yarn axis
    ``k`` (0: weft x, 1: warp y): truncated normal in t = w·a about t₀ = s·a times a wrapped
    Cauchy round the cone (:mod:`fit.streaks`). Integrates to 1."""
    t, pw = _azimuth(w, k)
    t0, ps = _azimuth(straight, k)
    t0 = dr.clip(t0, -1.0, 1.0)
    z = _phi((1.0 - t0) / width) - _phi((-1.0 - t0) / width)
    u = (t - t0) / width
    # 1 + r² - 2r cos Δψ, the HG denominator's form in r and cos Δψ (sim.hg.hg_base: no cancellation),
    # with 1 ∓ cos from the unit projections' distances
    pw_hat, ps_hat = dr.normalize(pw), dr.normalize(ps)
    r = forward
    d = hg_base(0.5 * dr.squared_norm(pw_hat - ps_hat), 0.5 * dr.squared_norm(pw_hat + ps_hat), r,
                where=dr.select, square=dr.square)
    azimuth = (1.0 - r * r) / d
    value = dr.exp(-0.5 * u * u) / SQRT_2PI * azimuth * INV_TWO_PI / (width * z)
    return dr.select(dr.norm(pw) * dr.norm(ps) > 1e-12, value, 0.0)


def sample_streak(sample, straight, k: int, width: float, forward: float):
    """A direction drawn from :func:`streak` (its density) from ``sample`` (Point2f)."""
    t0, ps = _azimuth(straight, k)
    t0 = dr.clip(t0, -1.0, 1.0)
    lo, hi = _phi((-1.0 - t0) / width), _phi((1.0 - t0) / width)
    p = dr.clip(lo + sample.x * (hi - lo), 1e-7, 1.0 - 1e-7)
    t = dr.clip(t0 + width * math.sqrt(2.0) * dr.erfinv(2.0 * p - 1.0), -1.0, 1.0)
    r = forward
    dpsi = 2.0 * dr.atan((1.0 - r) / (1.0 + r) * dr.tan(math.pi * (sample.y - 0.5)))
    psi = dr.atan2(ps.y, ps.x) + dpsi
    s, c = dr.sincos(psi)
    radial = dr.safe_sqrt(1.0 - t * t)
    parts = [None, None, radial * s]
    parts[k], parts[1 - k] = t, radial * c
    return mi.Vector3f(*parts)


def cosine_hemisphere(sample, front):
    """A cosine-distributed direction (density |cos ϑ|/π) on the front (z > 0) or back side."""
    w = mi.warp.square_to_cosine_hemisphere(sample)
    w.z = dr.select(front, w.z, -w.z)
    return w
