"""SGGX fibre axes that follow the crimp (``fibre_crimp="on"``): the axis at a point is the yarn
centreline's tangent there, turned by the twist (:func:`sim.optics.crimped_axis`), so σ_t(ω, x)
varies along a straight segment, and the tracer samples flights by delta tracking against the
majorant σ_t, shadow rays' transmittance by ratio tracking and the exact T_b by a midpoint
quadrature (:meth:`sim.periodic_geometry.PeriodicGeometry.quadrature_depth`).

The references are independent of the kernels: the mesh's own centreline (test01), the fixed-axis
tracer on a flat yarn (test02), exp(−∫σ_t) integrated by numpy on a fine grid from the slope function
itself (tests 03, 04), energy conservation at albedo 1 (test05) and separate beams (test06).
"""

from __future__ import annotations

import numpy as np
import pytest

from tracer_checks import same_transport_z, shared_against_separate_z, white_furnace_z
from tracer_tiles import lumpy_tile
from weave.frame import direction  # (elevation above the cloth plane, azimuth)

#: The slab's synthetic crimp: slope AMPLITUDE · sin(2π s / period) along the weft (x).
AMPLITUDE = 1.2
DENSITY, ROUGHNESS = 2.0, 0.3
#: |z| limit of a single comparison.
Z_ONE = 3.0
#: |z| limit over the 6 R and T numbers of test02 and the 16 of test06 (Šidák 0.5 % over 16).
Z_MANY = 3.4


def crimp_optics(crimp="on", albedo=0.9, sigma_t=DENSITY, roughness=ROUGHNESS, twist=0.0):
    from sim.optics import YarnOptics

    return YarnOptics(sigma_t, albedo, 0.0, "sggx", roughness, twist, crimp)


def crimped_slab(mi, optics, amplitude=AMPLITUDE):
    """The 1 mm slab of sim.slab (one weft yarn, period 4 mm) with a sinusoidal centreline slope."""
    from sim.scene import build_scene
    from sim.slab import PERIOD_MM, slab_tile

    tile = slab_tile(1.0)
    tile.yarns[0].slope = lambda s: amplitude * np.sin(2.0 * np.pi * np.asarray(s) / PERIOD_MM)
    return build_scene(tile, {"weft": optics, "warp": optics})


def sigma_along(x0, d, t, amplitude=AMPLITUDE, density=DENSITY, roughness=ROUGHNESS, slope_shift=0.0):
    """σ_t(d, x0 + t d) in numpy from the slope function itself (weft axis x, twist 0), with the slope
    raised by ``slope_shift``."""
    from sim.slab import PERIOD_MM

    s = x0[0] + d[0] * np.asarray(t)
    slope = amplitude * np.sin(2.0 * np.pi * s / PERIOD_MM) + slope_shift
    axis = np.stack([np.ones_like(slope), np.zeros_like(slope), slope], axis=-1)
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    return density * np.sqrt(1.0 - (1.0 - roughness ** 2) * (axis @ d) ** 2)


def depth_along(x0, d, t, n=200_001):
    """∫₀^t σ_t along the ray, by the trapezoid rule on ``n`` points (error far below 1e-8 here)."""
    grid = np.linspace(0.0, t, n)
    values = sigma_along(x0, d, grid)
    return np.concatenate([[0.0], np.cumsum(0.5 * (values[1:] + values[:-1]) * np.diff(grid))]), grid


def test01_slope_is_the_mesh_centrelines_derivative():
    """A built tile's yarns carry the slope of the centreline the meshes were swept along: its
    integral between two mesh stations (trapezoid on 2001 points) is the difference of the mesh
    section centres' heights there, to 1e-6 mm on a crimped 2 × 2 tile (slopes up to 1.2); the
    uncrimped tile's slope is 0."""
    from weave.geometry import TileOptions, build_tile

    weave = np.array([[True, False], [False, True]])
    for crimp in (True, False):
        tile = build_tile(weave, [0.3] * 2, [0.5] * 2, [0.3] * 2, [0.5] * 2, TileOptions(crimp=crimp))
        for yarn in tile.yarns:
            v = yarn.mesh.vertices
            along = 1 if yarn.system == "warp" else 0
            stations = np.unique(np.round(v[:, along], 9))
            centre = np.array([0.5 * (v[np.abs(v[:, along] - s) < 1e-9, 2].max()
                                      + v[np.abs(v[:, along] - s) < 1e-9, 2].min()) for s in stations])
            rise = [np.trapezoid(yarn.slope(np.linspace(a, b, 2001)), np.linspace(a, b, 2001))
                    for a, b in zip(stations[:-1], stations[1:])]
            np.testing.assert_allclose(rise, np.diff(centre), atol=1e-6)
            if not crimp:
                assert np.all(yarn.slope(stations) == 0.0)
            else:
                assert np.max(np.abs(yarn.slope(stations))) > 0.5


def test02_flat_yarns_trace_as_fixed_axes(mi):
    """With crimp on and slope 0 (the stand-in tile's straight yarns carry no slope) the axis is the
    fixed one: the quadrature's T_b equals the closed form to 1e-5 (float32 sums of equal steps), and
    delta tracking's R and T (another random stream) agree with the fixed-axis flights within
    3.4 combined standard errors (2 lights × R, T; separate and shared). Power: with the slab's
    crimp (slope amplitude 1.2) T_b moves by 20 % (asserted: > 5 %)."""
    from sim.ballistic import ballistic_transmittance
    from sim.optics import YarnOptics
    from sim.scene import build_scene

    hg = YarnOptics(8.0, 0.9, 0.6)
    lights = direction([65.0, 20.0], [0.0, 325.0])
    cams = direction([20.0, 60.0], [0.0, 120.0], back=True)
    scenes = {crimp: build_scene(lumpy_tile(), {"warp": hg, "weft": crimp_optics(crimp, sigma_t=12.0, twist=-35.0)})
              for crimp in ("off", "on")}
    assert scenes["off"].fibre_crimp is None and scenes["on"].fibre_crimp is not None
    t_b = {c: ballistic_transmittance(s, lights, rays_per_light=256) for c, s in scenes.items()}
    np.testing.assert_allclose(t_b["on"], t_b["off"], rtol=1e-5)
    z = same_transport_z(scenes["off"], scenes["on"], lights, cams, 8000, (11, 12))
    assert np.all(np.abs(z) < Z_MANY), z
    slab = {c: ballistic_transmittance(crimped_slab(mi, crimp_optics(c)), lights[:1], rays_per_light=64)
            for c in ("off", "on")}
    assert abs(slab["on"][0] / slab["off"][0] - 1.0) > 0.05, slab


def _first_collisions(mi, scene, x0, d, n, seed):
    """Distances from ``x0`` (above the slab) to the first collision of ``n`` flights along ``d``
    (inf: left unscattered), by the tracer's own flight kernel."""
    import drjit as dr

    from sim.periodic_geometry import PeriodicGeometry
    from sim.tracer import _flight, _rng

    geo = PeriodicGeometry(scene)
    p = mi.Point3f(dr.full(mi.Float, x0[0], n), dr.full(mi.Float, x0[1], n), dr.full(mi.Float, x0[2], n))
    v = mi.Vector3f(*(dr.full(mi.Float, float(c), n) for c in d))
    end, _, collide, *_ = _flight(geo, p, v, mi.UInt32(geo.empty), _rng(n, seed), mi.Bool(True))
    dr.eval(end, collide)
    t = (x0[2] - np.asarray(end.z.numpy(), dtype=float)) / -d[2]
    return np.where(collide.numpy(), t, np.inf)


def test03_delta_tracking_samples_the_varying_extinction(mi):
    """First-collision distances of flights through the crimped slab at 60° along the weft (σ_t from
    0.42 to 2 along the ray): the unscattered fraction is within 3 binomial standard errors of
    exp(−∫σ_t), and the collided distances pass a Kolmogorov–Smirnov test (p > 0.001, seed fixed)
    against the CDF (1 − exp(−∫₀^t σ_t)) / (1 − exp(−∫ over the slab)). Power: the same distances
    against the fixed axis' (slope 0) exponential give p < 1e-6 (asserted)."""
    from scipy import stats

    scene = crimped_slab(mi, crimp_optics())
    polar = np.radians(60.0)
    d = np.array([np.sin(polar), 0.0, -np.cos(polar)])
    x0 = np.array([0.7, 2.0, 0.0])  # where the flights enter the slab's top face (z = 0)
    lead = 2e-4 / np.cos(polar)       # they start this far before it, below the escape plane
    length = 1.0 / np.cos(polar)
    n = 20_000
    t = _first_collisions(mi, scene, x0 - d * lead, d, n, seed=21) - lead
    depth, grid = depth_along(x0, d, length)
    unscattered = np.exp(-depth[-1])
    assert abs(np.mean(np.isinf(t)) - unscattered) < Z_ONE * np.sqrt(unscattered * (1 - unscattered) / n)
    inside = t[np.isfinite(t)]
    cdf = lambda x: np.interp(x, grid, 1.0 - np.exp(-depth)) / (1.0 - unscattered)  # noqa: E731
    assert stats.kstest(inside, cdf).pvalue > 1e-3
    flat = DENSITY * np.sqrt(1.0 - (1.0 - ROUGHNESS ** 2) * d[0] ** 2)
    fixed = lambda x: (1.0 - np.exp(-flat * x)) / (1.0 - np.exp(-flat * length))  # noqa: E731
    assert stats.kstest(inside, fixed).pvalue < 1e-6


def test04_ratio_tracking_and_quadrature_transmittance(mi):
    """Transmittance from the slab's top along three directions: the midpoint quadrature (no random
    numbers) is within its stated bound t h² max|∂²σ_t/∂s²| / 24 (h the slope table's spacing, the
    curvature from the fine numpy grid), plus the table's interpolation error t max|∂σ_t/∂slope|
    h² max|slope''| / 8, of exp(−∫σ_t) on the fine grid, and ratio tracking's mean over 20 000 lanes
    within 3 standard errors of it."""
    import drjit as dr

    from sim.periodic_geometry import PeriodicGeometry
    from sim.shadow import transmittance
    from sim.slab import PERIOD_MM
    from sim.tracer import _rng

    scene = crimped_slab(mi, crimp_optics())
    geo = PeriodicGeometry(scene)
    n = 20_000
    for polar, azimuth in ((0.0, 0.0), (60.0, 0.0), (75.0, 180.0)):
        th, ph = np.radians(polar), np.radians(azimuth)
        d = np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), -np.cos(th)])
        x0 = np.array([1.3, 0.5, 0.0])
        length = 1.0 / np.cos(th)
        depth, grid = depth_along(x0, d, length)
        p = mi.Point3f(dr.full(mi.Float, x0[0], n), dr.full(mi.Float, x0[1], n), dr.full(mi.Float, -1e-4, n))
        v = mi.Vector3f(*(dr.full(mi.Float, float(c), n) for c in d))
        medium = dr.zeros(mi.UInt32, n)  # inside the slab's yarn (1e-4 mm below its top)
        quad, _ = transmittance(geo, p, v, medium, mi.Bool(True))
        ratio, _ = transmittance(geo, p, v, medium, mi.Bool(True), _rng(n, 31 + int(polar)))
        dr.eval(quad, ratio)
        start = 1e-4 / np.cos(th)  # the rays start that far along the path
        exact = np.exp(-(depth[-1] - np.interp(start, grid, depth)))
        # the midpoint rule's error, from σ_t's curvature along the yarn (along the ray it is d_x² times
        # that; 0 for a vertical ray), plus the slope table's linear interpolation's, h² max|slope''| / 8
        # times max|∂σ_t/∂slope| along the path
        h = geo.quadrature_step
        along_ray = np.max(np.abs(np.gradient(np.gradient(sigma_along(x0, d, grid), grid), grid)))
        midpoint = length * h ** 2 * (along_ray / d[0] ** 2 if d[0] != 0 else 0.0) / 24.0
        ds = 1e-4
        dsigma = np.max(np.abs(sigma_along(x0, d, grid, slope_shift=ds) - sigma_along(x0, d, grid))) / ds
        interpolation = length * dsigma * h ** 2 * AMPLITUDE * (2.0 * np.pi / PERIOD_MM) ** 2 / 8.0
        bound = midpoint + interpolation
        quad = quad.numpy().astype(float)
        np.testing.assert_allclose(quad, quad[0])
        assert abs(np.log(quad[0]) - np.log(exact)) <= bound + 1e-5, (polar, quad[0], exact, bound)
        r = ratio.numpy().astype(float)
        assert abs(r.mean() - exact) < Z_ONE * r.std(ddof=1) / np.sqrt(n), (polar, r.mean(), exact)


def test05_white_furnace(mi):
    """Albedo 1 conserves energy with crimped axes, on the slab and on a crimped 2 × 2 tile (both
    systems crimped, twist 20°). Separate lights: every photon ends in R, T or T_b with weight 1, so
    R + T + T_b = 1 to float rounding; shared lights: R + T = 1 − T_b (quadrature T_b) within 3
    standard errors, R's and T's added in quadrature."""
    from sim.scene import build_scene
    from weave.geometry import build_tile

    lights = direction([70.0, 35.0], [0.0, 200.0])
    cams = direction([10.0, 50.0], [0.0, 90.0], back=True)
    white = crimp_optics(albedo=1.0, sigma_t=6.0, twist=20.0)
    tile = build_tile(np.array([[True, False], [False, True]]), [0.3] * 2, [0.5] * 2, [0.3] * 2, [0.5] * 2)
    for scene in (crimped_slab(mi, crimp_optics(albedo=1.0)), build_scene(tile, {"warp": white, "weft": white})):
        z = white_furnace_z(scene, lights, cams, 6000, (41, 42), rays_per_light=1024)
        assert np.all(np.abs(z) < Z_ONE), z


def test06_shared_lights_agree_with_separate_on_a_crimped_tile(mi):
    """On a crimped 2 × 2 tile with crimped fibre weft and HG warp, the shared walks (each walk's own
    axis at x₁ in its densities and phase values) against separate beams: f (2 lights × 2 cameras
    each side), R and T, |z| < 3.4 on all 12. Power: with the yarn's fixed axis in the shared walks'
    phase values at x₁ instead of each walk's own, |z| reaches 9.4 (checked)."""
    from sim.optics import YarnOptics
    from sim.scene import build_scene
    from weave.geometry import build_tile

    tile = build_tile(np.array([[True, False], [False, True]]), [0.3] * 2, [0.5] * 2, [0.3] * 2, [0.5] * 2)
    scene = build_scene(tile, {"warp": YarnOptics(8.0, 0.9, 0.6), "weft": crimp_optics(sigma_t=10.0, twist=-30.0)})
    lights = direction([65.0, 25.0], [0.0, 10.0])
    cams = np.concatenate([direction([30.0], [180.0]), direction([20.0, 60.0], [0.0, 120.0], back=True)])
    z = shared_against_separate_z(scene, lights, cams, 8000, (51, 52))
    assert np.all(np.abs(z) < Z_MANY), z


def test07_the_key_reads_and_refuses():
    """``Weft Fibre Crimp = on`` reaches the optics; with ``hg`` (no fibres to turn: it would be
    ignored) it is refused in one line naming the key and its line, as ``Fibre Helix`` is; a word not
    in (off, on) is refused, naming it; an SGGX yarn with crimp off keeps the record it had before the
    key existed."""
    import dataclasses

    from helpers import SAMPLES, with_private

    from sim.optics import YarnOptics, optics_from_settings
    from weave.errors import InputError
    from weave.private_settings import WeaveSimSettings, YarnSettings, settings
    from weave.wif import read_wif
    from weave.yarn_schema import yarn_record

    plain = read_wif(SAMPLES / "plain.wif")
    with pytest.raises(InputError, match=r"Weft Fibre Crimp=on needs Weft Fibre Model = sggx, not 'hg'") as error:
        settings(with_private(plain, **{"Weft Fibre Crimp": "on"}))
    assert "line 900" in str(error.value) and "\n" not in str(error.value)
    with pytest.raises(InputError, match="Fibre Crimp=on needs"):
        YarnOptics(1.0, 0.9, 0.0, "hg", 1.0, 0.0, "on")
    assert settings(with_private(plain, **{"Weft Fibre Crimp": "off"})).weft.fibre_crimp == "off"
    with pytest.raises(InputError, match="Fibre Crimp"):
        YarnOptics(1.0, 0.9, 0.0, "sggx", 0.3, 0.0, "sometimes")
    record = yarn_record(dataclasses.asdict(YarnOptics(1.0, 0.9, 0.0, "sggx", 0.3, 0.0)))
    assert "fibre_crimp" not in record and record["fibre_model"] == "sggx"
    assert yarn_record(dataclasses.asdict(crimp_optics()))["fibre_crimp"] == "on"
    config = WeaveSimSettings(weft=YarnSettings(fibre_model="sggx", fibre_crimp="on"))
    assert optics_from_settings(config)["weft"].crimped and not optics_from_settings(config)["warp"].crimped


@pytest.mark.validate
def test08_crimped_phase_function_against_volpath(mi, monkeypatch):
    """The crimped slab (slope 1.2 sin(2π x / 4 mm), r 0.3, twist 30°, albedo 0.9, τ = 1, incidence 40°
    along the slope's azimuth), the angular part as tests/test_tracer_fibres.py test06 checks it: the
    tracer with σ_t = density in every direction (σ(ω) switched off: Mitsuba's homogeneous medium with
    an unflagged phase function has one σ_t) against volpath with Mitsuba's sggx evaluation of S(x) from a 256-voxel ``gridvolume``
    repeated along x (its S at the voxel centres from the slope function itself, interpolated
    linearly) and uniform directions, rays entering uniformly over a period: R and T + T_b within 3
    combined standard errors (z = 2.5 in R and 1.3 in T at these seeds, 0.3 and 0.3 at seeds 5 and
    6). Power (measured): the fixed axis (crimp off) against the same reference, z = 59 in R and −43
    in T. Volpath's heterogeneous media take σ_t(ω) only from a ``Microflake`` phase function's projected
    area at the point, which this reference does not use: tests 03 and 04 check the crimped σ_t(ω, x)
    against numpy."""
    import drjit as dr
    from test_tracer_fibres import mitsuba_slab, ours

    from sim.optics import crimped_axis, fibre_axis
    from sim.periodic_geometry import PeriodicGeometry
    from sim.sggx import fibre_matrix
    from sim.slab import PERIOD_MM

    twist = 30.0
    light = direction([50.0], [0.0])[0]  # incidence 40°
    s = (np.arange(256) + 0.5) * (PERIOD_MM / 256)
    slope = AMPLITUDE * np.sin(2.0 * np.pi * s / PERIOD_MM)
    S = fibre_matrix(crimped_axis(np.tile(fibre_axis("weft", twist), (len(s), 1)), slope), ROUGHNESS)
    mts = mitsuba_slab(mi, S, 1.0, 0.9, 1.0, light, 1_000_000, 3, uniform=True, period_mm=PERIOD_MM)
    monkeypatch.setattr(PeriodicGeometry, "extinction",
                        lambda self, medium, d, active, p=None: dr.gather(mi.Float, self.sigma_t, medium, active))
    optics = crimp_optics(sigma_t=1.0, twist=twist)
    monkeypatch.setattr("test_tracer_fibres.slab", lambda mi, o: crimped_slab(mi, o))
    ref = ours(mi, optics, light, 200_000, 4)
    for (a, ea), (b, eb) in zip(ref, mts):
        assert abs(a - b) < Z_ONE * np.hypot(ea, eb), (ref, mts)
