"""Validation of the virtual gonioreflectometer on REAL tiles, built from ``wif_samples/``.

Every tile here is ``weave.geometry.tile_from_draft(read_wif(sample))`` with the sample's
own optics (σ_t 6/mm, albedo 0.95, g 0.75), meshed at a coarser tolerance (10 µm) to keep
the suite fast. Monte Carlo comparisons use fixed seeds and a stated number of standard
errors; every tracer estimate passes the invariants of ``tracer_checks.check_tally``
(finite, non-negative, T <= 1, R + T + T_b + A = 1), every sweep the same checks on its
columns and hemispherical figures.

Symmetries used, reasoned out:

* **Plain weave, mirror y -> -y.** Picks sit at ``y_j = (j + 1/2) s``; a warp end's crimp
  is symmetric about each crossing and every section is symmetric about its own axis,
  so the tile is mirror-symmetric about the plane through a pick's centre, y -> s - y
  (y_0 = s/2). The mirror about y = 0 is that mirror followed by a shift of one pick
  (s = L_y / 2): the same cloth, shifted — not the same tile (a one-pick shift swaps over
  and under; a further one-end shift in x restores it). A beam covering the tile uniformly
  does not see shifts, so f(θ_L) = f(360° − θ_L) for cameras in the xz-plane (azimuth 0).
* **Reciprocity in transmission.** f(ω_i -> ω_o) with the light on the front and the
  camera on the back equals f(ω_o -> ω_i) with the light on the back; the tracer lights
  only the front, so the reverse run turns the tile upside down (z -> -z) and flips the
  directions' z (test04, also on the stand-in ``tracer_tiles.lumpy_tile``).
* **The 90°-rotated satin.** Turning the cloth by +90° about z, (x, y) -> (L - y, x), makes
  the old picks new warp ends (end n-1-p) and the old ends new picks (pick e), and what
  was warp on the face is now weft on the face: I'[e, n-1-p] = not I[p, e], i.e.
  ``I' = ~I[::-1].T``. (A bare transpose ``I.T`` would be a mirror across the diagonal
  turned upside down, not a rotation.) Its sweep obeys f'(ω_i, ω_o) = f(R⁻¹ω_i, R⁻¹ω_o):
  light azimuth 90° with camera azimuth 0° equals the original's light 0°, camera 270°
  — and at equal angles the two differ, because a warp-faced satin's floats run along y.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import SAMPLES
from tracer_checks import assert_hemispherical_agree, check_tally, z_scores
from tracer_tiles import lumpy_optics, lumpy_tile, mirrored_z
from weave.frame import direction

TOLERANCE_MM = 0.01  # coarse meshes: the symmetries and invariants do not depend on it
CAMERAS = np.arange(10.0, 90.0, 4.0)  # 20 camera elevations at azimuth 0 (half the OGM-3 arc)
Z_AGREE = 3.5  # |z| bound where estimates must agree (many points: 3.5 sigma)
Z_DIFFER = 6.0  # max |z| above which two estimates differ significantly


def sample_draft(name):
    from weave.wif import read_wif

    return read_wif(SAMPLES / f"{name}.wif")


def sample_optics(draft) -> dict:
    from sim.optics import optics_from_settings
    from weave.private_settings import settings

    return optics_from_settings(settings(draft))


def sample_tile(name):
    from weave.geometry import tile_from_draft

    draft = sample_draft(name)
    return tile_from_draft(draft, tolerance_mm=TOLERANCE_MM), sample_optics(draft)


def optical_depths(scene, xy, d) -> np.ndarray:
    """Optical depth along rays entering the cloth's top plane at ``xy`` (mm) along unit ``d`` (n, 3)."""
    import drjit as dr
    import mitsuba as mi

    from sim.periodic_geometry import PeriodicGeometry
    from sim.shadow import transmittance

    geo = PeriodicGeometry(scene)
    xy = np.mod(xy, scene.period)
    p = mi.Point3f(mi.Float(xy[:, 0]), mi.Float(xy[:, 1]), geo.z_top)
    v = mi.Vector3f(*(mi.Float(np.ascontiguousarray(d[:, k], dtype=np.float32)) for k in range(3)))
    tr, _ = transmittance(geo, p, dr.normalize(v), mi.UInt32(geo.empty), mi.Bool(True))
    return -np.log(np.maximum(tr.numpy().astype(float), 1e-300))


@pytest.fixture(scope="module")
def plain(mi):
    from sim.scene import build_scene

    tile, optics = sample_tile("plain")
    return tile, build_scene(tile, optics)


def test01_plain_tile_is_mirror_symmetric_about_a_pick_centre(plain):
    """Geometry first: optical depth along oblique rays is unchanged by y -> s - y (d_y -> -d_y);
    the mirror about y = 0 matches only after a further shift of one end in x."""
    tile, _ = plain
    from sim.optics import YarnOptics

    scene = plain[1].with_optics({"warp": YarnOptics(1.0, 0.9, 0.0), "weft": YarnOptics(1.0, 0.9, 0.0)})
    lx, ly = tile.period
    pick = ly / 2  # two picks of equal spacing s = L_y / 2
    rng = np.random.default_rng(5)
    n = 4000
    xy = rng.random((n, 2)) * tile.period
    d = -direction(rng.uniform(35, 85, n), rng.uniform(0, 360, n))  # into the cloth from the front
    flip_y = np.array([1.0, -1.0, 1.0])
    tau = optical_depths(scene, xy, d)
    about_pick = optical_depths(scene, np.stack([xy[:, 0], pick - xy[:, 1]], axis=1), d * flip_y)
    about_zero = optical_depths(scene, np.stack([xy[:, 0], -xy[:, 1]], axis=1), d * flip_y)
    shifted = optical_depths(scene, np.stack([xy[:, 0] + lx / 2, -xy[:, 1]], axis=1), d * flip_y)
    assert np.mean(tau > 0.05) > 0.5  # most rays cross yarn: the comparison has content
    # Equal up to the mesh tolerance (chords differ by ~2 x 10 µm x σ_t = 0.02), save grazing edge hits
    for mirrored in (about_pick, shifted):
        close = np.abs(mirrored - tau) < 0.03
        assert np.mean(close) > 0.98, np.mean(close)
        assert abs(np.mean(mirrored) - np.mean(tau)) < 2e-3 * np.mean(tau)
    # Without the shift, the mirror about y = 0 is a different tile (over and under swapped)
    assert np.mean(np.abs(about_zero - tau) < 0.03) < 0.7


def test02_plain_sweep_mirror_symmetry(plain):
    """f(φ_L, θ_L) = f(φ_L, 360° − θ_L) for cameras at azimuth 0, within the combined error bars
    of a real sweep; the same test tells azimuths 30° and 60° apart."""
    from sim.presets import Preset
    from sim.sweep import SweepOptions, simulate_sweep

    _, scene = plain
    az = np.array([30.0, 60.0, 120.0, 240.0, 300.0, 330.0])
    preset = Preset("mirror", "plain mirror pairs", np.array([50.0]), az, CAMERAS, np.array([0.0]))
    # 16 batches: a z-score from few batches' spread has heavy (Student-t) tails
    sweep = simulate_sweep(scene, preset, SweepOptions(photons=16 * 1024, batch_photons=1024, seed=4,
                                                       ballistic_rays=1024))
    f, e = sweep.side_block("bsstdf_scattered", "T"), sweep.side_block("stderr", "T")
    assert np.all(f > 0) and np.all(e > 0)
    col = {a: k for k, a in enumerate(az)}
    for a in (30.0, 60.0, 120.0):
        z = z_scores(f[col[a]], e[col[a]], f[col[360.0 - a]], e[col[360.0 - a]])
        assert np.all(np.abs(z) < Z_AGREE), (a, z)
    # Power: light azimuths 30° and 120° (towards and away from the camera arc) differ
    z = z_scores(f[col[30.0]], e[col[30.0]], f[col[120.0]], e[col[120.0]])
    assert np.max(np.abs(z)) > Z_DIFFER, z
    np.testing.assert_allclose(sweep.T, sweep.T_scattered + sweep.t_ballistic)
    for v in (sweep.R, sweep.T, sweep.A, sweep.t_ballistic):
        assert np.all((v >= 0) & (v <= 1))
    assert np.all(np.abs(sweep.R + sweep.T + sweep.A - 1) <= 4 * np.sqrt(
        sweep.R_stderr ** 2 + sweep.T_stderr ** 2 + sweep.A_stderr ** 2) + 1e-6)


def test03_straight_through_peak_where_spec_puts_it(plain):
    """θ_L = 180°: s lies on the camera arc (φ_C = φ_L, θ_C = 0), where bsstdf peaks; the
    instrument's ballistic part bsstdf − bsstdf_scattered is nonzero only there, with height
    T_b K(0) / cos θ_o, K(0) = 1 / (π β²) for equal 1° aperture and source. θ_L = 0°: no peak."""
    from sim.instrument import Instrument
    from sim.presets import Preset
    from sim.sweep import SweepOptions, simulate_sweep

    _, scene = plain
    cams = np.arange(10.0, 90.0, 2.0)  # the OGM-3 arc: 50° is on it
    preset = Preset("peak", "straight through", np.array([50.0]), np.array([0.0, 180.0]), cams, np.array([0.0]))
    sweep = simulate_sweep(scene, preset, SweepOptions(photons=4 * 256, seed=2))
    total, scat = sweep.side_block("bsstdf", "T"), sweep.side_block("bsstdf_scattered", "T")
    peak = total - scat
    assert np.all(scat > 0) and np.all(peak >= 0)
    on = int(np.flatnonzero(cams == 50.0)[0])
    assert int(np.argmax(total[1])) == on
    assert peak[1, on] > 10 * scat[1].max()  # a real, open plain weave: the peak towers over the scattered light
    others = np.delete(peak[1], on)
    assert np.all(np.abs(others) <= 1e-9 * peak[1, on]), others  # neighbours 2° away: on the kernel's edge, 0
    assert np.all(np.abs(peak[0]) <= 1e-9 * peak[1, on])
    k0 = 1.0 / (np.pi * np.radians(Instrument().source_radius_deg) ** 2)
    tb = sweep.t_ballistic[1]
    np.testing.assert_allclose(peak[1, on], tb * k0 / np.sin(np.radians(50.0)), rtol=1e-3)
    # The exact T_b against the photons' own unscattered fraction (binomial error)
    n = sweep.photons
    assert abs(sweep.t_ballistic_sampled[1] - tb) < 4 * np.sqrt(tb * (1 - tb) / n)


# Reciprocity cases: light directions (front), camera directions (back), photons per light,
# seeds of the forward, reversed and reflection runs
RECIPROCITY = {
    "lumpy_tile": (([35.0, 60.0, 75.0], [20.0, 135.0, 250.0]), ([45.0, 25.0, 70.0], [300.0, 80.0, 170.0]),
                   40_000, (11, 12, 13)),
    "twill_2x2": (([40.0, 55.0, 70.0], [20.0, 135.0, 250.0]), ([25.0, 50.0, 75.0], [300.0, 80.0, 170.0]),
                  30_000, (31, 32, 33)),
    "lumpy_tile_fibres": (([35.0, 60.0, 75.0], [20.0, 135.0, 250.0]), ([45.0, 25.0, 70.0], [300.0, 80.0, 170.0]),
                          40_000, (14, 15, 16)),
    "plain_surface": (([40.0, 55.0, 70.0], [20.0, 135.0, 250.0]), ([25.0, 50.0, 75.0], [300.0, 80.0, 170.0]),
                      30_000, (41, 42, 43)),
}
#: The yarns' dielectric surface of the ``*_surface`` cases (sim.optics.Surface: index, GGX roughness).
SURFACE = (1.5, 0.3)
Z_RECIPROCITY = 3.0


@pytest.mark.parametrize("name", ["lumpy_tile", "lumpy_tile_fibres",
                                  pytest.param("twill_2x2", marks=pytest.mark.validate),
                                  pytest.param("plain_surface", marks=pytest.mark.validate)])
def test04_reciprocity_in_transmission_and_reflection(mi, name):
    """f(ω_i -> ω_o) = f(ω_o -> ω_i): in transmission the reverse run lights the upside-down tile
    (module docstring), in reflection one run's 3 × 3 matrix equals its transpose. On the real
    twill and on the stand-in ``tracer_tiles.lumpy_tile`` (neither mirror- nor z-symmetric; warp
    and weft of unlike optics), so a reciprocity error cannot hide behind the twill's symmetries.

    Limit |z| < 3.0 on each of the 12 pairs (9 transmitted, 3 reflected). The seeds are fixed, so
    the outcome is deterministic; with 30-40 k photons the per-photon standard errors make z
    standard normal (measured over 4 seed sets per tile: max |z| of the 12 from 0.9 to 2.6). A
    violation of 3 standard errors fails (the old 3.5 of the twill's test let 3.4 through), while
    a correct tracer under other seeds passes all 12 with probability about 1 − 12 × 0.27 % = 97 %.
    Power: without the flip, light and camera swapped differ by about 80 standard errors.
    ``lumpy_tile_fibres``: the stand-in with SGGX fibre yarns (:func:`fibre_optics`), reciprocal
    because σ(wi) f(wi → wo) is symmetric though f alone is not (tests/test_sggx.py). Power there:
    with σ_t the same in every direction (the σ(ω) factor dropped, a transport that is not
    reciprocal) its pairs differ by up to 16 standard errors (checked).
    ``plain_surface``: plain.wif's yarns with a rough dielectric surface (:data:`SURFACE`), refracting
    and reflecting at every crossing (max |z| 1.09 transmitted, 1.04 reflected). Power there: with the
    outside's relative index used from inside too (1.5 for 1/1.5, a transport that is not reciprocal)
    the transmitted pairs differ by up to 15 standard errors (checked).
    """
    import functools

    from sim.optics import Surface
    from sim.scene import build_scene as bare_scene
    from sim.tracer import trace

    surface = name.endswith("_surface")
    build_scene = functools.partial(bare_scene, surface=Surface(*SURFACE)) if surface else bare_scene
    tile, optics = ((lumpy_tile(), fibre_optics(lumpy_optics()) if name.endswith("fibres") else lumpy_optics())
                    if name.startswith("lumpy_tile") else sample_tile(name.removesuffix("_surface")))
    (front_el, front_az), (back_el, back_az), photons, seeds = RECIPROCITY[name]
    front, back = direction(front_el, front_az), direction(back_el, back_az, back=True)
    flip = np.array([1.0, 1.0, -1.0])
    scene = build_scene(tile, optics)
    fwd = trace(scene, front, back, photons, seed=seeds[0])
    rev = trace(build_scene(mirrored_z(tile), optics), back * flip, front * flip, photons, seed=seeds[1])
    refl = trace(scene, front, front, photons, seed=seeds[2])
    for tally in (fwd, rev, refl):
        check_tally(tally)
    z = z_scores(fwd.f_scattered, fwd.f_stderr, rev.f_scattered.T, rev.f_stderr.T)
    assert np.all(np.abs(z) < Z_RECIPROCITY), f"z = {z}\n{fwd.f_scattered}\n{rev.f_scattered.T}"
    zr = z_scores(refl.f_scattered, refl.f_stderr, refl.f_scattered.T, refl.f_stderr.T)
    assert np.all(np.abs(zr) < Z_RECIPROCITY), zr
    # Power: the tile is not symmetric under swapping light and camera without the flip
    assert np.max(np.abs(z_scores(fwd.f_scattered, fwd.f_stderr, fwd.f_scattered.T, fwd.f_stderr.T))) > Z_DIFFER


def fibre_optics(optics):
    """``optics`` with SGGX fibre yarns: warp r 0.3 twisted 20°, weft r 0.5 twisted −35° (in-plane
    axes: the z-mirrored tile has the same ones)."""
    import dataclasses

    fibres = {"warp": (0.3, 20.0), "weft": (0.5, -35.0)}
    return {s: dataclasses.replace(o, fibre_model="sggx", fibre_roughness=fibres[s][0], twist_deg=fibres[s][1])
            for s, o in optics.items()}


def rotated_twin(draft):
    """The repeat of ``draft``, that repeat turned by +90° about z (module docstring) and their tile options."""
    from weave.geometry import TileInputs, draft_tile_inputs

    repeat, options = draft_tile_inputs(draft, tolerance_mm=TOLERANCE_MM)
    twin = TileInputs(interlacement=~np.asarray(repeat.interlacement, dtype=bool)[::-1].T,
                      warp_thickness_mm=np.asarray(repeat.weft_thickness_mm)[::-1],
                      warp_spacing_mm=np.asarray(repeat.weft_spacing_mm)[::-1],
                      weft_thickness_mm=np.asarray(repeat.warp_thickness_mm),
                      weft_spacing_mm=np.asarray(repeat.warp_spacing_mm))
    return repeat, twin, options


@pytest.mark.validate
def test05_satin_differs_from_its_90_degree_rotated_twin(mi):
    """satin_5 and its +90° twin: the twin's geometry is the rotated original (vertical chords),
    its sweep the rotated original's (light 90°, camera 0° = light 0°, camera 270°), and at the
    same angles (light 90°, camera 0°: the original's warp floats lie in the plane of incidence,
    the twin's weft floats across it) they differ.

    With the sample's own yarns (σ_t 6/mm: optical depth about 1.5 across a yarn) the two differ
    by a few per cent at most (measured at 40 k photons over 12 light azimuths at 40°: median
    relative difference 0.3-3.4 %, max |z| 1.1-3.8, not a robust signal), so this test makes the
    yarns denser (σ_t 20/mm), which brings out the float structure (max |z| 8-10).
    """
    import dataclasses

    from sim.optics import YarnOptics
    from sim.scene import build_scene
    from sim.tracer import trace
    from weave.geometry import build_tile

    draft = sample_draft("satin_5")
    optics = {s: dataclasses.replace(o, sigma_t_per_mm=20.0) for s, o in sample_optics(draft).items()}
    repeat, twin_repeat, options = rotated_twin(draft)
    tile, twin = build_tile(*repeat, options), build_tile(*twin_repeat, options)
    assert np.mean(repeat.interlacement) == pytest.approx(0.8)  # warp-faced
    assert np.mean(twin_repeat.interlacement) == pytest.approx(0.2)  # its twin shows weft floats along x
    scene, twin_scene = build_scene(tile, optics), build_scene(twin, optics)

    # Geometry: the twin at (L - y, x) is the original at (x, y)
    unit = {"warp": YarnOptics(1.0, 0.9, 0.0), "weft": YarnOptics(1.0, 0.9, 0.0)}
    xy = np.random.default_rng(9).random((3000, 2)) * tile.period
    down = np.tile([0.0, 0.0, -1.0], (len(xy), 1))
    tau = optical_depths(scene.with_optics(unit), xy, down)
    tau_twin = optical_depths(twin_scene.with_optics(unit), np.stack([twin.period[0] - xy[:, 1], xy[:, 0]], 1), down)
    assert np.mean(np.abs(tau_twin - tau) < 0.03) > 0.98

    n = len(CAMERAS)
    cams0 = direction(CAMERAS, 0.0, back=True)
    orig = trace(scene, direction([40.0, 40.0], [0.0, 90.0]),
                 np.concatenate([cams0, direction(CAMERAS, 270.0, back=True)]), 40_000, seed=51)
    rot = trace(twin_scene, direction([40.0], [90.0]), cams0, 40_000, seed=52)
    check_tally(orig)
    check_tally(rot)
    f, e = rot.f_scattered[0], rot.f_stderr[0]
    # Rotation covariance: the twin lit from 90° is the original lit from 0°, seen from 270°
    z = z_scores(f, e, orig.f_scattered[0, n:], orig.f_stderr[0, n:])
    assert np.all(np.abs(z) < Z_AGREE), z
    # ... and the hemispherical figures of the twin at 90° are the original's at 0°
    for name in ("R", "T", "A"):
        a, b = getattr(rot, name), getattr(orig, name)
        ea, eb = getattr(rot, name + "_stderr"), getattr(orig, name + "_stderr")
        assert abs(a[0] - b[0]) < Z_AGREE * np.hypot(ea[0], eb[0]), name
    # Same light and camera angles: the satin and its twin differ, significantly
    z = z_scores(f, e, orig.f_scattered[1, :n], orig.f_stderr[1, :n])
    assert np.max(np.abs(z)) > Z_DIFFER, z


@pytest.mark.parametrize("name", ["twill_2x2", "satin_5"])
def test06_energy_on_real_tiles(mi, name):
    """R + T + T_b + A = 1 per photon (survival mode) and in expectation (weights, Russian roulette);
    the exact T_b against the sampled one; nothing negative, T <= 1."""
    from sim.ballistic import ballistic_transmittance
    from sim.scene import build_scene
    from sim.tracer import trace

    tile, optics = sample_tile(name)
    scene = build_scene(tile, optics)
    light = direction([40.0, 70.0], [30.0, 200.0])
    cams = direction([10.0, 50.0, 88.0, 30.0], [0.0, 0.0, 0.0, 90.0], back=[True, True, True, False])
    survival = trace(scene, light, cams, 20_000, seed=61, absorption="survival")
    check_tally(survival, survival=True)
    weight = trace(scene, light, cams, 20_000, seed=62)
    check_tally(weight)
    assert_hemispherical_agree(survival, weight, Z_AGREE)
    tb = ballistic_transmittance(scene, light, rays_per_light=4096)
    assert np.all((tb >= 0) & (tb <= 1))
    assert np.all(np.abs(survival.t_ballistic_sampled - tb) <= 4 * np.sqrt(tb * (1 - tb) / 20_000) + 1e-4)
    assert np.all(weight.T + tb <= 1 + 1e-6)
