"""Physics of the Monte Carlo tracer on small stand-in tiles (tests/tracer_tiles.py).

Fixed seeds; Monte Carlo comparisons within a stated number of standard errors.
Every tally goes through :func:`tracer_checks.check_tally`: nothing negative, no
transmittance above 1, bookkeeping that closes. Reciprocity (transmission and reflection),
on the stand-in ``lumpy_tile`` and on the real twill, is tests/test_sim_weaves.py::test04.
"""

from __future__ import annotations

import numpy as np
import pytest

from tracer_checks import assert_hemispherical_agree, check_tally, z_scores
from tracer_tiles import box_layers, crossed_cylinders, lumpy_optics, lumpy_tile
from weave.frame import direction


def polar_dirs(polar_deg, azimuth_deg=0.0, back=False):
    """Unit vectors at polar angles from +z (or -z) and an azimuth, degrees."""
    th, ph = np.radians(np.atleast_1d(polar_deg)), np.radians(azimuth_deg)
    z = np.cos(th) * (-1 if back else 1)
    return np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph) + 0 * th, z], axis=1)


@pytest.fixture(scope="module")
def optics():
    return lumpy_optics()


def test01_energy_exact_per_photon_with_survival(mi, optics):
    from sim.scene import build_scene
    from sim.tracer import trace

    scene = build_scene(lumpy_tile(), optics)
    L = direction([40, 70], [30, 200])
    C = direction([10, 50, 88], [0, 90, 180], back=[True, False, True])
    t = trace(scene, L, C, 20_000, seed=3, absorption="survival")
    check_tally(t, survival=True)
    w = trace(scene, L, C, 20_000, seed=4, absorption="weight")
    check_tally(w)
    # The two absorption modes estimate the same quantities
    assert_hemispherical_agree(t, w, 3.5)
    z = z_scores(t.f_scattered, t.f_stderr, w.f_scattered, w.f_stderr)
    assert np.all(np.abs(z) < 3.5), z


@pytest.mark.parametrize("azimuth", [0.0, 90.0])
def test03_ballistic_of_opaque_round_yarns_vs_crossed_cylinder_formula(mi, azimuth):
    """Crossed opaque cylinders: T_b = (1 − d/s)(1 − d/(s cos θ)) in a plane of incidence along one yarn set."""
    from sim.ballistic import ballistic_transmittance
    from sim.optics import YarnOptics
    from sim.scene import build_scene

    d, s = 0.4, 1.0
    opaque = YarnOptics(1e4, 0.5, 0.0)
    scene = build_scene(crossed_cylinders(d, s), {"warp": opaque, "weft": opaque})
    theta = np.array([0.0, 20.0, 40.0, 55.0, 65.0])
    tb = ballistic_transmittance(scene, polar_dirs(theta, azimuth), rays_per_light=65536)
    expected = (1 - d / s) * np.clip(1 - d / (s * np.cos(np.radians(theta))), 0, None)
    np.testing.assert_allclose(tb, expected, atol=2e-4)  # 256-gon sections, 1/N lattice


def test04_per_thread_override_and_very_open_fabric(mi):
    """Transparent weft, opaque warp by override: T_b = 1 − d/(s cos θ) for warp shadows alone."""
    from sim.ballistic import ballistic_transmittance
    from sim.optics import YarnOptics
    from sim.scene import build_scene
    from sim.tracer import trace

    d, s = 0.1, 1.0  # very open: 81 % open area
    clear, opaque = YarnOptics(0.0, 0.5, 0.0), YarnOptics(1e4, 0.9, 0.0)
    scene = build_scene(crossed_cylinders(d, s), {"warp": clear, "weft": clear}, per_thread={("warp", 0): opaque})
    theta = np.array([0.0, 50.0])
    L = polar_dirs(theta)
    tb = ballistic_transmittance(scene, L, rays_per_light=16384)
    np.testing.assert_allclose(tb, 1 - d / (s * np.cos(np.radians(theta))), atol=3e-4)
    t = trace(scene, L, direction([10, 45], [180, 180], back=True), 20_000, seed=2)
    check_tally(t)
    # The sampled unscattered fraction is a binomial estimate of the exact one
    assert np.all(np.abs(t.t_ballistic_sampled - tb) <= 4 * np.sqrt(tb * (1 - tb) / 20_000))


def test05_closed_fabric_is_a_slab(mi):
    """Box yarns 1 µm apart with one medium: a slab, T_b = e^(−τ/cos θ) and R, T as adding–doubling.

    Also exercises wrapping: the boxes are cut at the tile edges, the rays cross many copies."""
    iadpython = pytest.importorskip("iadpython")
    from sim.ballistic import ballistic_transmittance
    from sim.optics import YarnOptics
    from sim.scene import build_scene
    from sim.tracer import trace

    sigma, thickness, albedo, g = 5.0, 0.4, 0.9, 0.5
    o = YarnOptics(sigma, albedo, g)
    gap = 1e-3
    scene = build_scene(box_layers(gap), {"warp": o, "weft": o})
    L = polar_dirs([0.0, 60.0], 30.0)
    tb = ballistic_transmittance(scene, L, rays_per_light=4096)
    tau = sigma * thickness
    # Normal incidence, exactly: two layers of height 0.2 − gap, each open over gap / pitch of its width
    open_frac = gap / 0.5
    layer = (1 - open_frac) * np.exp(-sigma * (0.2 - gap)) + open_frac
    np.testing.assert_allclose(tb[0], layer ** 2, rtol=1e-3)
    assert np.exp(-tau / 0.5) < tb[1] < np.exp(-tau / 0.5) * 1.05
    t = trace(scene, L, polar_dirs([0.0], back=True), 60_000, seed=8)
    check_tally(t)
    for k, inc in enumerate((0.0, 60.0)):
        s = iadpython.Sample(a=albedo, b=tau, g=g, d=1, n=1, quad_pts=16)
        s.nu_0 = np.cos(np.radians(inc))
        s.update_quadrature()
        R, T = iadpython.simple_layer_matrices(s)
        j = int(np.argmin(np.abs(s.nu - s.nu_0)))
        assert abs(t.R[k] - (s.twonuw @ R)[j]) <= 3 * t.R_stderr[k]
        assert abs(t.T[k] + tb[k] - (s.twonuw @ T)[j]) <= 3 * t.T_stderr[k]
    # Closed and thick: only the 1 µm pinholes (area fraction 4e-6) pass, below the lattice's 1/N
    thick = scene.with_optics({"warp": YarnOptics(60.0, 0.9, 0.5), "weft": YarnOptics(60.0, 0.9, 0.5)})
    assert np.all(ballistic_transmittance(thick, L, rays_per_light=4096) < 1 / 4096)
    t = trace(thick, L, polar_dirs([0.0, 40.0], back=True), 20_000, seed=9)
    check_tally(t)
    assert np.all(t.t_ballistic_sampled < 5e-4) and np.all(t.T > 0)


def test06_nee_agrees_with_bin_counting_on_a_slab(mi):
    from sim.optics import YarnOptics
    from sim.slab import slab_scene
    from sim.tracer import trace

    scene = slab_scene(YarnOptics(1.0, 0.9, 0.3))
    L = polar_dirs([30.0])
    C = np.concatenate([polar_dirs([0.0, 35.0, 60.0], 180.0, back=True), polar_dirs([20.0, 50.0], 90.0)])
    nee = trace(scene, L, C, 20_000, seed=1)
    bins = trace(scene, L, C, 400_000, seed=2, estimator="bins", aperture_half_angle_deg=4.0)
    check_tally(nee)
    check_tally(bins)
    z = z_scores(nee.f_scattered, nee.f_stderr, bins.f_scattered, bins.f_stderr)
    assert np.all(np.abs(z) < 3.0), z
    # The point of NEE: far smaller errors from 20× fewer photons
    assert np.all(nee.f_stderr < 0.5 * bins.f_stderr)


@pytest.mark.parametrize("g", [0.99, -0.99])
def test07_grazing_camera_and_strong_anisotropy(mi, g):
    """Camera at 10° elevation; g = ±0.99: finite, non-negative, energy closes; NEE = bin counting
    where the sweep is smooth (g = −0.99).

    At g = 0.99 next-event estimates away from the forward peak are heavy-tailed (a rare
    collision whose direction happens to point at the camera carries a phase value up
    to 1.6e3 sr⁻¹): their standard errors are then not trustworthy at 20 k photons,
    and a 3° bin smears the sub-degree forward peak (at g = −0.99 too: two near-backward
    scatterings), so only the invariants and the peak's own resolution are checked there.
    """
    from sim.optics import YarnOptics
    from sim.scene import build_scene
    from sim.tracer import trace

    L = direction([40.0], [0.0])
    C = direction([10.0, 10.0, 40.0, 60.0], [180.0, 0.0, 180.0, 180.0], back=[True, False, True, True])
    o = YarnOptics(10.0, 0.95, g)
    scene = build_scene(lumpy_tile(), {"warp": o, "weft": o})
    nee = trace(scene, L, C, 20_000, seed=21)
    check_tally(nee)
    assert np.all(nee.f_scattered > 0)
    if g > 0:  # the forward peak (straight-through camera) is sharp and well resolved
        assert nee.f_stderr[0, 2] < 0.02 * nee.f_scattered[0, 2]
    else:
        bins = trace(scene, L, C, 200_000, seed=22, estimator="bins", aperture_half_angle_deg=3.0)
        check_tally(bins)
        # Not at the straight-through camera: two near-backward scatterings make a sharp forward peak there
        smooth = [0, 1, 3]
        z = (nee.f_scattered - bins.f_scattered)[:, smooth] / np.hypot(nee.f_stderr, bins.f_stderr)[:, smooth]
        assert np.all(np.abs(z) < 3.0), (nee.f_scattered, bins.f_scattered, z)


def vertical_chord_length(tile, xy) -> np.ndarray:
    """Length (mm) of the vertical line through each (x, y) inside the closed yarn meshes.

    Independent of the tracer: for a closed, outward-oriented mesh the inside length
    is Σ z over the up-facing triangles the line crosses minus Σ z over the
    down-facing ones (barycentric point-in-triangle tests in the xy-projection).
    """
    length = np.zeros(len(xy))
    px, py = xy[:, 0, None], xy[:, 1, None]
    for yarn in tile.yarns:
        a, b, c = (yarn.mesh.triangles[:, k] for k in range(3))
        det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
        keep = np.abs(det) > 1e-14  # vertical faces (caps, flanks) are never crossed
        a, b, c, det = a[keep], b[keep], c[keep], det[keep]
        l1 = ((b[:, 0] - px) * (c[:, 1] - py) - (c[:, 0] - px) * (b[:, 1] - py)) / det
        l2 = ((c[:, 0] - px) * (a[:, 1] - py) - (a[:, 0] - px) * (c[:, 1] - py)) / det
        l3 = 1 - l1 - l2
        z = l1 * a[:, 2] + l2 * b[:, 2] + l3 * c[:, 2]
        crossed = (l1 >= 0) & (l2 >= 0) & (l3 >= 0)
        length += np.sum(np.where(crossed, z * np.sign(det), 0.0), axis=1)
    return length


@pytest.mark.parametrize("interlacement", [[[1, 0], [0, 1]], [[1, 1, 0], [0, 1, 1], [1, 0, 1]]],
                         ids=["plain", "twill"])
def test08_media_tracked_through_real_closed_fabrics(mi, interlacement):
    """On weave.geometry tiles (closed: spacing = thickness), the optical depth of vertical rays
    is σ_t × the length inside yarns."""
    import drjit as dr

    from sim.optics import YarnOptics
    from sim.scene import build_scene
    from sim.periodic_geometry import PeriodicGeometry
    from sim.shadow import transmittance
    from weave.geometry import build_tile

    il = np.asarray(interlacement, dtype=bool)
    n = len(il)
    tile = build_tile(il, [0.4] * n, [0.4] * n, [0.4] * n, [0.4] * n)
    o = YarnOptics(1.0, 0.9, 0.0)
    geo = PeriodicGeometry(build_scene(tile, {"warp": o, "weft": o}))
    xy = np.random.default_rng(0).random((300, 2)) * tile.period
    p = mi.Point3f(mi.Float(xy[:, 0]), mi.Float(xy[:, 1]), geo.z_top)
    tr, _ = transmittance(geo, p, dr.normalize(mi.Vector3f(0, 0, -1)), mi.UInt32(geo.empty), mi.Bool(True))
    tau = -np.log(tr.numpy())
    np.testing.assert_allclose(tau, vertical_chord_length(tile, xy), atol=1e-3)
