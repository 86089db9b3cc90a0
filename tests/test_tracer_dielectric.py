"""The yarns' rough dielectric surface (sim.optics.Surface, sim.dielectric): GGX reflection and refraction
at every yarn boundary.

Independent checks: the BSDF's values and densities are Mitsuba's ``roughdielectric`` (GGX, the same
eta and alpha, importance transport) for directions from outside and inside, and its sampler draws the
directions Mitsuba's draws (a χ² over bins of the outgoing cosine, fixed seeds); a slab bounded by the
surface gives volpath's R and T with a ``roughdielectric`` boundary (``validate``); with albedo 1 the
walks keep every photon's weight in R, T and A, A being the light the microfacets' masking turns away;
at index → 1 and the least roughness the slab is the bare one; the keys read and refuse as the
schema says, and a coating beside a surface is refused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import SAMPLES, with_private
from weave.errors import InputError
from weave.wif import read_wif

#: |z| limit of a single comparison against an independent estimate.
Z_ONE = 3.0
ETA, ALPHA = 1.5, 0.3


def vec(mi, a):
    a = np.atleast_2d(np.asarray(a, dtype=np.float32))
    return mi.Vector3f(*(mi.Float(np.ascontiguousarray(a[:, k])) for k in range(3)))


def roughdielectric(eta=ETA, alpha=ALPHA) -> dict:
    """Mitsuba's ``roughdielectric`` of index ``eta`` and GGX α ``alpha``, visible normals sampled (a dictionary)."""
    return {"type": "roughdielectric", "int_ior": eta, "ext_ior": 1.0, "alpha": alpha, "distribution": "ggx",
            "sample_visible": True}


def mitsuba_bsdf(mi, eta=ETA, alpha=ALPHA):
    return mi.load_dict(roughdielectric(eta, alpha))


def interaction(mi, wi):
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = vec(mi, wi)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
    return si


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test01_values_and_densities_are_mitsubas(mi):
    """5000 random pairs from both sides, eta 1.5 and 1.33, alpha 0.3 and 0.8: f |cos_o| and the pdf are
    Mitsuba's roughdielectric (importance transport) to float32 precision, in the frame of +z and in a
    turned frame (the formulas are frame-free)."""
    from sim import dielectric

    rng = np.random.default_rng(3)
    wi, wo = unit(rng.normal(size=(5000, 3))), unit(rng.normal(size=(5000, 3)))
    ctx = mi.BSDFContext(mi.TransportMode.Importance)
    turn = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    for eta, alpha in ((1.5, 0.3), (1.33, 0.8)):
        bsdf = mitsuba_bsdf(mi, eta, alpha)
        ref_f = bsdf.eval(ctx, interaction(mi, wi), vec(mi, wo))[0].numpy()
        ref_p = bsdf.pdf(ctx, interaction(mi, wi), vec(mi, wo)).numpy()
        assert (ref_f > 0).mean() > 0.5
        for frame in (np.eye(3), turn):
            n = vec(mi, frame @ [0.0, 0.0, 1.0])
            f = dielectric.evaluate(vec(mi, wi @ frame.T), vec(mi, wo @ frame.T), n, eta, alpha).numpy()
            p = dielectric.pdf(vec(mi, wi @ frame.T), vec(mi, wo @ frame.T), n, eta, alpha).numpy()
            assert np.allclose(f, ref_f, rtol=1e-3, atol=1e-5) and np.allclose(p, ref_p, rtol=1e-3, atol=1e-5)


@pytest.mark.parametrize("wi_z", [0.95, 0.4, -0.9, -0.5])
def test02_sampled_directions_are_mitsubas(mi, wi_z):
    """100 000 draws each of ours and of Mitsuba's sampler (independent uniforms), photon arriving from
    outside (wi_z > 0) and from inside (< 0; at −0.5, past the critical angle for much of the lobe):
    the counts in 20 bins of the outgoing cosine agree (χ², 1e-3 false alarm), and so do the mean
    weights (G1) within 4 standard errors; a draw's weight is f |cos| / pdf by our own evaluate and pdf."""
    from scipy.stats import chi2

    from sim import dielectric

    count = 100_000
    rng = np.random.default_rng(int(1000 * (wi_z + 2)))
    u = [mi.Float(rng.random(count).astype(np.float32)) for _ in range(6)]
    wi = np.tile(unit(np.array([math.sqrt(1 - wi_z ** 2), 0.0, wi_z])), (count, 1))
    ours, weight = dielectric.sample(vec(mi, wi), mi.Vector3f(0.0, 0.0, 1.0), ETA, ALPHA, u[0], u[1], u[2])
    drawn, theirs_w = mitsuba_bsdf(mi).sample(mi.BSDFContext(mi.TransportMode.Importance), interaction(mi, wi), u[3],
                                              mi.Point2f(u[4], u[5]))
    edges = np.linspace(-1.0, 1.0, 21)
    a, b = (np.histogram(z, edges)[0] for z in (ours.z.numpy(), drawn.wo.z.numpy()))
    keep = (a + b) > 0
    stat = np.sum((a[keep] - b[keep]) ** 2 / (a[keep] + b[keep]))
    assert stat < chi2.ppf(1 - 1e-3, keep.sum() - 1), (stat, a, b)
    w, w_ref = weight.numpy(), theirs_w[0].numpy()
    assert abs(w.mean() - w_ref.mean()) < 4 * math.hypot(w.std(), w_ref.std()) / math.sqrt(count)
    n = mi.Vector3f(0.0, 0.0, 1.0)
    f = dielectric.evaluate(vec(mi, wi), ours, n, ETA, ALPHA).numpy()
    p = dielectric.pdf(vec(mi, wi), ours, n, ETA, ALPHA).numpy()
    ok = w > 0  # a draw of weight 0 (reflected through the surface: masked) is no sample of the density
    assert np.allclose(w[ok], f[ok] / p[ok], rtol=2e-3, atol=1e-5)


def slab_scene(mi, index, roughness, albedo=0.9, g=0.0, sigma_t=1.0):
    from sim.optics import Surface, YarnOptics
    from sim.slab import slab_scene as bare_slab

    return bare_slab(YarnOptics(sigma_t, albedo, g), thickness_mm=1.0).with_optics(
        {"weft": YarnOptics(sigma_t, albedo, g)}, surface=Surface(index, roughness))


def light_at(incidence_deg):
    return np.array([[math.sin(math.radians(incidence_deg)), 0.0, math.cos(math.radians(incidence_deg))]])


def ours(scene, incidence_deg, photons, seed, absorption="weight"):
    """((R, stderr), (T + T_b, stderr)) and the tally."""
    from sim.tracer import trace

    tally = trace(scene, light_at(incidence_deg), np.array([[0.0, 0.0, -1.0]]), photons, seed=seed,
                  absorption=absorption)
    t_b = tally.t_ballistic_sampled[0]
    t_err = np.sqrt(tally.T_stderr[0] ** 2 + t_b * (1 - t_b) / photons)
    return ((tally.R[0], tally.R_stderr[0]), (tally.T[0] + t_b, t_err)), tally


def test03_with_albedo_one_the_weight_ends_in_r_t_and_the_masking_loss(mi):
    """Albedo 1, survival absorption: R + T + T_b + A = 1 per photon (the weight the sampler's G1 < 1
    takes is booked in A), A is the microfacets' masking loss alone (0 at albedo 1 without the surface):
    28 % of this slab's light at α = 0.3 (light inside meets the surface again and again), 2.4 % at
    α = 0.05; T_b is 0 (no straight path crosses a dielectric boundary). With the sampler's weight
    forced to 1, A is 0 and this fails."""
    losses = {}
    for roughness in (0.3, 0.05):
        _, tally = ours(slab_scene(mi, ETA, roughness, albedo=1.0), 30.0, 4096, 5, absorption="survival")
        assert tally.R[0] + tally.T[0] + tally.t_ballistic_sampled[0] + tally.A[0] == pytest.approx(1.0, abs=1e-5)
        assert tally.t_ballistic_sampled[0] == 0.0
        losses[roughness] = tally.A[0]
    assert 0.02 < losses[0.3] < 0.4 and losses[0.05] < 0.1 * losses[0.3], losses


def test04_index_one_is_the_bare_slab(mi):
    """Index 1.0001 and α = 0.05 (the masking loss ≈ 0): R and T + T_b of the bare slab (τ 1, albedo 0.9,
    g 0.5, 40°) within 3 combined standard errors."""
    from sim.slab import slab_scene as bare_slab
    from sim.optics import YarnOptics

    bare, _ = ours(bare_slab(YarnOptics(1.0, 0.9, 0.5), thickness_mm=1.0), 40.0, 20000, 1)
    near, _ = ours(slab_scene(mi, 1.0001, 0.05, g=0.5), 40.0, 20000, 2)
    for (a, ea), (b, eb) in zip(bare, near):
        assert abs(a - b) < Z_ONE * math.hypot(ea, eb), (bare, near)


@pytest.mark.validate
@pytest.mark.parametrize("incidence", [0.0, 40.0, 70.0])
def test05_slab_against_volpath(mi, incidence):
    """τ 1, albedo 0.9, g 0.3, index 1.5, α 0.3 (light enters, leaves and is totally reflected inside):
    R and T + T_b of the tracer against volpath with a ``roughdielectric`` boundary on the same slab,
    within 3 combined standard errors (≈ 0.002: a Fresnel term left out, or eta 1.4, fails)."""
    from test_tracer_fibres import mitsuba_slab

    light = light_at(incidence)[0]
    bsdf = roughdielectric()
    seed = 10 + int(incidence)  # each incidence its own streams (one seed would make the three z alike)
    mts = mitsuba_slab(mi, None, 1.0, 0.9, 1.0, light, 400_000, seed, uniform=False, phase={"type": "hg", "g": 0.3},
                       bsdf=bsdf)
    ref, _ = ours(slab_scene(mi, ETA, ALPHA, g=0.3), incidence, 200_000, seed + 1)
    for (a, ea), (b, eb) in zip(ref, mts):
        assert abs(a - b) < Z_ONE * math.hypot(ea, eb), (ref, mts)


def test06_the_keys_read_and_refuse(mi):
    """``Surface Index`` and ``Surface Roughness`` read into the settings and the scene; index 1 is none;
    a smooth surface (α below 0.05) and a surface beside a coating are refused in one line."""
    from sim.optics import Coating, Surface, YarnOptics, surface_from_settings
    from sim.scene import build_scene
    from sim.slab import slab_tile
    from weave.private_settings import display_key, settings

    plain = read_wif(SAMPLES / "plain.wif")
    assert surface_from_settings(settings(plain)) is None
    assert surface_from_settings(settings(with_private(plain, Surface_Index=1.5))) == Surface(1.5, 0.1)
    assert surface_from_settings(settings(with_private(plain, Surface_Index=1))) is None
    assert display_key("surface roughness") == "Surface Roughness"
    with pytest.raises(InputError) as err:
        settings(with_private(plain, Surface_Index=1.5, Surface_Roughness=0.01))
    assert err.value.section == "PRIVATE WEAVE-SIM" and "Surface Roughness=0.01 must be in [0.05, 1]" in str(err.value)
    with pytest.raises(InputError) as err:
        settings(with_private(plain, Surface_Index=1.5, Coating_Index=1.4))
    assert err.value.section == "PRIVATE WEAVE-SIM" and "not both" in str(err.value) and "\n" not in str(err.value)
    optics = {"weft": YarnOptics(1.0, 0.9, 0.0)}
    with pytest.raises(InputError, match="not both"):
        build_scene(slab_tile(1.0), optics, coating=Coating(1.4), surface=Surface(1.5))
    assert build_scene(slab_tile(1.0), optics, surface=Surface(1.0)).surface is None


@pytest.fixture(scope="module")
def plain_tile(mi):
    from weave.geometry import tile_from_draft

    return tile_from_draft(read_wif(SAMPLES / "plain.wif"), fill=0.7)


def test07_the_cloth_keeps_its_energy_and_its_gaps_alone_pass_straight(mi, plain_tile):
    """plain.wif (open gaps) with yarns of albedo 1 behind a surface of α = 0.05, survival absorption,
    lights at 0° and 55°: R + T + T_b + A = 1 per photon, A (the masking loss, 4.5 % at 0°; 41 % at
    α = 0.3, where light inside a yarn meets its surface again and again) a few per cent; the exact T_b
    (:func:`sim.ballistic.ballistic_transmittance`) is the gaps' alone, the sampled one within 4 binomial
    errors of it, below the T_b of the same cloth without the surface."""
    from sim.ballistic import ballistic_transmittance
    from sim.optics import Surface, YarnOptics
    from sim.scene import build_scene
    from sim.tracer import trace

    optics = {s: YarnOptics(5.0, 1.0, 0.3) for s in ("warp", "weft")}
    scene, bare = build_scene(plain_tile, optics, surface=Surface(ETA, 0.05)), build_scene(plain_tile, optics)
    lights = np.vstack([light_at(0.0), light_at(55.0)])
    photons = 8192
    tally = trace(scene, lights, np.array([[0.0, 0.0, -1.0], [0.6, 0.0, 0.8]]), photons, seed=9,
                  absorption="survival")
    assert np.allclose(tally.R + tally.T + tally.t_ballistic_sampled + tally.A, 1.0, atol=1e-5)
    assert np.all((tally.A > 0.005) & (tally.A < 0.1)), tally.A
    exact = ballistic_transmittance(scene, lights, rays_per_light=4096)
    sampled = tally.t_ballistic_sampled
    assert np.all(np.abs(sampled - exact) <= 4 * np.sqrt(exact * (1 - exact) / photons) + 1e-9), (sampled, exact)
    assert np.all(exact < ballistic_transmittance(bare, lights, rays_per_light=4096))


@pytest.mark.validate
def test08_shared_walks_agree_with_separate_beams(mi, plain_tile):
    """plain.wif behind the surface (n 1.5, α 0.3), unlike warp and weft, lights at 0°, 40° and 65°, two cameras
    on each side: the shared walks' f, R and T (their first surface events weighted for every light by
    :func:`sim.tracer._dielectric_first_vertex`) agree with separate beams' within 3.5 standard errors
    each (Šidák: 0.5 % over the 18 numbers; max |z| 1.94). Power: every light given the walk's own beam's
    BSDF value towards d₁, max |z| 27; the first estimates with another light's lobe, 5.2."""
    from tracer_checks import shared_against_separate_z

    from sim.optics import Surface, YarnOptics
    from sim.scene import build_scene
    from weave.frame import direction

    optics = {"warp": YarnOptics(8.0, 0.9, 0.5), "weft": YarnOptics(5.0, 0.8, 0.2)}
    scene = build_scene(plain_tile, optics, surface=Surface(ETA, ALPHA))
    lights = direction([90.0, 50.0, 25.0], [0.0, 30.0, 200.0])
    cams = np.vstack([direction([40.0, 70.0], [10.0, 180.0], back=True), direction([30.0, 60.0], [90.0, 0.0])])
    z = shared_against_separate_z(scene, lights, cams, 20000, (1, 2))
    assert np.all(np.abs(z) < 3.5), np.round(z, 2)


@pytest.mark.validate
def test09_the_close_up_with_a_surface_is_the_tracers_bsstdf(mi):
    """plain.wif behind the surface (n 1.5, α 0.3): the yarn-level close-up (Mitsuba's volpath, the yarns'
    boundary ``roughdielectric``: :func:`weave_sim.render.yarn_level.surface_bsdf`) has the mean pixel /
    (E cos ϑ_i) of the tracer's scattered f at the same light and camera (tests/test_render_swatch.py
    test03's check), within 4 combined standard errors, each below 5 % of f (z 0.76; the tracer without the
    surface: −14.6; with index 1.4 for 1.5: 0.59, below this check's resolution)."""
    from test_render_swatch import _render

    from sim.pipeline import prepare_fabric
    from sim.tracer import trace
    from weave.frame import direction
    from weave_sim.render.swatch import SWATCH_CAMERA, yarn_scene

    fabric = prepare_fabric(with_private(read_wif(SAMPLES / "plain.wif"), Surface_Index=ETA, Surface_Roughness=ALPHA))
    assert fabric.scene.surface is not None
    light, camera = direction(60, 0), direction(*SWATCH_CAMERA, back=True)
    width = 64
    p = 4 * float(fabric.tile.period[0]) / width  # the film covers 4 × 4 tiles
    scene, _ = yarn_scene(mi, fabric.tile, fabric.optics, light, camera, width, width, p, surface=fabric.scene.surface)
    means = [float(_render(mi, scene, spp=8, seed=s).mean()) / light[2] for s in range(4)]
    f_volpath, err_volpath = np.mean(means), np.std(means, ddof=1) / 2.0
    tally = trace(fabric.scene, light[None], camera[None], 1 << 17, seed=3)
    f_tracer, err_tracer = float(tally.f_scattered[0, 0]), float(tally.f_stderr[0, 0])
    assert abs(f_volpath - f_tracer) < 4.0 * math.hypot(err_volpath, err_tracer), (f_volpath, f_tracer)
    assert err_volpath < 0.05 * f_volpath and err_tracer < 0.05 * f_tracer
