"""Models: HG limits, analytic gradients vs finite differences, integrals vs brute-force quadrature."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from sim.hg import hg, hg_derivatives, hg_inverse_cdf
from fit.lobes import lobe
from fit.models import MODEL_NAMES, get_model
from fit_helpers import sphere_grid
from sim.instrument import Instrument
from weave.errors import InputError
from weave.frame import direction

THETA = {
    "paper": [0.8, 0.5, 0.7, 0.9, 0.2, 0.85],
    "two-lobe": [0.3, 0.2, 0.5, 0.9],
    "two-lobe-path": [0.3, 0.2, 0.5, 0.9, 0.7],
    "two-lobe-aniso": [0.3, 0.2, 0.5, 0.9, 0.4],
    "two-lobe-streak": [0.3, 0.2, -0.4, 0.5, 0.9, 0.4, 0.1, 0.3, -0.2, 0.05, 0.15, 0.5, 0.5],
    "reflect-lobe": [0.2, 0.1, 0.6],
}


def _directions(n=60, side="T", seed=3, camera_elevation=(5.0, 89.0)):
    rng = np.random.default_rng(seed)
    inc = direction(rng.uniform(30, 85, n), rng.uniform(0, 360, n))
    out = direction(rng.uniform(*camera_elevation, n), rng.uniform(0, 360, n), back=(side == "T"))
    return inc, out


def test_hg_isotropic_and_normalised():
    mu = np.linspace(-1, 1, 11)
    assert np.allclose(hg(mu, 0.0), 1 / (4 * np.pi))
    x, w = np.polynomial.legendre.leggauss(400)
    for g in (-0.7, 0.3, 0.9):
        assert 2 * np.pi * np.sum(w * hg(x, g)) == pytest.approx(1.0, rel=1e-4)
        assert 2 * np.pi * np.sum(w * x * hg(x, g)) == pytest.approx(g, rel=1e-3)  # mean cosine is g


@pytest.mark.parametrize("g", [-0.999, -0.5, 0.0, 0.5, 0.999])
def test_hg_finite_at_extremes(g):
    mu = np.array([-1.0, -0.999999, 0.0, 0.999999, 1.0])
    p, dmu, dg = hg_derivatives(mu, g)
    assert np.all(np.isfinite(p)) and np.all(p > 0)
    assert np.all(np.isfinite(dmu)) and np.all(np.isfinite(dg))
    peak = hg(1.0, g)
    assert peak == pytest.approx((1 + g) / (4 * np.pi * (1 - g) ** 2), rel=1e-12)


def test_hg_inverse_cdf_matches_cdf():
    for g in (-0.6, 0.0, 0.4, 0.95):
        u = np.linspace(0.01, 0.99, 9)
        mu = hg_inverse_cdf(u, g)
        x, w = np.polynomial.legendre.leggauss(200)
        cdf = [2 * np.pi * np.sum(0.5 * (m + 1) * w * hg(0.5 * (m + 1) * (x + 1) - 1, g)) for m in mu]
        assert np.allclose(cdf, u, atol=2e-4)


@pytest.mark.parametrize("name", MODEL_NAMES)
@pytest.mark.parametrize("extreme", [False, True])
def test_jacobian_matches_finite_differences(name, extreme):
    model = get_model(name)
    theta = np.array(THETA[name], dtype=float)
    if extreme:  # a nearly specular lobe and a back-scattering one
        names = model.param_names
        for n, v in (("g_s", 0.99), ("g_d", -0.6), ("g_r", -0.5)):
            if n in names:
                theta[names.index(n)] = v
    inc, out = _directions(side=model.side)
    jac = model.jacobian(theta, inc, out)
    assert jac.shape == (len(inc), len(theta))
    numeric = np.empty_like(jac)
    for k in range(len(theta)):
        h = 1e-6 * max(1.0, abs(theta[k]))
        up, down = theta.copy(), theta.copy()
        up[k] += h
        down[k] -= h
        numeric[:, k] = (model.evaluate(up, inc, out) - model.evaluate(down, inc, out)) / (2 * h)
    scale = np.abs(numeric).max(axis=0) + 1e-12
    assert np.max(np.abs(jac - numeric) / scale) < 1e-5


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_value_alone_and_product_pairs_give_the_same_numbers(name):
    """Without the Jacobian, and on DirectionPairs.product (the Klems export's patch pairs, lobe frames
    per direction), a model's values equal those of the full evaluation on the repeated pairs, bit for bit."""
    from fit.direction_pairs import DirectionPairs

    model = get_model(name)
    theta = np.array(THETA[name], dtype=float)
    inc, _ = _directions(n=7, side=model.side, seed=5)
    _, out = _directions(n=40, side=model.side, seed=6, camera_elevation=(0.5, 89.5))
    inc[0] = [0.0, 0.0, 1.0]  # normal incidence: the lobe frame's fallback axis
    pairs = DirectionPairs(np.repeat(inc, len(out), axis=0), np.tile(out, (len(inc), 1)))
    full, _ = model.evaluate_geometry(theta, pairs, jacobian=True)
    alone, none = model.evaluate_geometry(theta, DirectionPairs.product(inc, out), jacobian=False)
    assert none is None and np.array_equal(alone, full)
    assert np.array_equal(model.evaluate(theta, pairs.incident, pairs.outgoing), full)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_hemispherical_matches_brute_force_quadrature(name):
    model = get_model(name)
    theta = np.array(THETA[name], dtype=float)
    inc, _ = _directions(n=3, side=model.side)
    dirs, w = sphere_grid(300, 600, hemisphere=-1.0 if model.side == "T" else 1.0)
    brute = [np.sum(model.evaluate(theta, np.repeat(i[None], len(dirs), 0), dirs) * w * np.abs(dirs[:, 2]))
             for i in inc]
    assert np.allclose(model.hemispherical(theta, inc), brute, rtol=2e-3)


@pytest.mark.parametrize("eta", [-1.0, 0.0, 0.7])
@pytest.mark.parametrize("g", [-0.4, 0.3, 0.8])
def test_stretched_lobe_keeps_energy(eta, g):
    """∫ lobe dω over the whole sphere stays 1 for any stretch (brute-force quadrature)."""
    dirs, w = sphere_grid(300, 600)
    axis = np.repeat(-direction(55.0, 20.0)[None], len(dirs), 0)
    value, _, _ = lobe(dirs, axis, g, eta if eta else None)
    assert np.sum(value * w) == pytest.approx(1.0, rel=2e-3)


def test_aniso_is_wider_along_weft_for_positive_eta():
    model = get_model("two-lobe-aniso")
    theta = np.array([0.01, 0.0, 0.5, 0.9, 0.5])
    inc = np.repeat(direction(90.0, 0.0)[None], 2, 0)  # normal incidence: s = -z
    out = np.stack([direction(80.0, 0.0, back=True), direction(80.0, 90.0, back=True)])  # 10° off along x, y
    f_x, f_y = model.evaluate(theta, inc, out)
    assert f_x > 1.5 * f_y


def test_hemispherical_warns_when_energy_is_created():
    model = get_model("two-lobe")
    with pytest.warns(RuntimeWarning, match="> 1"):
        model.hemispherical([2.0, 0.0, 2.0, 0.5], direction(60.0, 0.0)[None])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model.hemispherical([0.2, 0.0, 0.3, 0.5], direction(60.0, 0.0)[None])


def test_internal_coordinates_round_trip_and_stay_finite():
    rng = np.random.default_rng(0)
    for name in MODEL_NAMES:
        model = get_model(name)
        lo = np.array([p.internal_bounds[0] for p in model.parameters])
        hi = np.array([p.internal_bounds[1] for p in model.parameters])
        inc, out = _directions(side=model.side)
        for corner in (lo, hi, lo + rng.uniform(size=len(lo)) * (hi - lo)):
            theta = model.to_physical(corner)
            assert np.allclose(model.to_internal(theta), corner, rtol=1e-6, atol=1e-6)
            f, jac = model.evaluate_with_jacobian(theta, inc, out)
            assert np.all(np.isfinite(f)) and np.all(np.isfinite(jac))


def test_grazing_cameras_are_finite():
    model = get_model("two-lobe")
    inc, out = _directions(n=200, camera_elevation=(0.0, 0.5))
    f, jac = model.evaluate_with_jacobian([0.3, 0.2, 0.5, 0.999], inc, out)
    assert np.all(np.isfinite(f)) and np.all(f > 0) and np.all(np.isfinite(jac))


def test_ballistic_kernel_integrates_to_one_and_peak_to_t_b():
    axis = np.repeat(-direction(60.0, 30.0)[None], 1, 0)
    # fine grid in a 3° cap about the axis (local polar coordinates)
    a = np.radians(np.linspace(0, 3.0, 1500))
    phi = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    aa, pp = np.meshgrid(a, phi, indexing="ij")
    from fit.lobes import lobe_frame

    e1, e2 = lobe_frame(axis)
    dirs = (np.cos(aa)[..., None] * axis[0] + (np.sin(aa) * np.cos(pp))[..., None] * e1[0]
            + (np.sin(aa) * np.sin(pp))[..., None] * e2[0]).reshape(-1, 3)
    dw = (np.sin(aa) * (a[1] - a[0]) * (2 * np.pi / 360)).reshape(-1)
    instrument = Instrument()
    k = instrument.kernel(np.arccos(np.clip(dirs @ axis[0], -1.0, 1.0)))
    assert np.sum(k * dw) == pytest.approx(1.0, rel=5e-3)
    inc = np.repeat(-axis, len(dirs), 0)
    f = instrument.ballistic_peak_at(np.full(len(dirs), 0.07), inc, dirs)
    assert np.sum(f * np.abs(dirs[:, 2]) * dw) == pytest.approx(0.07, rel=5e-3)


def test_unknown_model_is_input_error():
    with pytest.raises(InputError, match="unknown model"):
        get_model("three-lobe")
