"""The Henyey–Greenstein phase function (docs/formats.md eq. 2) and its derivatives.

p(μ; g) = (1 − g²) / (4π (1 + g² − 2 g μ)^{3/2}),  in sr⁻¹, normalised over the sphere.

The denominator base d = 1 + g² − 2gμ is computed as a sum of two non-negative
terms, (1 − g)² + 2g(1 − μ) for g ≥ 0 and (1 + g)² − 2g(1 + μ) for g < 0, so that
it never cancels to zero or below for |g| < 1, even at g → ±0.999 and μ → ±1.
"""

from __future__ import annotations

import numpy as np

FOUR_PI = 4.0 * np.pi


def _base(mu, g):
    """d = 1 + g² − 2gμ, written without cancellation (see module docstring)."""
    mu = np.clip(mu, -1.0, 1.0)
    return np.where(g >= 0.0, (1.0 - g) ** 2 + 2.0 * g * (1.0 - mu), (1.0 + g) ** 2 - 2.0 * g * (1.0 + mu))


def hg(mu, g):
    """HG phase function p(μ; g), sr⁻¹.

    Parameters
    ----------
    mu : array
        Cosine between the outgoing direction and the lobe axis, clipped to [−1, 1].
    g : float or array
        Asymmetry, |g| < 1.
    """
    d = _base(mu, g)
    return (1.0 - g) * (1.0 + g) / (FOUR_PI * d * np.sqrt(d))


def hg_derivatives(mu, g):
    """p, ∂p/∂μ and ∂p/∂g of the HG phase function (same shapes as ``hg``).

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


def hg_inverse_cdf(u, g):
    """μ such that the HG distribution of μ has cumulative probability ``u`` (u in [0, 1]).

    Used to place quadrature nodes where a lobe has its mass (exact for ∫ p dω = 1).
    """
    u = np.asarray(u, dtype=float)
    g = np.asarray(g, dtype=float)
    small = np.abs(g) < 1e-4
    gs = np.where(small, 1.0, g)
    t = (1.0 - gs * gs) / (1.0 - gs + 2.0 * gs * u)
    mu = (1.0 + gs * gs - t * t) / (2.0 * gs)
    return np.clip(np.where(small, 2.0 * u - 1.0, mu), -1.0, 1.0)
