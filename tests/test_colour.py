"""Colour -> per-channel albedo (:mod:`sim.colour`): the inversion, its limits, adding-doubling.

Independent references: adding-doubling (iadpython) for the reflectance of an optically thick
slab under diffuse light, the exact limits a = 0 and a = 1, and the project's own Monte Carlo
slab (:func:`sim.slab.run_slab`) for one channel.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.colour import albedo_for_reflectance, channel_albedos, srgb_to_linear, thick_layer_reflectance
from weave.errors import InputError


@pytest.mark.parametrize("g", [-0.3, 0.0, 0.5, 0.7, 0.9])
def test01_inversion_round_trips(g):
    """albedo -> R∞ -> albedo over [0, 1] to 1e-9, and R∞ -> albedo -> R∞ likewise."""
    a = np.linspace(0.0, 1.0, 201)
    np.testing.assert_allclose(albedo_for_reflectance(thick_layer_reflectance(a, g), g), a, atol=1e-9)
    r = np.linspace(0.0, 1.0, 201)
    np.testing.assert_allclose(thick_layer_reflectance(albedo_for_reflectance(r, g), g), r, atol=1e-9)


def test02_limits_and_monotone():
    """No scattering reflects nothing, no absorption reflects everything (a thick layer), monotone between."""
    for g in (0.0, 0.7):
        assert thick_layer_reflectance(0.0, g) == pytest.approx(0.0, abs=1e-12)
        assert thick_layer_reflectance(1.0, g) == pytest.approx(1.0, abs=1e-12)
        assert np.all(np.diff(thick_layer_reflectance(np.linspace(0, 1, 500), g)) > 0)
    # weak absorption: R∞ ≈ 1 − 2.17 s (the formula's slope at s = 0; diffusion theory gives 4/√3 ≈ 2.31)
    s = 1e-4
    assert thick_layer_reflectance(1.0 - s * s, 0.0) == pytest.approx(1.0 - (1.0 + 0.139 + 1.17) * s, abs=1e-7)


@pytest.mark.parametrize("g", [0.0, 0.5, 0.7, 0.9])
def test03_reflectance_matches_adding_doubling(g):
    """R∞ against iadpython's diffuse-incidence reflectance of a slab of optical depth 10⁴ (n = 1):
    within 0.0025 for a in [0.3, 0.99] (measured: at most 0.0021, at g = 0, a = 0.6: 1 %)."""
    iadpython = pytest.importorskip("iadpython")
    for a in (0.3, 0.6, 0.8, 0.9, 0.95, 0.99):
        sample = iadpython.Sample(a=a, b=1e4, g=g, d=1, n=1, n_above=1, n_below=1, quad_pts=16)
        _, _, uru, _ = sample.rt()
        assert thick_layer_reflectance(a, g) == pytest.approx(float(uru), abs=2.5e-3), (a, g)


def test04_channel_albedos_white_black_and_order():
    """White keeps the undyed albedo exactly, black gets 0, and brighter channels get larger albedos."""
    a = channel_albedos([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0], [0.9, 0.5, 0.1]], 0.9, 0.7)
    assert a[0].tolist() == [0.9, 0.9, 0.9]
    assert a[1].tolist() == [0.0, 0.0, 0.0]
    assert a[2, 0] > a[2, 1] > a[2, 2] > 0
    # the colour is the reflectance relative to white's, in linear light
    white = thick_layer_reflectance(0.9, 0.7)
    np.testing.assert_allclose(thick_layer_reflectance(a[2], 0.7), srgb_to_linear([0.9, 0.5, 0.1]) * white, rtol=1e-9)


def test05_bad_colours_are_input_errors():
    with pytest.raises(InputError, match="colours"):
        channel_albedos([0.5, 0.5, 0.5], 0.9, 0.7)
    with pytest.raises(InputError, match="reflectance"):
        albedo_for_reflectance(1.5, 0.0)


@pytest.mark.parametrize("reflectance,g", [(0.277, 0.7), (0.19, 0.0)])
def test06_the_project_slab_reflects_the_colour_its_inverted_albedo_was_made_for(mi, reflectance, g):
    """Invert a reflectance to an albedo, trace a slab of optical depth 50 at it (:func:`sim.slab.run_slab`,
    6 Gauss–Legendre incidences, 20 000 photons each) and integrate to the diffuse reflectance
    2 ∫ R(μ) μ dμ: the reflectance comes back within the formula's error (0.0025) plus 3 standard errors."""
    from sim.slab import run_slab

    albedo = float(albedo_for_reflectance(reflectance, g))
    x, w = np.polynomial.legendre.leggauss(6)
    mu, w = 0.5 * (x + 1.0), 0.5 * w
    runs = [run_slab(50.0, albedo, g, float(np.degrees(np.arccos(m))), photons=20000, seed=1) for m in mu]
    diffuse = 2.0 * np.sum(w * mu * np.array([r["R"] for r in runs]))
    error = 2.0 * np.sqrt(np.sum((w * mu * np.array([r["R_stderr"] for r in runs])) ** 2))
    assert abs(diffuse - reflectance) < 2.5e-3 + 3.0 * error, (albedo, diffuse, error)
