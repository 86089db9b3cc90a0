"""The tracer's SGGX fibre media (``fibre_model="sggx"``, :mod:`sim.sggx`): directional extinction
σ_t(ω) = density · σ(ω) in flights, shadow rays and the exact T_b, the specular flakes' phase function
in scattering and next-event estimates, and the shared lights' weights at the first collision.

A fibre medium's axis is one per yarn (:func:`sim.optics.fibre_axis`: the yarn system's direction
turned by the twist about z), so σ_t is constant along a straight segment in it and the flights are
exact exponential draws; the tests pin that σ_t's direction dependence with the exact ballistic
transmittance exp(−τ σ(l) / cos θ).

Mitsuba (tests 05, 06; ``validate``): its ``homogeneous`` medium scales σ_t by the phase function's
projected area only for a phase function flagged ``Microflake`` (the close-up's plugin,
:mod:`weave_sim.render.fibre_media`, checked in tests/test_render_fibres.py), which these tests' reference
is not, and its ``sggx`` sampler is right only for wi = +z (tests/test_sggx.py), so the fair independent
comparisons here are
* r = 1 (S = I): every part of the fibre path (σ_t, specular sampling and evaluation) against
  ``volpath`` with the ``sggx`` phase function;
* r = 0.3, the angular part: the tracer with its σ(ω) factor switched off (σ_t = density in every
  direction, as Mitsuba's medium has it for an unflagged phase function) against ``volpath`` with Mitsuba's ``sggx`` evaluation
  and directions drawn uniformly on the sphere, weighted by eval / pdf (:class:`UniformSampledSGGX`):
  neither our sampler nor our evaluation is in the reference.
Mitsuba traces from the camera: its walk from direction l with the phase function normalised over
wo for wi = −ray.d is the tracer's photon walk from l (wi = −d_in), so the radiance it returns
under an environment of radiance 1 over the front (back) hemisphere is R (T + T_b) for incidence
along l, no reciprocity needed.
"""

from __future__ import annotations

import numpy as np
import pytest

from tracer_checks import check_tally, shared_against_separate_z, white_furnace_z
from tracer_tiles import lumpy_tile
from weave.frame import direction  # (elevation above the cloth plane, azimuth)

ROUGHNESS, TWIST = 0.3, 30.0
#: |z| limit of the shared-against-separate comparison: Šidák-corrected 0.5 % over its 16 numbers.
Z_SHARED = 3.4
#: |z| limit of a single comparison (R or T against Mitsuba, a sampled T_b).
Z_ONE = 3.0


def fibre_optics(albedo=0.9, roughness=ROUGHNESS, twist=TWIST, sigma_t=1.0):
    from sim.optics import YarnOptics

    return YarnOptics(sigma_t, albedo, 0.0, "sggx", roughness, twist)


def slab(mi, optics):
    from sim.slab import slab_scene

    return slab_scene(optics, thickness_mm=1.0)


def exact_ballistic(lights, tau=1.0, roughness=ROUGHNESS, twist=TWIST):
    """exp(−τ σ(l) / cos θ) of the fibre slab (axis: the weft's x turned by ``twist``)."""
    from sim.optics import fibre_axis
    from sim.sggx import fibre_matrix, projected_area

    S = fibre_matrix(fibre_axis("weft", twist), roughness)
    return np.exp(-tau * projected_area(S, lights) / lights[:, 2])


def test01_hg_media_carry_no_fibre_tables(mi):
    """The default model leaves the scene without fibre tables (the kernels then are the HG ones,
    bit for bit); a fibre yarn gets its axis and r, every other medium +z and 1."""
    from sim.optics import YarnOptics, fibre_axis
    from sim.scene import build_scene

    hg = YarnOptics(8.0, 0.9, 0.6)
    assert build_scene(lumpy_tile(), {"warp": hg, "weft": hg}).fibres is None
    scene = build_scene(lumpy_tile(), {"warp": hg, "weft": fibre_optics(sigma_t=12.0)})
    is_fibre, axis, roughness = scene.fibres
    weft = np.array([system == "weft" for system, _ in scene.media] + [False])
    np.testing.assert_array_equal(is_fibre.numpy(), weft)
    axes = np.stack([axis.x.numpy(), axis.y.numpy(), axis.z.numpy()], axis=1)
    np.testing.assert_allclose(axes[weft], np.tile(fibre_axis("weft", TWIST), (weft.sum(), 1)), atol=1e-7)
    np.testing.assert_array_equal(axes[~weft], np.tile([0.0, 0.0, 1.0], ((~weft).sum(), 1)))
    np.testing.assert_allclose(roughness.numpy(), np.where(weft, ROUGHNESS, 1.0), rtol=1e-7)
    np.testing.assert_allclose(fibre_axis("warp", 90.0), [-1.0, 0.0, 0.0], atol=1e-15)  # counter-clockwise


def test02_ballistic_transmittance_sees_the_projected_area(mi):
    """The exact T_b (shadow rays) is exp(−τ σ(l) / cos θ) to a relative 1e-4 (float32's surface
    offsets), and the photons' unscattered fraction (free flights) is within
    3 binomial standard errors of it. Power: an isotropic σ_t (σ(l) = 1) is off by 57 binomial
    standard errors at 60°, along the fibres' azimuth (asserted: over 30)."""
    from sim.ballistic import ballistic_transmittance
    from sim.tracer import trace

    lights = direction([90.0, 50.0, 30.0, 30.0], [0.0, 30.0, 30.0, 120.0])  # polar 0°, 40°, 60°, 60°
    scene = slab(mi, fibre_optics())
    exact = exact_ballistic(lights)
    # the surface offsets (a ray enters a yarn a few float32 ulps past its surface) skip an optical depth of
    # 3e-5 / cos θ, as in an HG slab: high by a relative 3e-5 to 6e-5 here
    np.testing.assert_allclose(ballistic_transmittance(scene, lights, rays_per_light=16), exact, rtol=1e-4)
    photons = 20_000
    tally = trace(scene, lights, direction([30.0], [0.0], back=True), photons, seed=4)
    check_tally(tally)
    err = np.sqrt(exact * (1 - exact) / photons)
    assert np.all(np.abs(tally.t_ballistic_sampled - exact) < Z_ONE * err), (tally.t_ballistic_sampled, exact)
    isotropic = exact_ballistic(lights, roughness=1.0)  # what σ_t without its direction would give
    assert np.max(np.abs(isotropic - exact) / err) > 10 * Z_ONE


def test03_white_furnace(mi):
    """Albedo 1 conserves energy. Separate lights: each photon ends in R, T or T_b with its weight 1
    (no roulette at albedo 1), so R + T + T_b = 1 and A = 0 to float rounding. Shared lights (weights
    by the fibres' own σ(l) and phase at the first collision): R + T = 1 − T_b (exact T_b) within 3
    standard errors, R's and T's added in quadrature (an upper bound: per walk they anticorrelate).
    Power: without the fibres' σ(l) in the shared walks' first-collision densities, z = −6.2 and 5.7
    (checked)."""
    lights = direction([70.0, 35.0], [0.0, 200.0])
    cams = direction([10.0, 50.0], [0.0, 90.0], back=True)
    z = white_furnace_z(slab(mi, fibre_optics(albedo=1.0)), lights, cams, 20_000, (5, 6), rays_per_light=16)
    assert np.all(np.abs(z) < Z_ONE), z


def test04_shared_lights_agree_with_separate_on_mixed_media(mi):
    """On the stand-in tile with HG warp and fibre weft (the kernels switch per medium): the shared
    walks' f (2 lights × 6 cameras), R and T (2 each) against separate beams', |z| < 3.4 on all 16
    (Šidák 0.5 %); the 70° light runs along the weft's fibres (σ(l) = 0.4 there, 0.9 at 25°).
    Power: without the fibres' σ(l) in the first-collision densities the shared walks' energy
    balance is off by 4 standard errors (check_tally fails; checked)."""
    from sim.optics import YarnOptics
    from sim.scene import build_scene
    scene = build_scene(lumpy_tile(), {"warp": YarnOptics(8.0, 0.9, 0.6),
                                       "weft": fibre_optics(sigma_t=12.0, roughness=0.2, twist=-35.0)})
    lights = direction([65.0, 20.0], [0.0, 325.0])  # polar 25°, and 70° along the weft fibres
    cams = np.concatenate([direction([15.0, 45.0, 75.0], [60.0, 180.0, 300.0]),
                           direction([20.0, 50.0, 80.0], [0.0, 120.0, 240.0], back=True)])
    z = shared_against_separate_z(scene, lights, cams, 30_000, (7, 8))
    assert np.all(np.abs(z) < Z_SHARED), z


# --- Against Mitsuba's volpath ---------------------------------------------------------------------

#: The sample frame's slab normal z is Mitsuba's y (its envmap's up): (x, y, z) -> (x, z, −y).
TO_MITSUBA = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: Rows of the environment map; its front/back edge lies between two rows, so bilinear lookups blur
#: it over 180° / 2048 about the horizon only.
ENV_ROWS = 2048
#: Lateral half-width of Mitsuba's slab, mm: thousands of free paths, no light leaves by its sides.
HALF_WIDTH_MM = 2000.0


def uniform_sampled_sggx(mi):
    """A Mitsuba phase function that evaluates Mitsuba's ``sggx`` (``props["inner"]``) and draws
    directions uniformly on the sphere, with weight eval / pdf: an unbiased volpath without its
    sampler (registered once as ``uniform_sggx``)."""

    class UniformSampledSGGX(mi.PhaseFunction):
        def __init__(self, props):
            mi.PhaseFunction.__init__(self, props)
            self.inner = props["inner"]
            self.m_flags = mi.PhaseFunctionFlags.Anisotropic

        def sample(self, ctx, mei, sample1, sample2, active=True):
            wo = mi.warp.square_to_uniform_sphere(sample2)
            value, _ = self.inner.eval_pdf(ctx, mei, wo, active)
            pdf = mi.warp.square_to_uniform_sphere_pdf(wo)
            return wo, value / pdf, pdf

        def eval_pdf(self, ctx, mei, wo, active=True):
            value, _ = self.inner.eval_pdf(ctx, mei, wo, active)
            return value, mi.warp.square_to_uniform_sphere_pdf(wo)

        def projected_area(self, mei, active=True):
            return self.inner.projected_area(mei, active)

        def max_projected_area(self):
            return 1.0

        def to_string(self):
            return "UniformSampledSGGX"

    mi.register_phase("uniform_sggx", lambda props: UniformSampledSGGX(props))


def mitsuba_slab(mi, S, density, albedo, thickness_mm, light, rays, seed, uniform, period_mm=None, phase=None,
                 bsdf=None):
    """((R, stderr), (T + T_b, stderr)) of a homogeneous slab with Mitsuba's ``sggx`` phase function
    of S (sample frame) by ``volpath``: ``rays`` camera rays along −light under an environment of
    radiance 1 over the front, then over the back (module docstring). With ``period_mm``, S is (N, 3, 3):
    its values at x = (i + ½) period / N, repeated along x (a ``gridvolume`` interpolated linearly), and
    the rays start uniformly over a period in x (seeded by ``seed``). ``phase``: another phase function
    (a ``mi.load_dict`` dictionary) in place of the ``sggx`` one (S then unused); ``bsdf``: the slab's
    boundary (a dictionary; default ``null``, index-matched)."""
    import drjit as dr

    from sim.sggx import mitsuba_parameters

    n = 1 if period_mm is None or phase is not None else len(S)
    if phase is None:
        data = mi.TensorXf(np.ravel(mitsuba_parameters(TO_MITSUBA @ S @ TO_MITSUBA.T)).astype(np.float32),
                           (1, 1, n, 6))
        grid = {"type": "gridvolume", "data": data}
        if period_mm is not None:
            grid.update(wrap_mode="repeat", to_world=mi.ScalarTransform4f().scale([period_mm, 1.0, 1.0]))
        phase = {"type": "sggx", "S": grid}
    if uniform:
        uniform_sampled_sggx(mi)
        phase = {"type": "uniform_sggx", "inner": phase}
    medium = {"type": "homogeneous", "sigma_t": density, "albedo": albedo, "phase": phase}
    d = -(TO_MITSUBA @ np.asarray(light, dtype=float))
    out = []
    for front in (True, False):
        env = np.zeros((ENV_ROWS, 4, 3), dtype=np.float32)
        env[slice(0, ENV_ROWS // 2) if front else slice(ENV_ROWS // 2, None)] = 1.0
        scene = mi.load_dict({
            "type": "scene",
            "slab": {"type": "cube", "bsdf": bsdf or {"type": "null"}, "interior": medium,
                     "to_world": mi.ScalarTransform4f().translate([0.0, -thickness_mm / 2, 0.0]).scale(
                         [HALF_WIDTH_MM, thickness_mm / 2, HALF_WIDTH_MM])},
            "env": {"type": "envmap", "bitmap": mi.Bitmap(env)}})
        integrator = mi.load_dict({"type": "volpath", "max_depth": -1})
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(seed, rays)
        x0 = (dr.zeros(mi.Float, rays) if period_mm is None
              else mi.Float(np.random.default_rng(seed).uniform(0.0, period_mm, rays).astype(np.float32)))
        origin = mi.Point3f(x0, dr.full(mi.Float, 1e-3, rays), dr.zeros(mi.Float, rays))
        ray = mi.Ray3f(origin, mi.Vector3f(*(dr.full(mi.Float, float(x), rays) for x in d)))
        radiance, _, _ = integrator.sample(scene, sampler, ray, None, True)
        x = np.asarray(radiance, dtype=np.float64).reshape(-1)[:rays]
        finite = np.isfinite(x)  # Mitsuba's roughdielectric returns a NaN now and then (1 of 400 000 rays at 70°)
        assert finite.mean() >= 1.0 - 1e-4, f"{np.sum(~finite)} of {rays} of Mitsuba's radiances are not finite"
        x = x[finite]
        out.append((x.mean(), x.std(ddof=1) / np.sqrt(x.size)))
    return out


#: A second light of the shared walks (polar 70°), so that their weights at the first collision matter.
SECOND_LIGHT = direction([20.0], [200.0])


def ours(mi, optics, light, photons, seed, lights="separate"):
    """((R, stderr), (T + T_b, stderr)) of the tracer's 1 mm slab for ``light`` (T_b the photons' own:
    its error is in T's); shared walks serve :data:`SECOND_LIGHT` too."""
    from sim.tracer import trace

    tally = trace(slab(mi, optics), np.concatenate([light[None], SECOND_LIGHT]) if lights == "shared" else light[None],
                  direction([30.0], [0.0], back=True), photons, seed=seed, lights=lights)
    t_b = tally.t_ballistic_sampled[0]
    t_err = np.sqrt(tally.T_stderr[0] ** 2 + t_b * (1 - t_b) / photons)  # T and T_b: added in quadrature
    return (tally.R[0], tally.R_stderr[0]), (tally.T[0] + t_b, t_err)


@pytest.mark.validate
@pytest.mark.parametrize("lights", ["separate", "shared"])
def test05_isotropic_fibres_against_volpath(mi, lights):
    """r = 1: the fibre path (σ(ω) = 1, the specular flakes' isotropic lobe drawn and evaluated by
    sim.sggx) against volpath with the sggx phase function of S = I, albedo 0.9, τ = 1, incidence
    40° (shared walks: with a second light): R and T + T_b within 3 combined standard errors (0.001
    and 0.0015: a bias of 1 % of R, 0.003, fails)."""
    from sim.sggx import fibre_matrix

    light = direction([50.0], [0.0])[0]  # incidence 40°
    mts = mitsuba_slab(mi, fibre_matrix([1.0, 0.0, 0.0], 1.0), 1.0, 0.9, 1.0, light, 400_000, 1, uniform=False)
    ref = ours(mi, fibre_optics(roughness=1.0), light, 200_000, 2, lights)
    for (a, ea), (b, eb) in zip(ref, mts):
        assert abs(a - b) < Z_ONE * np.hypot(ea, eb), (ref, mts)


@pytest.mark.validate
def test06_fibre_phase_function_against_volpath(mi, monkeypatch):
    """r = 0.3, fibres along the weft turned by 30°, albedo 0.9, τ = 1, incidence 40°: the tracer with
    σ_t = density in every direction (its σ(ω) factor switched off, as Mitsuba's homogeneous medium
    has it for this unflagged phase function) against volpath with Mitsuba's sggx evaluation and uniform directions (module
    docstring): R and T + T_b within 3 combined standard errors (about 0.002; Mitsuba's, 0.0016,
    dominate). Power (measured): the isotropic lobe (r = 1) gives an R 0.055 lower, 29 standard
    errors; the tracer with its σ(ω) back differs from this reference by 13 in R and 24 in T (the
    extinction is directional)."""
    import drjit as dr

    from sim.optics import fibre_axis
    from sim.periodic_geometry import PeriodicGeometry
    from sim.sggx import fibre_matrix

    light = direction([50.0], [0.0])[0]  # incidence 40°
    S = fibre_matrix(fibre_axis("weft", TWIST), ROUGHNESS)
    mts = mitsuba_slab(mi, S, 1.0, 0.9, 1.0, light, 1_000_000, 3, uniform=True)
    monkeypatch.setattr(PeriodicGeometry, "extinction",
                        lambda self, medium, d, active: dr.gather(mi.Float, self.sigma_t, medium, active))
    ref = ours(mi, fibre_optics(), light, 200_000, 4)
    for (a, ea), (b, eb) in zip(ref, mts):
        assert abs(a - b) < Z_ONE * np.hypot(ea, eb), (ref, mts)
