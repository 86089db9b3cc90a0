"""The tracer on a homogeneous slab against adding–doubling (iadpython, index-matched).

Monte Carlo: fixed seeds; each comparison within 3 standard errors (and 0.003 for the
totals). The grid at 250 000 photons and the angular distributions are the validate tier (make
validate); test00 checks three of the grid's slabs at 20 000 photons in the fast tier. Adding–doubling: 16 quadrature angles, boundaries matched (n = 1); for
oblique incidence the quadrature is built to contain cos θ_i and the matrices are
taken from ``simple_layer_matrices`` directly (``Sample.rt`` handles only normal
incidence). Its matrices relate to the azimuth-averaged radiance factor by
f(ν_i ← ν_j) = R_ij / π (total reflectance = Σ_i 2 ν_i w_i R_ij).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

pytest.importorskip("iadpython")

from tracer_checks import adding_doubling  # noqa: E402  (after the skip: it needs iadpython)

GRID = list(itertools.product((0.3, 0.9, 0.99), (0.0, 0.5, 0.9), (0.5, 2.0, 8.0), (0.0, 60.0)))
#: The fast tier's slabs: thin and thick, isotropic and forward, normal and oblique (the grid's corners).
FEW = [(0.3, 0.0, 0.5, 60.0), (0.9, 0.5, 2.0, 0.0), (0.99, 0.9, 8.0, 60.0)]


@pytest.mark.parametrize("albedo,g,tau,incidence", FEW)
def test00_a_few_slabs_match_adding_doubling_within_3_standard_errors(mi, albedo, g, tau, incidence):
    """The fast tier's check of the grid below at 20 000 photons: R and T within 3 of their
    standard errors of adding-doubling (1e-4 for its quadrature), energy kept in expectation, the
    sampled unscattered fraction a binomial estimate of the exact one. 3σ is 2.3-3.8 % of R and
    0.6-2.0 % of T here (seed 3: within 1.4σ): a bias of 4 % in R or 2 % in T fails."""
    from sim.slab import run_slab

    res = run_slab(tau, albedo, g, incidence, photons=20_000, seed=3)
    *_, R_ad, T_ad = adding_doubling(albedo, tau, g, incidence)
    for name, mc, ad, err in (("R", res["R"], R_ad, res["R_stderr"]), ("T", res["T"], T_ad, res["T_stderr"])):
        assert abs(mc - ad) <= 3 * err + 1e-4, f"{name}: MC {mc:.5f} ± {err:.5f} vs AD {ad:.5f}"
    total = res["R"] + res["T_scattered"] + res["T_b_sampled"] + res["A"]
    assert abs(total - 1.0) <= 4 * np.sqrt(res["R_stderr"] ** 2 + res["T_stderr"] ** 2 + res["A_stderr"] ** 2) + 1e-5
    exact = np.exp(-tau / np.cos(np.radians(incidence)))
    assert abs(res["T_b_sampled"] - exact) <= 4 * np.sqrt(exact * (1 - exact) / res["photons"]) + 1e-6


@pytest.fixture(scope="module")
def grid_results(mi):
    from sim.slab import run_slab

    # One kernel for the whole grid: the slab geometry is cached, the optics are data.
    return {cfg: run_slab(cfg[2], cfg[0], cfg[1], cfg[3], photons=250_000, seed=17 + k)
            for k, cfg in enumerate(GRID)}


@pytest.mark.validate
@pytest.mark.parametrize("albedo,g,tau,incidence", GRID)
def test01_total_R_T_match_adding_doubling(grid_results, albedo, g, tau, incidence):
    res = grid_results[(albedo, g, tau, incidence)]
    assert 0 <= res["R"] <= 1 and 0 <= res["T"] <= 1 and 0 <= res["A"] <= 1
    *_, R_ad, T_ad = adding_doubling(albedo, tau, g, incidence)
    for name, mc, ad, err in (("R", res["R"], R_ad, res["R_stderr"]), ("T", res["T"], T_ad, res["T_stderr"])):
        assert abs(mc - ad) <= 3 * err + 1e-4, f"{name}: MC {mc:.5f} ± {err:.5f} vs AD {ad:.5f}"
        assert abs(mc - ad) <= 0.003, f"{name}: MC {mc:.5f} vs AD {ad:.5f}"


@pytest.mark.validate
def test02_ballistic_is_exact_and_matches_sampled(grid_results):
    for (albedo, g, tau, inc), res in grid_results.items():
        exact = np.exp(-tau / np.cos(np.radians(inc)))
        assert res["T_b"] == pytest.approx(exact, rel=2e-4, abs=1e-7)
        n = res["photons"]
        sigma = np.sqrt(exact * (1 - exact) / n)
        assert abs(res["T_b_sampled"] - exact) <= 4 * sigma + 1e-6


@pytest.mark.validate
def test03_energy_in_expectation(grid_results):
    for res in grid_results.values():
        total = res["R"] + res["T_scattered"] + res["T_b_sampled"] + res["A"]
        err = np.sqrt(res["R_stderr"] ** 2 + res["T_stderr"] ** 2 + res["A_stderr"] ** 2)
        assert abs(total - 1.0) <= 4 * err + 1e-5


@pytest.mark.validate
@pytest.mark.parametrize("albedo,g,tau,incidence,n_az", [(0.9, 0.0, 2.0, 0.0, 1), (0.9, 0.5, 2.0, 0.0, 1),
                                                          (0.99, 0.5, 0.5, 60.0, 8)])
def test04_angular_distribution_matches_adding_doubling(mi, albedo, g, tau, incidence, n_az):
    from sim.slab import run_slab

    nu, j, R, T, *_ = adding_doubling(albedo, tau, g, incidence)
    keep = (nu > 0.2) & (np.arange(len(nu)) != j)  # not grazing; not the direct (diagonal) T entry
    polar = np.degrees(np.arccos(nu[keep]))
    res = run_slab(tau, albedo, g, incidence, photons=60_000 if n_az == 1 else 36_000, seed=5,
                   camera_polar_deg=polar, n_azimuth=n_az)
    for side, M in (("f_R", R), ("f_T", T)):
        ad = M[keep, j] / np.pi
        mc, err = np.asarray(res[side]), np.asarray(res[side + "_stderr"])
        assert np.all(err < 0.01 * mc), f"{side}: MC too noisy for a 3 % test: {err / mc}"
        assert np.all(np.abs(mc - ad) <= 0.03 * ad), (
            f"{side}: polar {polar.round(1)}\nMC {mc}\nAD {ad}")
