"""The Klems full basis against its closed-form geometry."""

from __future__ import annotations

import numpy as np
import pytest

from fit.klems_basis import FULL, KlemsBasis


def test_full_basis_has_145_patches_in_nine_bands():
    assert FULL.size == 145
    assert np.bincount(FULL.band).tolist() == [1, 8, 16, 20, 24, 24, 24, 16, 12]


def test_patches_tile_the_hemisphere():
    # Σ Ω = 2π (solid angle of a hemisphere), Σ Λ = π (its projected solid angle)
    assert FULL.solid_angle.sum() == pytest.approx(2 * np.pi, rel=1e-12)
    assert FULL.projected_solid_angle.sum() == pytest.approx(np.pi, rel=1e-12)
    # the polar cap: Λ = π sin² 5°
    assert FULL.projected_solid_angle[0] == pytest.approx(np.pi * np.sin(np.radians(5)) ** 2)


def test_patch_centres_follow_the_basis_table():
    assert FULL.polar_deg[[0, 1, 9, 144]].tolist() == [0.0, 10.0, 20.0, 82.5]
    assert FULL.phi_deg[1:9].tolist() == [0, 45, 90, 135, 180, 225, 270, 315]


def test_patch_index_inverts_centres_and_quadrature():
    assert (FULL.patch_index(FULL.polar_deg, FULL.phi_deg) == np.arange(145)).all()
    theta, phi, weights = FULL.quadrature(3, 4)
    found = FULL.patch_index(np.degrees(theta), np.degrees(phi))
    assert (found == np.arange(145)[:, None]).all()
    assert np.allclose(weights.sum(axis=1), 1.0)


def test_quadrature_integrates_in_projected_solid_angle():
    # ∫ cos²θ · cosθ dω over the hemisphere = π/2; patch means times Λ must add up to it
    theta, _, weights = FULL.quadrature(4, 4)
    integral = FULL.projected_solid_angle @ (weights * np.cos(theta) ** 2).sum(axis=1)
    assert integral == pytest.approx(np.pi / 2, rel=2e-4)


@pytest.mark.parametrize("bounds, n_phi", [((0, 5, 90), (1, 8, 8)), ((0, 50, 40), (1, 8)), ((0, 45, 90), (2, 8))])
def test_invalid_bases_are_rejected(bounds, n_phi):
    with pytest.raises(ValueError):
        KlemsBasis("LBNL/Klems Test", tuple(range(len(n_phi))), bounds, n_phi)


@pytest.mark.parametrize("g", [0.3, 0.9, 0.99, 0.999])
def test_peak_quadrature_integrates_a_narrow_lobe_over_the_cap(g):
    """Ring rule on the polar cap against the 1-D integral 2π ∫ p(μ) μ dμ of an HG lobe about the normal."""
    from scipy.integrate import quad

    from sim.hg import hg

    theta, _, weights = FULL.peak_quadrature(16)
    mu_min = np.cos(np.radians(5.0))
    exact = 2 * np.pi * quad(lambda mu: float(hg(mu, g)) * mu, mu_min, 1.0, points=[1 - (1 - g) ** 2], limit=200)[0]
    ring = FULL.projected_solid_angle[0] * np.sum(weights[0] * hg(np.cos(theta[0]), g))
    regular_theta, _, regular_w = FULL.quadrature(4, 4)
    regular = FULL.projected_solid_angle[0] * np.sum(regular_w[0] * hg(np.cos(regular_theta[0]), g))
    assert ring == pytest.approx(exact, rel=0.03)
    if g >= 0.99:  # where the even grid fails by far
        assert abs(regular / exact - 1) > 0.3


def test_peak_quadrature_weights_cover_each_patch():
    theta, phi, weights = FULL.peak_quadrature(9)
    assert np.allclose(weights.sum(axis=1), 1.0) and np.all(weights >= 0)
    inside = FULL.patch_index(np.degrees(theta), np.degrees(phi)) == np.arange(145)[:, None]
    # the outer rings' single nodes may fall just outside elongated patches; most weight stays inside
    assert np.median((weights * inside).sum(axis=1)) > 0.9 and (weights * inside).sum(axis=1).min() > 0.3
