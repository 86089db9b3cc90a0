"""The yarns' coating (sim.optics.Coating): a thin clear film that mirrors light off the yarn surfaces.

Independent checks: the film's reflectance is Mitsuba's Fresnel term summed over the film's
internal reflections; the gloss lobe integrates to 1 over its hemisphere and its sampler draws its
density; a coated slab that only absorbs has R and T in closed form (the geometric series of
reflections between its two films; the lobe nearly a mirror); a coated scattering slab at normal
incidence is adding–doubling's slab between two glass slides of the film's index (iadpython, whose
slides are the same incoherent thin film); next-event estimation with the surface events agrees
with the bin-counting estimator, which counts every escape, and shared-light walks with separate
ones; with survival absorption every photon ends in exactly one of R, T, T_b and A; an uncoated
scene is the scene it was.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import SAMPLES, with_private
from weave.errors import InputError
from weave.wif import read_wif


def light_at(incidence_deg: float) -> np.ndarray:
    return np.array([[math.sin(math.radians(incidence_deg)), 0.0, math.cos(math.radians(incidence_deg))]])


def test01_the_film_reflects_fresnel_summed_over_its_internal_reflections(mi):
    from sim.optics import Coating, film_reflectance

    cos = np.linspace(0.0, 1.0, 41)
    for n in (1.2, 1.5, 2.4):
        f = mi.fresnel(mi.Float(cos), n)[0].numpy()  # one face, Mitsuba's own
        assert np.allclose(film_reflectance(cos, n), 2 * f / (1 + f), atol=2e-6)
        assert film_reflectance(1.0, n) == pytest.approx((n - 1) ** 2 / (n ** 2 + 1))
        assert film_reflectance(0.0, n) == pytest.approx(1.0)
    assert not Coating().present and Coating(1.5).present
    for bad in (0.9, 3.5, math.nan):
        with pytest.raises(InputError, match="Coating Index"):
            Coating(bad)
    for bad in (-0.1, 1.0):
        with pytest.raises(InputError, match="Coating Gloss"):
            Coating(1.5, bad)


@pytest.mark.parametrize("gloss", [0.0, 0.6, 0.95])
def test01b_the_gloss_lobe_is_normalised_and_its_sampler_draws_it(mi, gloss):
    """A photon arriving 60° from a surface normal: the lobe's integral over the photon's hemisphere
    (a midpoint rule in cos and azimuth) is 1 and nothing lies beyond it; 200 000 samples fall into
    bands of the angle from the mirror direction as the density integrated over each band says
    (within 4 standard errors)."""
    from sim.phase import gloss_lobe_eval, gloss_lobe_sample

    n = np.array([0.0, 0.0, 1.0])
    d = np.array([math.sin(math.radians(60.0)), 0.0, -math.cos(math.radians(60.0))])
    m = d - 2 * d.dot(n) * n
    cos, phi = np.meshgrid((np.arange(2000) + 0.5) / 2000, (np.arange(720) + 0.5) / 720 * 2 * np.pi, indexing="ij")
    sin = np.sqrt(1 - cos ** 2)
    o = np.stack([sin * np.cos(phi), sin * np.sin(phi), cos], axis=-1).reshape(-1, 3)
    density = gloss_lobe_eval(o @ d, o @ n, np.full(len(o), d @ n), gloss)
    assert density.sum() * (1 / 2000) * (2 * np.pi / 720) == pytest.approx(1.0, abs=2e-3)
    assert np.all(gloss_lobe_eval(-o @ d, -o @ n, np.full(len(o), d @ n), gloss) == 0.0)  # nothing below
    count = 200_000
    rng = np.random.default_rng(1)
    u1, u2 = (mi.Float(rng.random(count).astype(np.float32)) for _ in range(2))
    vec = lambda v: mi.Vector3f(*(mi.Float(np.full(count, c, dtype=np.float32)) for c in v))  # noqa: E731
    drawn = gloss_lobe_sample(vec(d), vec(n), gloss, u1, u2)
    drawn = np.stack([drawn.x.numpy(), drawn.y.numpy(), drawn.z.numpy()], axis=1)
    assert np.all(drawn[:, 2] >= -1e-6)
    edges = np.linspace(-1.0, 1.0, 11)
    seen = np.histogram(drawn @ m, edges)[0] / count
    expected = np.histogram(o @ m, edges, weights=density * (1 / 2000) * (2 * np.pi / 720))[0]
    assert np.all(np.abs(seen - expected) <= 4 * np.sqrt(expected * (1 - expected) / count) + 2e-4), (seen, expected)


def test02_settings_read_validate_and_spell_the_coating_key():
    from sim.optics import coating_from_settings
    from weave.private_settings import display_key, settings

    plain = read_wif(SAMPLES / "plain.wif")
    assert coating_from_settings(settings(plain)) is None  # the default: index-matched yarns
    assert coating_from_settings(settings(with_private(plain, Coating_Index=1.54))).index == 1.54
    assert coating_from_settings(settings(with_private(plain, Coating_Index=1))) is None
    assert display_key("coating index") == "Coating Index"
    with pytest.raises(InputError) as err:
        settings(with_private(plain, Coating_Index=0.5))
    message = str(err.value)
    assert "Coating Index" in message and "[1, 3]" in message and "line 900" in message and "\n" not in message


def test03_an_uncoated_scene_is_the_scene_it_was(mi):
    from sim.optics import Coating, YarnOptics
    from sim.periodic_geometry import PeriodicGeometry
    from sim.scene import build_scene
    from sim.tracer import trace
    from weave.geometry import tile_from_draft

    tile = tile_from_draft(read_wif(SAMPLES / "plain.wif"))
    optics = {s: YarnOptics(6.0, 0.9, 0.5) for s in ("warp", "weft")}
    bare = build_scene(tile, optics)
    index_one = build_scene(tile, optics, coating=Coating(1.0))
    assert bare.coating is None and index_one.coating is None and PeriodicGeometry(bare).coating_index is None
    lights, cams = light_at(30.0), np.array([[0.0, 0.0, -1.0], [0.6, 0.0, 0.8]])
    a, b = (trace(s, lights, cams, 2048, seed=4) for s in (bare, index_one))
    assert np.array_equal(a.f_scattered, b.f_scattered) and a.R == b.R and a.T == b.T
    coated = build_scene(tile, optics, coating=Coating(1.5))
    assert coated.coating.index == 1.5 and coated.with_optics(optics).coating is None
    assert coated.with_optics(optics, coating=Coating(1.3)).coating.index == 1.3
    with pytest.raises(InputError, match="sim.optics.Coating"):
        build_scene(tile, optics, coating=1.5)


@pytest.mark.parametrize("incidence", [0.0, 50.0])
def test04_an_absorbing_coated_slab_reflects_and_transmits_the_geometric_series(mi, incidence):
    """τ = 1, albedo 0, a lobe of gloss 0.999 (all but a mirror): the unreflected straight path gives
    T_b = (1−r)² e^{−τ/μ}; the reflections between the two films add up to
    R = r + (1−r)² r q / (1 − r² q) and T = (1−r)² √q / (1 − r² q), with q = e^{−2τ/μ} and r the
    film's reflectance at the incidence."""
    from sim.ballistic import ballistic_transmittance
    from sim.optics import Coating, YarnOptics, film_reflectance
    from sim.scene import build_scene
    from sim.slab import slab_tile
    from sim.tracer import trace

    n, tau, photons = 1.6, 1.0, 200_000
    mu = math.cos(math.radians(incidence))
    r, q = float(film_reflectance(mu, n)), math.exp(-2 * tau / mu)
    scene = build_scene(slab_tile(1.0), {"weft": YarnOptics(tau, 0.0, 0.0)}, coating=Coating(n, gloss=0.999))
    light = light_at(incidence)
    t_b = float(ballistic_transmittance(scene, light, 64)[0])
    assert t_b == pytest.approx((1 - r) ** 2 * math.sqrt(q), rel=2e-4)  # float32
    tally = trace(scene, light, np.array([[0.0, 0.0, -1.0]]), photons, seed=2, absorption="survival")
    total_t = tally.T[0] + tally.t_ballistic_sampled[0]
    expected_r = r + (1 - r) ** 2 * r * q / (1 - r * r * q)
    expected_t = (1 - r) ** 2 * math.sqrt(q) / (1 - r * r * q)
    err = math.sqrt(0.25 / photons)  # a proportion's largest standard error
    assert abs(tally.R[0] - expected_r) <= 3 * err, (tally.R[0], expected_r)
    assert abs(total_t - expected_t) <= 3 * err, (total_t, expected_t)
    assert abs(tally.t_ballistic_sampled[0] - t_b) <= 3 * err  # the sampled straight path is the exact one
    # twice reflected inside, out through the back: scattered light, not T_b, of T − T_b; within 3 of
    # its binomial standard errors (25-90 photons): fails for a 40 % bias at 0°, and for none at all
    scattered = expected_t - (1 - r) ** 2 * math.sqrt(q)
    assert abs(tally.T[0] - scattered) <= 3 * math.sqrt(scattered * (1 - scattered) / photons), (tally.T[0], scattered)


def test05_a_coated_scattering_slab_matches_adding_doubling_between_slides(mi):
    """At normal incidence (iadpython's slides take no other), the lobe all but a mirror: R and T
    within 3 SE and 0.004, by separate and by shared-light walks."""
    iadpython = pytest.importorskip("iadpython")
    from sim.ballistic import ballistic_transmittance
    from sim.optics import Coating, YarnOptics
    from sim.scene import build_scene
    from sim.slab import slab_tile
    from sim.tracer import trace

    n, albedo, tau, g = 1.5, 0.9, 1.0, 0.5
    r_ad, t_ad, _, _ = iadpython.Sample(a=albedo, b=tau, g=g, d=1, n=1.0, n_above=n, n_below=n, quad_pts=16).rt()
    scene = build_scene(slab_tile(1.0), {"weft": YarnOptics(tau, albedo, g)}, coating=Coating(n, gloss=0.999))
    light = light_at(0.0)
    t_b = float(ballistic_transmittance(scene, light, 64)[0])
    for lights in ("separate", "shared"):
        tally = trace(scene, light, np.array([[0.0, 0.0, -1.0]]), 200_000, seed=6, nee_cameras=None, lights=lights)
        for name, mc, ad, err in (("R", tally.R[0], r_ad, tally.R_stderr[0]),
                                  ("T", tally.T[0] + t_b, t_ad, tally.T_stderr[0])):
            assert abs(mc - ad) <= 3 * err + 1e-4 and abs(mc - ad) <= 0.004, \
                f"{name} ({lights}): MC {mc:.5f} ± {err:.5f} vs AD {ad:.5f}"


def test05b_shared_walks_weigh_surface_events_by_each_lights_reflectance(mi):
    """A coated slab lit at 0° and at 70°, where the film reflects three times as much (R 0.077 and
    0.23 for n = 1.5): shared walks reach the top face along either beam and must share each
    surface event between the lights by their reflected densities; at the two mirror directions
    and between them they give separate walks' f (within 4 standard errors)."""
    from sim.optics import Coating, YarnOptics
    from sim.scene import build_scene
    from sim.slab import slab_tile
    from sim.tracer import trace

    scene = build_scene(slab_tile(1.0), {"weft": YarnOptics(0.5, 0.5, 0.0)}, coating=Coating(1.5, gloss=0.8))
    lights = np.vstack([light_at(0.0), light_at(70.0)])
    mirror = light_at(70.0) * [-1, 1, 1]
    cams = np.vstack([[[0.0, 0.0, 1.0]], mirror, [[-0.5, 0.0, math.sqrt(0.75)]]])
    sep = trace(scene, lights, cams, 65536, seed=21)
    shared = trace(scene, lights, cams, 65536, seed=22, lights="shared")
    z = np.abs(sep.f_scattered - shared.f_scattered) / np.hypot(sep.f_stderr, shared.f_stderr)
    assert z.max() < 4.0, (sep.f_scattered, shared.f_scattered)


@pytest.fixture(scope="module")
def coated_tile(mi):
    """A plain weave of open gaps and coated, dense translucent yarns, and the same uncoated."""
    from sim.optics import Coating, YarnOptics
    from sim.scene import build_scene
    from weave.geometry import tile_from_draft

    tile = tile_from_draft(read_wif(SAMPLES / "plain.wif"), fill=0.7)
    optics = {s: YarnOptics(30.0, 0.9, 0.3) for s in ("warp", "weft")}
    return build_scene(tile, optics, coating=Coating(1.5)), build_scene(tile, optics)


@pytest.mark.validate
def test06_next_event_estimation_sees_the_surface_events(coated_tile):
    """Next-event estimation with the surface events keeps the energy: f × cos summed over the Klems
    patches (Λ each, at their centres) is the R and T the walks tally, within 3 standard errors and
    3 % (the patch-centre quadrature), by separate and by shared-light walks, which agree camera by
    camera (within 4.5 standard errors); and 5° from the straight-through direction at 50°, light
    reflected off the gap walls makes the coated cloth brighter than the bare one."""
    from fit.klems_basis import FULL
    from sim.tracer import trace

    coated, bare = coated_tile
    lights = np.vstack([light_at(0.0), light_at(50.0)])
    centres = FULL.centre_vectors()
    cams = np.vstack([centres * [1, 1, -1], centres])  # back, then front
    weight = np.concatenate([FULL.projected_solid_angle] * 2)
    back = np.arange(len(cams)) < len(centres)
    runs = {mode: trace(coated, lights, cams, 8192, seed=11, nee_cameras=None, lights=mode)
            for mode in ("separate", "shared")}
    for mode, tally in runs.items():
        for field, where in (("T", back), ("R", ~back)):
            integral = (tally.f_scattered[:, where] * weight[where]).sum(axis=1)
            tallied, err = getattr(tally, field), getattr(tally, f"{field}_stderr")
            assert np.all(np.abs(integral - tallied) <= 3 * err + 0.03 * tallied), (mode, field, integral, tallied)
    sep, shared = runs["separate"], runs["shared"]
    z = np.abs(sep.f_scattered - shared.f_scattered) / np.hypot(sep.f_stderr, shared.f_stderr)
    assert z.max() < 4.5, np.round(z.max(), 2)
    halo = np.array([[-math.sin(math.radians(45.0)), 0.0, -math.cos(math.radians(45.0))]])
    bright, dim = (trace(s, light_at(50.0), halo, 65536, seed=5) for s in (coated, bare))
    gain = bright.f_scattered[0, 0] - dim.f_scattered[0, 0]
    assert gain > 0.2 * dim.f_scattered[0, 0] and gain > 4 * math.hypot(bright.f_stderr[0, 0], dim.f_stderr[0, 0])


def test07_with_survival_absorption_every_photon_ends_in_one_of_r_t_tb_a(coated_tile):
    from sim.tracer import trace

    coated, _ = coated_tile
    tally = trace(coated, np.vstack([light_at(0.0), light_at(60.0)]), np.array([[0.0, 0.0, -1.0]]), 8192, seed=3,
                  absorption="survival")
    assert np.allclose(tally.R + tally.T + tally.t_ballistic_sampled + tally.A, 1.0, atol=1e-6)


def test08_prepare_fabric_info_and_the_calibrated_draft_carry_the_coating(mi, capsys, tmp_path):
    import json

    from sim.pipeline import prepare_fabric
    from weave_sim.twin.parameters import calibrated_draft, draft_values
    from weave.private_settings import settings
    from weave.wif_writer import write_wif
    from weave_sim.cli.main import main

    plain = read_wif(SAMPLES / "plain.wif")
    coated = with_private(plain, Coating_Index=1.5)
    bare, fabric = prepare_fabric(plain), prepare_fabric(coated)
    assert bare.scene.coating is None and fabric.scene.coating.index == 1.5
    assert fabric.fingerprint() != bare.fingerprint()
    assert "coating" not in bare.sidecar_record()["parameters"]["settings"]  # uncoated records as before
    assert fabric.sidecar_record()["parameters"]["settings"]["coating"]["index"] == 1.5
    path = tmp_path / "coated.wif"
    path.write_text(write_wif(coated))
    assert main(["info", str(path)]) == 0
    assert "coating    a thin film of index 1.5 over the yarns" in capsys.readouterr().out
    assert main(["info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["coating"]["index"] == 1.5
    assert main(["info", str(SAMPLES / "plain.wif"), "--json"]) == 0
    assert "coating" not in json.loads(capsys.readouterr().out)
    assert draft_values(plain)["coating_index"] == 1.0
    again = calibrated_draft(plain, {"coating_index": 1.42})
    assert settings(again).coating.index == pytest.approx(1.42) and draft_values(again)["coating_index"] == 1.42
    assert "coating index" not in calibrated_draft(again, {"coating_index": 1.0}).private
