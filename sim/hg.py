"""The Henyey–Greenstein phase function (docs/formats.md eq. 2): the formula, in numpy.

p(μ; g) = (1 − g²) / (4π (1 + g² − 2 g μ)^{3/2}),  in sr⁻¹, normalised over the sphere.

μ is the cosine between the outgoing direction and the lobe's axis: for scattering in a medium
``mu = dot(d_in, d_out)`` of the propagation directions before and after, so g > 0 scatters
forwards. (Mitsuba's ``hg`` plugin takes the cosine against ``wi``, which points back towards
where the light came from: its cosine is −μ.)

This module owns the formula and its numerics; it imports numpy only, so ``fit`` evaluates HG
without starting Dr.Jit. :mod:`sim.phase` is its single-precision Dr.Jit form for the tracer
and the render plugin, built on :func:`hg_base` and the constants below, and held to this one
by ``tests/test_phase.py``.

* The denominator base d = 1 + g² − 2gμ is a sum of two non-negative terms,
  (1 − g)² + 2g(1 − μ) for g ≥ 0 and (1 + g)² − 2g(1 + μ) for g < 0, so that it never
  cancels to zero or below for |g| < 1, even at g → ±0.999 and μ → ±1 (:func:`hg_base`).
* The inverse CDF's usual form divides by 2g; below :data:`G_SMALL` it is taken in a form that
  does not (:func:`inverse_cdf_small_g`), so the draw is exact down to g = 0, with no isotropic
  cut-off.
* The *gloss lobe* of a coating's surface event (:class:`sim.optics.Coating`) is HG(g) about
  the mirror direction m = d − 2 (d·n) n, folded onto the side the photon came from (``n``,
  the surface normal on that side, d·n < 0): a direction drawn on the far side is mirrored
  about the surface. The fold maps m onto d, so its density is p(o·m) + p(o·d) for o·n > 0,
  0 for o·n <= 0, normalised over that hemisphere; as g → 1 it is the mirror (:func:`gloss_lobe`).
"""

from __future__ import annotations

import numpy as np

FOUR_PI = 4.0 * np.pi

#: |g| below which the inverse CDF is taken in its small-g form (:func:`inverse_cdf_small_g`,
#: within a unit in the last place of μ there) instead of (1 + g² − t²) / (2g), which cancels and
#: loses about 3u/|g| in μ (u the unit roundoff): at 1/128 that is 2.2e-5 in float32 (the tracer,
#: the render plugin) and 3e-14 in float64. Above it the usual form stays, as sweeps, fits and
#: renders at larger |g| were made with its rounding; a power of two, so that float32 and float64
#: comparisons of g with it agree.
G_SMALL = 2.0 ** -7

#: Floor of the denominator base d: d ≥ (1 − |g|)² > 0 for μ in [−1, 1], so the floor only
#: acts at |g| → 1 or (in the Dr.Jit form, which does not clip μ) at |μ| rounded past 1.
BASE_FLOOR = 1e-12


def hg_base(one_minus_mu, one_plus_mu, g, where=np.where, square=np.square):
    """d = 1 + g² − 2gμ from 1 − μ and 1 + μ, without cancellation (module docstring).

    ``where`` and ``square`` are numpy's here and Dr.Jit's (``dr.select``, ``dr.square``) in
    :mod:`sim.phase`; ``g`` may be a scalar or an array (per lane).
    """
    return where(g >= 0.0, square(1.0 - g) + 2.0 * g * one_minus_mu, square(1.0 + g) - 2.0 * g * one_plus_mu)


def _base(mu, g):
    """d of :func:`hg_base` for μ clipped to [−1, 1], floored at :data:`BASE_FLOOR`."""
    mu = np.clip(mu, -1.0, 1.0)
    return np.maximum(hg_base(1.0 - mu, 1.0 + mu, g), BASE_FLOOR)


def hg(mu, g):
    """HG phase function p(μ; g), sr⁻¹.

    Parameters
    ----------
    mu : array
        Cosine between the outgoing direction and the lobe axis, clipped to [−1, 1].
    g : float or array
        Asymmetry, |g| < 1 (broadcast against ``mu``).
    """
    d = _base(mu, g)
    return (1.0 - g) * (1.0 + g) / (FOUR_PI * d * np.sqrt(d))


def hg_derivatives(mu, g):
    """p, ∂p/∂μ and ∂p/∂g of the HG phase function (same shapes as :func:`hg`).

    With d = 1 + g² − 2gμ: ∂p/∂μ = 3 g p / d and
    ∂p/∂g = p [−2g / (1 − g²) − 3 (g − μ) / d].
    """
    mu = np.clip(mu, -1.0, 1.0)
    d = _base(mu, g)
    one_minus_g2 = (1.0 - g) * (1.0 + g)
    p = one_minus_g2 / (FOUR_PI * d * np.sqrt(d))
    dp_dmu = 3.0 * g * p / d
    dp_dg = p * (-2.0 * g / one_minus_g2 - 3.0 * (g - mu) / d)
    return p, dp_dmu, dp_dg


def inverse_cdf_small_g(u, g):
    """The HG inverse CDF rearranged so that nothing divides by g (numpy or Dr.Jit arrays).

    With v = 2u − 1 and a = 1 + gv, μ = (1 + g² − t²) / (2g), t = (1 − g²) / a, is
    μ = v + g (1 − v²)(2a + 1 − g²) / (2a²), with 1 − v² = 4u(1 − u): exact at u = 0 and 1
    and μ = v at g = 0. Nothing cancels for small |g|: a ≥ 1 − |g| and 2a + 1 − g² ≥ 1.
    """
    v = 2.0 * u - 1.0
    a = 1.0 + g * v
    return v + g * (4.0 * u * (1.0 - u)) * (2.0 * a + (1.0 - g * g)) / (2.0 * a * a)


def hg_inverse_cdf(u, g):
    """μ such that the HG distribution of μ has cumulative probability ``u`` (u in [0, 1]):
    u = 0 gives μ = −1, u = 1 gives μ = 1.

    μ = (1 + g² − t²) / (2g) with t = (1 − g²) / (1 − g + 2gu), clipped to [−1, 1] against
    rounding as |g| → 1; :func:`inverse_cdf_small_g` for |g| < :data:`G_SMALL`. Used to place
    quadrature nodes where a lobe has its mass (exact for ∫ p dω = 1).
    """
    u = np.asarray(u, dtype=float)
    g = np.asarray(g, dtype=float)
    small = np.abs(g) < G_SMALL
    gs = np.where(small, 0.5, g)  # the usual form away from 0 only (0.5: no 0/0)
    t = (1.0 - gs * gs) / (1.0 - gs + 2.0 * gs * u)
    mu = (1.0 + gs * gs - t * t) / (2.0 * gs)
    return np.clip(np.where(small, inverse_cdf_small_g(u, g), mu), -1.0, 1.0)


def mirror_cosine(cos_od, cos_on, cos_dn):
    """o·m for the mirror direction m = d − 2 (d·n) n, from o·d, o·n and d·n."""
    return cos_od - 2.0 * cos_dn * cos_on


def gloss_lobe(cos_od, cos_on, cos_dn, g, phase=hg, where=np.where):
    """Gloss-lobe density (sr⁻¹, module docstring) towards o from the cosines o·d, o·n and d·n
    (arrays, broadcast). ``phase`` and ``where`` are :func:`hg` and numpy's here, the Dr.Jit
    ones in :func:`sim.phase.gloss_lobe_eval`."""
    value = phase(mirror_cosine(cos_od, cos_on, cos_dn), g) + phase(cos_od, g)
    return where(cos_on > 0, value, 0.0)
