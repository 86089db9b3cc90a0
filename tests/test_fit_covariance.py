"""Standard errors of a least-squares fit whose residual vector is made of groups weighted differently
(:func:`fit.identifiability.covariance` with ``groups``), against the spread of the estimate over many noise draws:
the calibration's loss is such a sum (points, straight-through points, energy, each weighted 1/√(its size))."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fit.identifiability import covariance

#: Group sizes and noise (log₁₀) like the calibration's: many points, a few straight-through points, one energy per
#: light.
SIZES, NOISE = (3000, 40, 60), (0.03, 0.05, 0.01)
DRAWS = 300


def _draws(seed: int = 0):
    rng = np.random.default_rng(seed)
    n = sum(SIZES)
    x = rng.uniform(0.0, 1.0, n)
    labels = np.repeat(np.arange(len(SIZES)), SIZES)
    weight = np.repeat([1.0 / math.sqrt(s) for s in SIZES], SIZES)
    noise = np.repeat(NOISE, SIZES)
    jac = np.column_stack([np.ones(n), x]) * weight[:, None]
    estimates, reported = [], []
    for _ in range(DRAWS):
        data = (1.0 + 2.0 * x + rng.normal(0.0, 1.0, n) * noise) * weight
        p, *_ = np.linalg.lstsq(jac, data, rcond=None)
        residuals = jac @ p - data
        estimates.append(p)
        reported.append(covariance(jac, residuals, labels)[1])
    return jac, residuals, labels, np.std(estimates, axis=0, ddof=1), np.mean(reported, axis=0)


def test01_grouped_standard_errors_match_the_spread_of_the_estimate():
    """Within 3 standard errors of a sample standard deviation of 300 draws (1/√(2 · 299) ≈ 4.1 % each: 12.3 %).
    The calibration's former scaling (residuals back to per-point size by √(m / 3), the Jacobian left weighted) is
    ~7 times too wide here and fails."""
    jac, residuals, labels, empirical, reported = _draws()
    tolerance = 3.0 / math.sqrt(2 * (DRAWS - 1))
    np.testing.assert_allclose(reported, empirical, rtol=tolerance)
    former = covariance(jac, residuals * math.sqrt(residuals.size / len(SIZES)))[1]
    assert np.all(former > 3.0 * empirical)


def test02_one_group_is_the_plain_least_squares_covariance():
    jac, residuals, labels, _, _ = _draws()
    plain = covariance(jac, residuals)
    grouped = covariance(jac, residuals, np.zeros(residuals.size, dtype=int))
    np.testing.assert_allclose(grouped[0], plain[0], rtol=1e-12)
    assert grouped[2] == pytest.approx(plain[2])
