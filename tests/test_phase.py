"""The Henyey–Greenstein phase function: its numpy form (:mod:`sim.hg`) and its Dr.Jit form
(:mod:`sim.phase`) held to each other, to the sphere, to their samplers and to Mitsuba's own
``hg`` plugin, over backward, isotropic and forward g up to |g| = 0.999."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from helpers import REPO
from sim.hg import G_SMALL, hg, hg_derivatives, hg_inverse_cdf, inverse_cdf_small_g

G_GRID = (-0.999, -0.9, -0.3, -1e-4, 0.0, 1e-4, 0.3, 0.9, 0.999)
U32 = 2.0 ** -24  # float32 unit roundoff
U64 = 2.0 ** -53  # float64 unit roundoff
SAMPLES = 20_000  # per sampler and g: about 1 250 per bin
BINS = 16
ALPHA = 0.01  # family-wise false-alarm rate of the chi-square tests
SAMPLERS = ("numpy", "reciprocals", "divisions", "directions")
SIDAK = 1.0 - (1.0 - ALPHA) ** (1.0 / (len(SAMPLERS) * len(G_GRID)))  # per test
F32_MIN_BIN = 1e-5  # narrowest bin in 1 ∓ μ for float32 draws: ~170 float32 steps of μ near ±1


def f32(x: float) -> float:
    """x rounded to float32 (the g a float32 form actually sees)."""
    return float(np.float32(x))


def eval_tolerance(g: float, unit: float) -> float:
    """Relative bound on a form's rounding: a dozen roundings of d = 1 + g² − 2gμ (a
    sum of non-negative terms) and of d^{3/2}, plus 1 − g·g, which loses unit / (1 − g²)."""
    return (12.0 + 1.0 / (1.0 - g * g)) * unit


def panels(g: float, count: int = 120):
    """The peak's side s (μ = s at the peak), panel edges in x = 1 − sμ graded towards it, the
    panels' 8-point Gauss–Legendre nodes x and weights (each panel's ∫ · 2π dμ)."""
    side = 1.0 if g >= 0 else -1.0
    edges = np.concatenate([[0.0], np.geomspace(1e-12, 2.0, count)])
    t, w = np.polynomial.legendre.leggauss(8)
    half = 0.5 * np.diff(edges)[:, None]
    x = 0.5 * (edges[1:] + edges[:-1])[:, None] + half * t
    return side, edges, x, 2.0 * np.pi * half * w


def test01_the_numpy_form_does_not_start_drjit():
    """fit evaluates HG through sim.hg without loading Dr.Jit or Mitsuba (no LLVM start)."""
    code = "import sys, sim.hg, fit.lobes; print('drjit' in sys.modules or 'mitsuba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("divisions", [False, True], ids=["reciprocals", "divisions"])
@pytest.mark.parametrize("g", G_GRID)
def test02_the_drjit_form_matches_the_numpy_form(mi, g, divisions):
    """Over μ in [−1, 1] (uniform, and graded towards both ends), within :func:`eval_tolerance`
    in float32: per-lane g and reciprocals (the tracer), Python-float g and divisions (the
    render plugin); and on float64 numpy arrays (the tracer's combination) in float64."""
    from sim.phase import hg_eval, hg_from_distances

    ends = 1.0 - np.geomspace(1e-7, 1e-2, 200)
    mu = np.concatenate([np.linspace(-1.0, 1.0, 4001), ends, -ends]).astype(np.float32)
    g32 = f32(g)
    exact = hg(mu.astype(float), g32)
    if divisions:
        value = hg_from_distances(mi.Float(1.0 - mu), mi.Float(1.0 + mu), g32, divisions=True).numpy()
    else:
        value = hg_eval(mi.Float(mu), mi.Float(np.full(mu.size, g32, dtype=np.float32))).numpy()
    assert np.all(np.isfinite(value)) and np.all(value > 0)
    assert np.max(np.abs(value / exact - 1.0)) <= eval_tolerance(g32, U32)
    mu64 = np.linspace(-1.0, 1.0, 4001)
    assert np.max(np.abs(hg_eval(mu64, np.full(mu64.size, g)) / hg(mu64, g) - 1.0)) <= eval_tolerance(g, U64)


@pytest.mark.parametrize("g", G_GRID)
def test03_each_form_integrates_to_one_over_the_sphere(mi, g):
    """Composite Gauss–Legendre on panels graded towards the peak (its width (1 − |g|)² resolved):
    the numpy form to its bound plus μ's own rounding near the peak (d moves by up to
    2u / (1 − |g|)² there); the float32 form, fed 1 ∓ μ as float32 distances, to its bound."""
    from sim.phase import hg_from_distances

    side, _, x, w = panels(g)
    bound = eval_tolerance(g, U64) + 3 * U64 / (1 - abs(g)) ** 2
    assert np.sum(w * hg(side * (1.0 - x), g)) == pytest.approx(1.0, abs=bound)
    g32 = f32(g)
    x32 = x.astype(np.float32).ravel()
    near, far = mi.Float(x32), mi.Float(np.float32(2.0) - x32)  # 1 − sμ and 1 + sμ
    value = hg_from_distances(*((near, far) if side > 0 else (far, near)), mi.Float(g32)).numpy().reshape(x.shape)
    bound = eval_tolerance(g32, U32) + 4 * U32  # and the nodes rounded to float32
    assert np.sum(w * value) == pytest.approx(1.0, abs=bound)


def _draw(mi, sampler: str, g: float, u: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """μ drawn by one of the samplers (float64 result)."""
    import drjit as dr

    from sim import phase

    if sampler == "numpy":
        return hg_inverse_cdf(u, g)
    g32, u = f32(g), mi.Float(u.astype(np.float32))
    if sampler == "reciprocals":  # per-lane g, as in the tracer
        return phase.hg_inverse_cdf(u, mi.Float(np.full(len(u2), g32, dtype=np.float32))).numpy().astype(float)
    if sampler == "divisions":  # Python-float g, as in the render plugin
        return phase.hg_inverse_cdf(u, g32, divisions=True).numpy().astype(float)
    d_in = dr.normalize(mi.Vector3f(0.3, -0.4, 0.866))
    d = phase.hg_sample(d_in, mi.Float(g32), u, mi.Float(u2.astype(np.float32)))
    return dr.dot(d, d_in).numpy().astype(float)


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("g", G_GRID)
def test04_the_samplers_draw_the_density(mi, g, sampler):
    """Histogram of the drawn μ against the density's own probabilities (panels of
    :func:`panels` merged into about 16 bins of equal probability, float32 bins at least
    :data:`F32_MIN_BIN` wide): chi-square with a Šidák-corrected threshold over all the tests.
    Samplers: the numpy inverse CDF, the Dr.Jit one in both roundings, and the tracer's
    direction sampler (μ from the directions' dot product)."""
    rng = np.random.default_rng(11)
    u, u2 = rng.random(SAMPLES), rng.random(SAMPLES)
    mu = _draw(mi, sampler, g, u, u2)
    assert np.all(np.isfinite(mu)) and np.all(np.abs(mu) <= 1.0 + 1e-6)
    side, edges, x, w = panels(g)
    prob = np.sum(w * hg(side * (1.0 - x), g), axis=1)
    min_width = 0.0 if sampler == "numpy" else F32_MIN_BIN
    bins, expected, mass = [edges[0]], [], 0.0
    for right, p in zip(edges[1:], prob):
        mass += p
        if mass >= 1.0 / BINS and right - bins[-1] >= min_width:
            bins.append(right)
            expected.append(mass)
            mass = 0.0
    if mass > 0.0:  # the remainder joins the last bin
        bins[-1] = edges[-1]
        expected[-1] += mass
    observed = np.histogram(np.clip(1.0 - side * mu, 0.0, 2.0), bins=bins)[0]
    expected = SAMPLES * np.array(expected)
    chi2 = np.sum((observed - expected) ** 2 / expected)
    assert stats.chi2.sf(chi2, len(expected) - 1) > SIDAK, (chi2, observed, expected.round())


@pytest.mark.parametrize("g", [-0.9999, -0.999, 0.999, 0.9999])
def test05_no_nan_or_cancellation_as_g_nears_plus_or_minus_one(mi, g):
    """The peak and the opposite end against their closed forms, p(1) = (1 + g) / (4π (1 − g)²)
    and p(−1) = (1 − g) / (4π (1 + g)²): float64 to 1e-12, float32 to its bound (d written as
    1 + g² − 2gμ would cancel to 0 at the peak: no digit left in float32 at |g| = 0.9999); the
    derivatives finite; the inverse CDF finite, its ends within what its usual form loses there
    (1 − g·g, and for g < 0 at u = 1 also 1 − g + 2gu, cancel: up to about 10u / (1 − g²) in μ)."""
    from sim.phase import hg_eval
    from sim.phase import hg_inverse_cdf as hg_inverse_cdf_dr

    def closed(mu, g):
        return np.where(mu > 0, (1 + g) / (4 * np.pi * (1 - g) ** 2), (1 - g) / (4 * np.pi * (1 + g) ** 2))

    ends = np.array([1.0, -1.0])
    assert np.allclose(hg(ends, g), closed(ends, g), rtol=1e-12, atol=0)
    assert all(np.all(np.isfinite(a)) for a in hg_derivatives(ends, g))
    g32 = f32(g)
    value = hg_eval(mi.Float(ends.astype(np.float32)), mi.Float(g32)).numpy()
    assert np.allclose(value, closed(ends, g32), rtol=eval_tolerance(g32, U32), atol=0)
    u = np.array([0.0, 1e-7, 0.5, 1.0 - 6e-8, 1.0])
    ends = np.array([-1.0, 1.0])
    drawn = hg_inverse_cdf(u, g)
    assert np.all(np.isfinite(drawn)) and np.allclose(drawn[[0, -1]], ends, rtol=0, atol=16 * U64 / (1 - g * g))
    for divisions in (False, True):
        drawn = hg_inverse_cdf_dr(mi.Float(u.astype(np.float32)), g32, divisions=divisions).numpy()
        assert np.all(np.isfinite(drawn)) and np.allclose(drawn[[0, -1]], ends, rtol=0, atol=16 * U32 / (1 - g32 * g32))


def test06_the_small_g_inverse_cdf_is_the_usual_one_rearranged():
    """At |g| = G_SMALL, where the inverse CDF changes form, both forms agree to their float64
    rounding (the usual one loses about 3u/|g|); at g = 0 the small-g form is 2u − 1 exactly; its
    draws' mean cosine is g (Gauss–Legendre in u, 1e-13)."""
    u = np.linspace(0.0, 1.0, 1001)
    for g in (G_SMALL, -G_SMALL):
        t = (1 - g * g) / (1 - g + 2 * g * u)
        usual = (1 + g * g - t * t) / (2 * g)
        assert np.max(np.abs(inverse_cdf_small_g(u, g) - usual)) <= 4 * U64 / G_SMALL
    assert np.array_equal(inverse_cdf_small_g(u, 0.0), 2 * u - 1)
    nodes, weights = np.polynomial.legendre.leggauss(40)
    for g in (1e-6, -3e-3, 5e-3):
        mean = 0.5 * np.sum(weights * hg_inverse_cdf(0.5 * (nodes + 1), g))
        assert mean == pytest.approx(g, abs=1e-13)


@pytest.mark.parametrize("divisions", [False, True], ids=["reciprocals", "divisions"])
@pytest.mark.parametrize("g", G_GRID + (-G_SMALL, G_SMALL, -0.99 * G_SMALL, 0.99 * G_SMALL))
def test07_the_float32_inverse_cdf_is_the_float64_one_rounded(mi, g, divisions):
    """At the same float32 u, the Dr.Jit inverse CDF against the numpy one: below G_SMALL (the
    small-g form) within 4u; above it within what the usual form loses, 4u (1/|g| + 4/(1 − g²))
    (its (1 + g² − t²) / (2g) cancels as g → 0, ~3u/|g|; 1 − g², and for g < 0 1 − g + 2gu, as
    |g| → 1, up to ~12u/(1 − g²))."""
    from sim.phase import hg_inverse_cdf as hg_inverse_cdf_dr

    u = np.concatenate([np.random.default_rng(5).random(100_000), [0.0, 1e-7, 1.0 - 6e-8, 1.0]]).astype(np.float32)
    g32 = f32(g)
    drawn = hg_inverse_cdf_dr(mi.Float(u), g32 if divisions else mi.Float(np.full(u.size, g32, dtype=np.float32)),
                              divisions=divisions).numpy()
    small = abs(g32) < G_SMALL
    bound = 4 * U32 if small else 4 * U32 * (1 / abs(g32) + 4 / (1 - g32 * g32))
    assert np.max(np.abs(drawn - hg_inverse_cdf(u.astype(float), g32))) <= bound


@pytest.mark.parametrize("g", [-0.7, 0.3, 0.8])
def test08_it_is_mitsubas_hg(mi, g):
    """Mitsuba's ``hg`` plugin evaluates the cosine of ``wo`` against ``wi``, which points back
    towards where the light came from: its cosine is −μ, so its value at wo is p(μ = d_in·wo)
    with d_in = −wi. Tolerance: both in float32, Mitsuba's 1 + g² + 2g cos cancelling towards
    (1 − |g|)² at the peak (u (1 + g²) / (1 − |g|)²)."""
    import drjit as dr

    from sim.phase import hg_eval

    plugin = mi.load_dict({"type": "hg", "g": g})
    mu = np.array([-1.0, -0.3, 0.0, 0.6, 1.0])
    d_in = mi.Vector3f(0.0, 0.0, 1.0)
    wo = mi.Vector3f(mi.Float(np.sqrt(1.0 - mu * mu)), 0.0, mi.Float(mu))
    interaction = dr.zeros(mi.MediumInteraction3f, len(mu))
    interaction.wi = -d_in
    interaction.sh_frame = mi.Frame3f(-d_in)
    theirs, _ = plugin.eval_pdf(mi.PhaseFunctionContext(None), interaction, wo)
    ours = hg_eval(mi.Float(mu), mi.Float(g)).numpy()
    tolerance = eval_tolerance(g, U32) + 4 * U32 * (1 + g * g) / (1 - abs(g)) ** 2
    assert np.allclose(np.asarray(theirs).ravel(), ours, rtol=tolerance, atol=0)
    assert not np.allclose(np.asarray(theirs).ravel(), hg_eval(mi.Float(-mu), mi.Float(g)).numpy(), rtol=0.1)
