"""The tracer's contracts: input checks, repeatable seeds, periodic wrapping, HG sampling."""

from __future__ import annotations

import numpy as np
import pytest

from tracer_tiles import crossed_cylinders, lumpy_tile
from weave.errors import InputError
from weave.frame import direction


@pytest.mark.parametrize("kwargs", [dict(sigma_t_per_mm=-1.0, albedo=0.5, g=0.0),
                                    dict(sigma_t_per_mm=float("inf"), albedo=0.5, g=0.0),
                                    dict(sigma_t_per_mm=1.0, albedo=1.2, g=0.0),
                                    dict(sigma_t_per_mm=1.0, albedo=0.5, g=1.0),
                                    dict(sigma_t_per_mm=1.0, albedo=0.5, g=-1.0)])
def test01_yarn_optics_rejects_out_of_range(kwargs):
    from sim.optics import YarnOptics

    with pytest.raises(InputError):
        YarnOptics(**kwargs)


@pytest.fixture(scope="module")
def scene(mi):
    from sim.optics import YarnOptics
    from sim.scene import build_scene

    o = YarnOptics(10.0, 0.9, 0.5)
    return build_scene(lumpy_tile(), {"warp": o, "weft": o})


def test02_build_scene_needs_optics_for_every_system(mi):
    from sim.optics import YarnOptics
    from sim.scene import build_scene

    with pytest.raises(InputError, match="warp"):
        build_scene(lumpy_tile(), {"weft": YarnOptics(1.0, 0.5, 0.0)})
    with pytest.raises(InputError, match="replicas"):
        build_scene(lumpy_tile(), {"weft": YarnOptics(1.0, 0.5, 0.0), "warp": YarnOptics(1.0, 0.5, 0.0)}, replicas=2)


@pytest.mark.parametrize("lights,cams,kw", [
    ([[0, 0, -1.0]], [[0, 0, -1.0]], {}),            # light on the back
    ([[0, 0, 2.0]], [[0, 0, -1.0]], {}),             # not a unit vector
    ([[0, 0, 1.0]], [[1.0, 0, 0]], {}),              # camera in the sample plane
    ([[0, 0, 1.0]], [[0, 0, -1.0]], {"estimator": "volpath"}),
    ([[0, 0, 1.0]], [[0, 0, -1.0]], {"photons_per_light": 1}),
])
def test03_trace_validates_its_inputs(scene, lights, cams, kw):
    from sim.tracer import trace

    args = dict(photons_per_light=16, seed=0) | kw
    with pytest.raises(InputError):
        trace(scene, lights, cams, **args)


def test04_same_seed_same_numbers_other_seed_independent(scene):
    from sim.tracer import trace

    L = direction([40, 60], [0, 90])
    C = direction(np.arange(10, 90, 8), 0.0, back=True)
    a = trace(scene, L, C, 4000, seed=5)
    b = trace(scene, L, C, 4000, seed=5)
    c = trace(scene, L, C, 4000, seed=6)
    np.testing.assert_array_equal(a.f_scattered, b.f_scattered)
    np.testing.assert_array_equal(a.R, b.R)
    assert a.segments == b.segments
    assert not np.array_equal(a.f_scattered, c.f_scattered)
    # A second seed differs from the first as the error bars say: mean z² ≈ 1 over 20 points
    z2 = ((a.f_scattered - c.f_scattered) / np.hypot(a.f_stderr, c.f_stderr)) ** 2
    assert 0.3 < z2.mean() < 2.5, z2


def test05_points_nudged_past_a_tile_edge_wrap_by_modulo(scene):
    import drjit as dr
    import mitsuba as mi

    from sim.periodic_geometry import PeriodicGeometry
    from sim.shadow import transmittance

    geo = PeriodicGeometry(scene)
    lx, ly = geo.period
    xs = np.array([-1e-7, -0.0, 1e-9, lx - 1e-7, lx, lx + 1e-7, 3.5 * lx, -2.5 * lx])
    p = geo.wrap(mi.Point3f(mi.Float(xs), mi.Float(xs * ly / lx), mi.Float(0.1 + 0 * xs)))
    x, y = p.x.numpy(), p.y.numpy()
    assert np.all((x >= 0) & (x <= lx) & (y >= 0) & (y <= ly)), (x, y)
    np.testing.assert_allclose(x[[6, 7]], [0.5 * lx, 0.5 * lx], atol=1e-6)
    # The same physical point inside weft 0 (which crosses x = 0), once on each side of the edge:
    # same optical depth, never negative
    d = dr.normalize(mi.Vector3f(-0.6, 0.2, 0.5))
    q = mi.Point3f(mi.Float([-1e-6, lx - 1e-6]), mi.Float([0.25, 0.25]), mi.Float([0.1, 0.1]))
    tr, _ = transmittance(geo, geo.wrap(q), d, mi.UInt32(0), mi.Bool(True))
    tr = tr.numpy()
    assert np.all((tr > 0) & (tr <= 1))
    assert tr[0] == pytest.approx(tr[1], rel=1e-4)


@pytest.mark.parametrize("g", [0.0, 1e-4, 0.5, -0.7, 0.99, -0.99])
def test06_hg_sampling_matches_its_density(mi, g):
    """Histogram of cos θ of sampled directions vs the HG CDF (chi-square), and ⟨cos θ⟩ = g."""
    import drjit as dr
    from scipy import stats

    from sim.phase import hg_eval, hg_sample

    n = 400_000
    rng = np.random.default_rng(7)
    u1, u2 = rng.random(n).astype(np.float32), rng.random(n).astype(np.float32)
    d_in = dr.normalize(mi.Vector3f(0.3, -0.4, 0.866))
    d = hg_sample(d_in, mi.Float(g), mi.Float(u1), mi.Float(u2))
    mu = dr.dot(d, d_in).numpy().astype(float)
    assert np.all(np.abs(mu) <= 1 + 1e-6)
    assert abs(mu.mean() - g) < 4 * mu.std() / np.sqrt(n) + 1e-4

    def cdf(m):  # closed form of ∫_{-1}^{m} 2π p(μ) dμ
        if abs(g) < 1e-6:
            return (m + 1) / 2
        return (1 - g * g) / (2 * g) * (1 / np.sqrt(1 + g * g - 2 * g * m) - 1 / (1 + g))

    edges = np.unique(np.concatenate([np.linspace(-1, 1, 21), 1 - np.geomspace(1e-4, 0.1, 10)]))
    expected = np.diff(cdf(edges)) * n
    observed = np.histogram(mu, bins=edges)[0]
    keep = expected > 20
    chi2 = ((observed[keep] - expected[keep]) ** 2 / expected[keep]).sum()
    assert stats.chi2.sf(chi2, keep.sum() - 1) > 1e-3, chi2
    # The density integrates to 1 over the sphere (float32 μ: 0.5 % at the g = 0.99 peak)
    m = np.linspace(-1, 1, 200_001)
    p = hg_eval(mi.Float(m.astype(np.float32)), mi.Float(g)).numpy()
    assert np.trapezoid(2 * np.pi * p, m) == pytest.approx(1.0, rel=5e-3 if abs(g) > 0.9 else 1e-4)


def test07_replica_count_does_not_change_the_answer(mi):
    """3×3 vs 5×5 tile copies: the same physics (periodic wrapping is exact)."""
    from sim.ballistic import ballistic_transmittance
    from sim.optics import YarnOptics
    from sim.scene import build_scene

    o = YarnOptics(3.0, 0.9, 0.5)
    L = direction([15.0, 40.0], [30.0, 300.0])
    tbs = [ballistic_transmittance(build_scene(crossed_cylinders(0.4, 1.0, 64), {"warp": o, "weft": o},
                                               replicas=k), L, rays_per_light=8192) for k in (3, 5)]
    np.testing.assert_allclose(tbs[0], tbs[1], rtol=1e-4)  # float32 surface offsets differ


def test08_photon_moments_equal_numpys_nan_moments_bit_for_bit():
    """The per-photon mean and standard error: numpy's nanmean / nanstd numbers, with and without NaN
    (a NaN is not a sample), along either axis."""
    import warnings

    from sim.tracer import _mean_err

    rng = np.random.default_rng(8)
    for shape, axis in (((4096, 12), 0), ((12, 4096), 1), ((3, 7), 0)):
        x = rng.exponential(0.3, shape) * (rng.random(shape) < 0.4)
        for values in (x, np.where(rng.random(shape) < 0.1, np.nan, x)):
            n = np.sum(~np.isnan(values), axis=axis)
            with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # a column of one sample has no spread
                mean, err = _mean_err(values, axis)
                assert np.array_equal(mean, np.nanmean(values, axis=axis), equal_nan=True)
                assert np.array_equal(err, np.nanstd(values, axis=axis, ddof=1) / np.sqrt(n), equal_nan=True)
