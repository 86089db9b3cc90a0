"""Monte Carlo transport of a parallel beam through the periodic yarn tile.

One Dr.Jit kernel traces all photons of all light directions at once, each as a symbolic
loop over its collisions (not Dr.Jit's evaluated/wavefront mode: the whole walk compiles to
a single kernel; bench/bench_tracer.py measures its throughput). With ``lights="separate"``
lane ``i`` belongs to light ``i // photons_per_light``; with ``lights="shared"`` (the sweep's
default) every walk serves every light, weighted by multiple importance sampling at its
first collision (:func:`_trace_shared`). A walk:

1. **Free flight** to the next collision, in an inner loop over segments
   (:mod:`sim.periodic_geometry`): per segment a distance is drawn from the segment medium's
   σ_t (memoryless, so a fresh draw per segment is exact); gaps (σ_t = 0) are
   crossed without collision. Yarn boundaries are index-matched: a ray crosses
   them unbent (unless the yarns have a coating or a surface: below). Keeping the flight
   apart from step 2 means every lane that reaches the next-event estimation has collided
   (SIMD lanes stay busy).
2. **Next-event estimation** (``estimator="nee"``): at every collision, for every
   camera direction ω_o, the expected scattered radiance
   ``w · albedo · p(d · ω_o) · Tr(x → out along ω_o) / |cos(polar_o)|`` is added to the
   photon's tally (:mod:`sim.shadow`; shadow rays deeper than a transmittance of
   ``shadow_roulette`` play unbiased Russian roulette). By default only ``nee_cameras``
   (:data:`NEE_CAMERAS`) of the C cameras get a shadow ray per collision, drawn with
   probabilities ``v_c / V`` (``v_c = p(d · ω_c) / |cos(polar_c)|``, ``V`` their sum),
   stratified along the cumulative sum, each carrying ``w · albedo · Tr · V / K`` (unbiased:
   camera c is drawn K v_c / V times on average); ``nee_sampling="uniform"`` draws a
   stratified uniform subset (weight C/K) instead, ``nee_cameras=None`` every camera. With N photons per light
   spread uniformly over the tile, ``f(ω_o) = (1/N) Σ`` this, in sr⁻¹ (docs/formats.md:
   f = dL_o / (L_i cos(incidence) dω_i), polar_o and incidence the camera's and the
   light's polar angles from the normal). ``estimator="bins"`` instead counts scattered
   photons leaving within the instrument's aperture cone around ω_o, divided by its
   solid angle and |cos(polar_o)| (the baseline of bench/bench_tracer.py's figure of merit).
3. **Absorption.** ``absorption="weight"`` multiplies the weight by the albedo and
   books ``w (1 − albedo)`` as absorbed, with Russian roulette below weight
   :data:`RR_WEIGHT` (survivors get weight ``RR_WEIGHT``: unbiased).
   ``absorption="survival"`` absorbs the whole photon with probability 1 − albedo,
   so every photon ends in exactly one of R, T, T_b, A.
4. **Scattering** by Henyey–Greenstein sampling (:mod:`sim.phase`).

**Fibres.** A yarn medium of SGGX fibres (:class:`sim.optics.YarnOptics` ``fibre_model="sggx"``,
:mod:`sim.sggx`) has the extinction σ_t(ω) = σ_t · σ(ω) along the direction of travel ω
(:meth:`sim.periodic_geometry.PeriodicGeometry.extinction`: in free flights, shadow rays and so the
exact T_b) and the specular flakes' phase function, drawn by :func:`sim.sggx.specular_sample` (weight
1) and evaluated by :func:`sim.sggx.specular_eval` in next-event estimates, with wi = −d_in and
wo = d_out; the albedo weights the walk as in an HG medium. By default each yarn has one fibre axis,
its system's direction turned by its twist (:func:`sim.optics.fibre_axis`); σ_t is then constant
along a straight segment in one medium, so a flight draws its distance exactly from exp(−σ_t(ω) t),
as in an HG medium. Where the axis follows the crimp (``fibre_crimp="on"``,
:attr:`sim.scene.TracerScene.fibre_crimp`) it is the centreline's tangent at the point turned by the
twist (:func:`sim.optics.crimped_axis`), or where the fibres wind on helices about the centreline
(``fibre_helix="on"``, :attr:`sim.scene.TracerScene.fibre_helix`) that tangent turned about the
section's normal by an angle growing with the radius (:func:`sim.optics.helix_axis`; the media are
flagged in the crimp's tables, so the same paths serve both), σ_t(ω, x) varies along a segment: a flight then draws
tentative collisions from the majorant σ_t ≥ σ_t(ω, x) (σ(ω) ≤ 1, :mod:`sim.sggx`) and keeps each with
probability σ_t(ω, x)/σ_t (delta tracking; a rejected one is a null collision the flight goes on
from, :func:`_flight`), shadow rays weight by ratio tracking and the deterministic transmittances
(the exact T_b, the shared lights' densities) integrate σ_t by quadrature (:mod:`sim.shadow`). With
shared lights the first-collision density of light j carries σ(l_j) and its phase values are the
flakes' (:func:`_first_vertex`, :func:`_fibre_first_vertex`: with crimp or helix, each walk's own axis at x₁).
Where a fraction q of a fibre medium's flakes is diffuse (``fibre_diffuse``,
:attr:`sim.scene.TracerScene.fibre_diffuse`) its phase function is (1 − q) × the specular flakes' + q ×
the diffuse flakes': a scattering picks the diffuse lobe with probability q (:func:`sim.sggx.diffuse_sample`;
each lobe's draw exact, weight 1), a next-event estimate takes the diffuse lobe's unbiased one-sample
value ⟨o, m⟩⁺/π, m drawn from D_wi once per collision by fresh uniforms (:func:`_diffuse_flakes`), and
the shared walks draw d₁ there from a defensive mixture of known density (:func:`_diffuse_first_vertex`).
A scene without fibre media traces the HG kernels unchanged, one without crimped media the
fixed-axis kernels, and one without diffuse flakes the specular ones.

**Colour channels.** A scene with per-channel albedo tables
(:attr:`sim.scene.TracerScene.albedo_channels`, K of them: an RGB variant's draft colours,
:mod:`sim.colour`) is traced with K weights per photon on ONE walk: the albedo does not steer
the walk, it only scales its weight. The weight ``w`` that plays the roulette is the reference
channel's (each medium's largest albedo), and channel k carries ``w · ratio_k``, its ratio
multiplied by albedo_k / albedo_ref at each collision (:func:`_absorb`): unbiased for every
channel, and a channel equal to the reference keeps ratio 1 exactly, so equal channels give the
one-channel numbers bit for bit. Every estimator tallies each channel
(``tally[(photon C + camera) K + k]``); :class:`Tally` then reports the channel mean in its
usual fields and each channel in ``f_channels`` etc. Survival absorption decides a photon's
fate by one albedo and refuses channels.

**Coating.** A scene with a coating (:class:`sim.optics.Coating`) reflects a ray reaching a yarn
surface with the film's reflectance R(cos) (:func:`sim.optics.film_reflectance`) and lets it cross
unbent otherwise (:func:`_flight`). A reflection is a *surface event*: a collision of albedo 1 whose
phase function is the gloss lobe about the mirror direction on the photon's side
(:func:`sim.phase.gloss_lobe_eval`), with its own next-event estimate, so every path ends in a
shadow ray as in a medium. A shadow ray's transmittance carries 1 − R at each surface it crosses
(:mod:`sim.shadow`): the straight path is the one reflected nowhere. A photon reflected but never
scattered in a medium is scattered light T, not T_b. With shared lights a surface event at the first
collision is weighted for every light by its density and gloss lobe (:func:`_first_vertex`).

**Surface.** A scene whose yarns have a dielectric surface (:class:`sim.optics.Surface`) ends every
flight that reaches a yarn surface there, from outside or inside, in a surface event (:func:`_flight`):
albedo 1, its "phase function" the rough dielectric BSDF's f |o · n| (:func:`sim.dielectric.evaluate`,
wi = −d), its scattering the BSDF's sample (:func:`_surface_scatter`: reflected on the photon's side or
refracted into the medium across, the weight times the sample's G1 ≤ 1, the rest booked as absorbed:
the masking loss of the single-scattering microfacet model). Its next-event estimate starts each
shadow ray on the side the camera direction leaves into (:func:`_shadow_start`), and a shadow ray
that reaches a yarn surface carries 0 (:mod:`sim.shadow`: light crossing it is bent). So a
collision inside a yarn sends nothing straight out: the light leaves through the estimates of the
surface events at which it exits, and T_b is the light through the gaps. With shared lights a surface
event at the first collision is weighted for every light by its density per unit area (|l_j · n| Tr /
cos θ_j) and its BSDF value towards d₁, against the density d₁ was drawn with under each light's beam
(:func:`_dielectric_first_vertex`).

Walks are bounded: a photon still alive after ``max_collisions`` collisions is
booked as absorbed and reported in :attr:`Tally.truncated` (the results that carry it judge
it with :func:`sim.truncation.check_truncated`: a warning above 1e-4, an error above 1e-2).
Media whose free path float32 cannot resolve at the tile's coordinates are refused
before tracing (:meth:`sim.periodic_geometry.PeriodicGeometry.check_free_paths`). Photons leaving through
the front are reflection R, through the back transmission: T if scattered at least
once, :attr:`Tally.t_ballistic_sampled` if not. Per photon,
R + T + T_b + A = 1 exactly with ``absorption="survival"`` and in expectation with
``"weight"`` (Russian roulette).

Each photon tallies into its own row of a (photons, cameras) array (no atomic
contention between lanes); the rows give the means and the photon-to-photon
standard errors.

Random numbers: one :class:`mitsuba.PCG32` stream per lane, the state and sequence
derived from ``seed`` (same seed and variant -> same numbers).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from sim.variant import prepare_llvm

prepare_llvm()  # before Dr.Jit loads: it must pick libLLVM >= 16

import drjit as dr
import mitsuba as mi
import numpy as np

from sim import dielectric
from sim.optics import film_reflectance
from sim.phase import gloss_lobe_eval, gloss_lobe_sample, hg_eval, hg_sample
from sim.periodic_geometry import PeriodicGeometry
from sim.sggx import (INV_PI, diffuse_sample, fibre_matrix, projected_area, sample_visible_normal, specular_eval,
                      specular_sample)
from sim.shadow import transmittance
from weave.errors import InputError

#: Weight below which Russian roulette plays (absorption="weight").
RR_WEIGHT = 0.1
#: Default transmittance below which shadow rays play Russian roulette.
SHADOW_ROULETTE = 0.1
#: Default bound on collisions per photon.
MAX_COLLISIONS = 20000
#: Default shadow rays per collision past the first NEE_FULL_COLLISIONS (None: every camera;
#: "auto": NEE_CAMERA_FRACTION of them), chosen by figure of merit (bench/bench_nee_subsets.py):
#: subsets drawn by the cameras' unoccluded values at every collision beat every camera, uniform
#: subsets and subsets past the first collision only; whole sweeps with 8 to 20 of the 40 OGM-3
#: cameras take about the same time, and fewer skew small batches' error bars more.
NEE_CAMERAS = "auto"
#: With ``nee_cameras="auto"``: this fraction of the cameras (12 of the 40 OGM-3 ones), where
#: there are at least NEE_SUBSET_MIN_CAMERAS of them (fewer: every camera, the gain is small).
NEE_CAMERA_FRACTION = 0.3
NEE_SUBSET_MIN_CAMERAS = 20
#: Default number of first collisions of a photon that send shadow rays to every camera (the
#: first collision gains no more from all of them than the later ones do: ibid.).
NEE_FULL_COLLISIONS = 0
#: Default way of choosing the subset: "phase" (by unoccluded value p(d·ω)/|cos|) or "uniform".
NEE_SAMPLING = "phase"
NEE_SAMPLINGS = ("phase", "uniform")
#: Shared walks whose first collision is a coating's surface event, per block of the numpy sum
#: over (walks, lights, cameras) that weights their first next-event estimate (:func:`_shared_f_moments`).
SURFACE_BLOCK = 64
#: Shared walks whose first collision is a dielectric surface event, per evaluation of their BSDF values
#: towards the cameras (one kernel launch: :func:`_dielectric_first_vertex`; 1024 × 48 lights × 80 cameras
#: is 31 MB in float64).
DIELECTRIC_CHUNK = 16 * SURFACE_BLOCK
#: Stream of the numpy generator (with the trace's seed) that draws the diffuse flakes' normals of the
#: shared walks' first vertices (:func:`_diffuse_first_vertex`).
DIFFUSE_STREAM = 0x5D1FF
#: Largest photons × cameras of one launch (its per-photon tally: 1 GiB of float32).
MAX_TALLY = 2**28
ESTIMATORS = ("nee", "bins")
LIGHT_MODES = ("separate", "shared")
ABSORPTION_MODES = ("weight", "survival")


@dataclass
class Tally:
    """Result of :func:`trace`.

    Attributes
    ----------
    f_scattered : (L, C) float, sr⁻¹
        Scattered BSSTDF (camera z < 0) / BRDF (camera z > 0) per light and camera.
    f_stderr : (L, C) float, sr⁻¹
        Its standard error from the photon-to-photon spread (photons are independent).
    R, T, A : (L,) float
        Hemispherical reflectance, scattered transmittance, absorptance.
    t_ballistic_sampled : (L,) float
        Fraction of photons that left through the back without a collision.
    R_stderr, T_stderr, A_stderr : (L,) float
        Standard errors of R, T (scattered) and A.
    truncated : (L,) float
        Weight of walks cut at ``max_collisions`` (included in A).
    photons : int
        Photons per light direction.
    segments : int
        Ray segments (ray-scene intersections) traced in all, shadow rays included.
    seconds : float
        Wall time of the kernel (compilation included on a first call).
    t_ballistic_stderr : (L,) float or None
        Standard error of ``t_ballistic_sampled``.
    f_channels, f_channels_stderr : (L, C, K) float or None, sr⁻¹
        With K > 1 colour channels (:attr:`sim.scene.TracerScene.albedo_channels`): f and its
        standard error per channel (:data:`sim.colour.CHANNELS` order); ``f_scattered``,
        ``R``, ``T``, ``A`` (and their errors) are then the channel mean. None for one channel.
    R_channels, T_channels, A_channels : (L, K) float or None
        R, T (scattered) and A per channel.
    """

    f_scattered: np.ndarray
    f_stderr: np.ndarray
    R: np.ndarray
    T: np.ndarray
    A: np.ndarray
    t_ballistic_sampled: np.ndarray
    R_stderr: np.ndarray
    T_stderr: np.ndarray
    A_stderr: np.ndarray
    truncated: np.ndarray
    photons: int
    segments: int
    seconds: float
    t_ballistic_stderr: np.ndarray | None = None
    f_channels: np.ndarray | None = None
    f_channels_stderr: np.ndarray | None = None
    R_channels: np.ndarray | None = None
    T_channels: np.ndarray | None = None
    A_channels: np.ndarray | None = None


def check_unit_dirs(v, name: str, front: bool | None) -> np.ndarray:
    """Validate an (n, 3) array of unit vectors; ``front`` True: z > 0 required, None: z != 0."""
    v = np.asarray(v, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise InputError(f"{name} must be a non-empty (n, 3) array, got shape {v.shape}", section=name)
    if not np.all(np.isfinite(v)):
        raise InputError(f"{name} must be finite", section=name)
    if not np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-6):
        raise InputError(f"{name} must be unit vectors", section=name)
    if front and not np.all(v[:, 2] > 1e-6):
        raise InputError(f"{name} must point to the front side (z > 0)", section=name)
    if front is None and not np.all(np.abs(v[:, 2]) > 1e-6):
        raise InputError(f"{name} must not lie in the sample plane (|z| > 0)", section=name)
    return v


def _splitmix64(x: int) -> int:
    """A 64-bit mix of ``x`` (decorrelates PCG32 seeds of neighbouring integers)."""
    x = (x + 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    return x ^ (x >> 31)


def _rng(n: int, seed: int):
    """Per-lane PCG32 streams whose state and sequence both depend on ``seed``."""
    state = dr.opaque(mi.UInt64, _splitmix64(2 * seed))
    seq = dr.opaque(mi.UInt64, _splitmix64(2 * seed + 1))
    return mi.PCG32(n, state, seq)


def dirs_to_vector3f(v: np.ndarray):
    """(n, 3) numpy directions as an evaluated Dr.Jit Vector3f (data, not literals in the kernel)."""
    return mi.Vector3f(*(mi.Float(np.ascontiguousarray(v[:, axis], dtype=np.float32)) for axis in range(3)))


@dr.syntax
def _flight(geo, p, d, medium, rng, active):
    """Free flight from ``p`` along ``d`` to the next collision or out of the cloth.

    Across as many segments as it takes: a distance drawn per segment from its medium's σ_t
    (gaps, σ_t = 0, are crossed without collision); in a medium whose fibre axis follows the crimp
    from its majorant, a tentative collision kept with probability σ_t(d, x) / majorant, else the
    flight goes on from that point (delta tracking). With a coating (``geo.coating_index``), a
    ray reaching a yarn surface is reflected there with the film's reflectance: a *surface
    event*, which ends the flight like a collision, on the side it came from and in its medium.
    With a dielectric surface (``geo.surface_index``) every ray reaching a yarn surface ends its
    flight there in a surface event (on its side, in its medium; the walk then reflects or refracts it).
    Returns ``(p, medium, collide, escaped, surface, normal, segments, across)``: the collision point
    (or the point of escape) and its medium, whether the lane collided or left through an escape
    plane, whether its collision is a surface event and, for one, the surface normal (the coating's:
    on the photon's side; the dielectric surface's: the outward one, out of the yarn), the segments
    traced and, at a dielectric surface event, the medium on the surface's other side (else ``medium``).
    """
    collide = mi.Bool(False)
    escaped = mi.Bool(False)
    surface = mi.Bool(False)
    normal = mi.Vector3f(0.0)
    segs = mi.UInt32(0)
    across = mi.UInt32(medium)
    flying = mi.Bool(active)
    while dr.hint(flying, label="free flight"):
        t_end, seg_medium, next_medium, hit, esc, n_hit = geo.segment(p, d, medium, flying)
        segs += 1
        sigma = geo.extinction(seg_medium, d, flying)
        crimped = mi.Bool(False)
        if dr.hint(geo.crimp is not None, mode="scalar"):
            # delta tracking where the fibre axis follows the crimp: a tentative collision drawn from the
            # majorant, kept with probability σ_t(d, x) / majorant, else a null collision the flight goes on from
            crimped = flying & geo.crimped(seg_medium, flying)
            sigma = dr.select(crimped, geo.majorant(seg_medium, crimped), sigma)
        u = rng.next_float32(flying)
        t_coll = dr.select(sigma > 0, -dr.log(1.0 - u) * dr.rcp(sigma), dr.inf)
        here = t_coll < t_end
        gone = ~here & esc
        reached = mi.Bool(here)
        null = mi.Bool(False)
        if dr.hint(geo.crimp is not None, mode="scalar"):
            tentative = crimped & here
            x = geo.wrap(p + d * t_coll)
            null = tentative & (rng.next_float32(tentative) * sigma >= geo.extinction(seg_medium, d, tentative, x))
            here &= ~null
        towards = d
        if dr.hint(geo.coating_index is not None, mode="scalar"):
            at_surface = flying & ~reached & hit
            cos_i = dr.dot(d, n_hit)
            reflect = at_surface & (rng.next_float32(at_surface)
                                    < film_reflectance(dr.abs(cos_i), geo.coating_kernel[0], dr.sqrt))
            side = dr.select(cos_i < 0, n_hit, -n_hit)  # the normal on the side the photon came from
            normal = dr.select(reflect, side, normal)
            towards = dr.select(reflect, side, d)       # the end point stays on that side
            next_medium = dr.select(reflect, seg_medium, next_medium)
            surface |= reflect
            here |= reflect
        if dr.hint(geo.surface_index is not None, mode="scalar"):
            # a dielectric boundary: every crossing is a surface event, the photon held on its side
            at_surface = flying & ~reached & hit
            normal = dr.select(at_surface, n_hit, normal)
            towards = dr.select(at_surface, _facing(d, n_hit), d)
            across = dr.select(at_surface, next_medium, across)
            next_medium = dr.select(at_surface, seg_medium, next_medium)
            surface |= at_surface
            here |= at_surface
        inside = (here & ~surface) | null  # a collision in the medium, or a null one: the flight stops there
        p = dr.select(inside, geo.wrap(p + d * t_coll), geo.advance(p, d, t_end, hit, n_hit, towards))
        medium = dr.select(inside, seg_medium, next_medium)
        collide |= flying & here
        escaped |= flying & gone
        flying &= ~here & ~gone
    across = dr.select(surface, across, medium)
    return p, medium, collide, escaped, surface, normal, segs, across


def _vertex_media(geo, medium, collide, surface):
    """``(albedo, channel albedos, g)`` at the collisions: the medium's, and at a coating's or a
    dielectric surface's surface event albedo 1 in every channel (neither absorbs)."""
    albedo = dr.gather(mi.Float, geo.albedo, medium, collide)
    channel_albedo = tuple(dr.gather(mi.Float, table, medium, collide) for table in geo.albedo_channels)
    g = dr.gather(mi.Float, geo.g, medium, collide)
    if geo.coating_index is not None or geo.surface_index is not None:
        albedo = dr.select(surface, 1.0, albedo)
        channel_albedo = tuple(dr.select(surface, 1.0, a) for a in channel_albedo)
    return albedo, channel_albedo, g


def _vertex_fibres(geo, medium, collide, p):
    """``(is_fibre, S)`` at the collisions ``p`` (:meth:`sim.periodic_geometry.PeriodicGeometry.fibre_media`:
    the axis there where it follows the crimp), None where the scene has no SGGX fibre media."""
    return None if geo.fibres is None else geo.fibre_media(medium, collide, p)


def _diffuse_flakes(geo, fibre, medium, collide, d, rng):
    """``fibre`` (:func:`_vertex_fibres`) and, where the scene has diffuse flakes (``geo.diffuse``), their
    fraction q at the collisions and a normal m drawn from D_wi (wi = −d) by two fresh uniforms (drawn
    at collisions in a medium with q > 0 only): the next-event estimates' one-sample value of the
    diffuse flakes towards any camera o, ⟨o, m⟩⁺ / π (:func:`sim.sggx.diffuse_eval`; one m for every
    camera of the collision, so that the subsets' totals and cumulative sums agree, :func:`_walk`)."""
    if fibre is None or geo.diffuse is None:
        return fibre
    q = dr.gather(mi.Float, geo.diffuse, medium, collide)
    lanes = collide & fibre[0] & (q > 0)
    return fibre + (q, sample_visible_normal(fibre[1], -d, rng.next_float32(lanes), rng.next_float32(lanes)))


def _diffuse_uniforms(fibre, scatter, rng):
    """``(pick, u3, u4)`` for the scatterings in media with diffuse flakes (:func:`_scattered`), drawn
    there only; None where the scene has none."""
    if fibre is None or len(fibre) == 2:
        return None
    lanes = scatter & fibre[0] & (fibre[2] > 0)
    return tuple(rng.next_float32(lanes) for _ in range(3))


def _phase(geo, d, o, g, surface, normal, fibre=None):
    """Scattering density (sr⁻¹) from ``d`` towards ``o`` at the collisions: HG(g) in a medium, the
    SGGX specular flakes' (:func:`sim.sggx.specular_eval`, wi = −d, wo = o) in a fibre medium
    (``fibre``: :func:`_vertex_fibres`), there with diffuse flakes (:func:`_diffuse_flakes`) the mixture
    (1 − q) specular + q ⟨o, m⟩⁺ / π (an unbiased estimate), the coating's gloss lobe
    (:func:`sim.phase.gloss_lobe_eval`) at a surface event, or a dielectric surface's f |o · n|
    (:func:`sim.dielectric.evaluate`, wi = −d, n the outward normal)."""
    value = hg_eval(dr.dot(d, o), g)
    if fibre is not None:
        flakes = specular_eval(fibre[1], -d, o)
        if len(fibre) > 2:
            q, m = fibre[2], fibre[3]
            flakes = dr.select(q > 0, (1.0 - q) * flakes + q * dr.maximum(dr.dot(o, m), 0.0) * INV_PI, flakes)
        value = dr.select(fibre[0], flakes, value)
    if geo.coating_index is not None:
        lobe = gloss_lobe_eval(dr.dot(o, d), dr.dot(o, normal), dr.dot(d, normal), geo.coating_kernel[1])
        value = dr.select(surface, lobe, value)
    if geo.surface_index is not None:
        bsdf = dielectric.evaluate(-d, o, normal, *geo.surface_kernel)
        value = dr.select(surface, bsdf, value)
    return value


def _facing(d, normal):
    """The surface normal on the side a photon travelling along ``d`` arrives from (``normal`` or −normal)."""
    return dr.select(dr.dot(d, normal) < 0, normal, -normal)


def _shadow_start(geo, p, o, d, medium, surface, normal, across):
    """``(p, medium)`` a shadow ray towards ``o`` starts from: the collision's, and at a dielectric
    surface event the point and medium on the side ``o`` leaves into (across the surface where o
    refracts: :meth:`sim.periodic_geometry.PeriodicGeometry.cross`)."""
    if geo.surface_index is None:
        return p, medium
    side = _facing(d, normal)
    through = surface & (dr.dot(o, side) < 0)
    return dr.select(through, geo.cross(p, side), p), dr.select(through, across, medium)


def _surface_scatter(geo, d, new, p, medium, across, normal, lanes, rng):
    """A dielectric surface's scattering at ``lanes`` (:func:`sim.dielectric.sample`, wi = −d, by three
    fresh uniforms): ``(new, weight, p, medium)``, there the new direction (elsewhere ``new``), the
    sample's weight G1 ≤ 1 (1 elsewhere; 1 − G1 is light the microfacets' masking turns away) and, where
    the photon refracted, the point and medium across the surface."""
    u1, u2, u3 = (rng.next_float32(lanes) for _ in range(3))
    drawn, weight = dielectric.sample(-d, normal, *geo.surface_kernel, u1, u2, u3)
    side = _facing(d, normal)
    through = lanes & (dr.dot(drawn, side) < 0)
    return (dr.select(lanes, drawn, new), dr.select(lanes, weight, 1.0), dr.select(through, geo.cross(p, side), p),
            dr.select(through, across, medium))


def _scattered(geo, d, g, surface, normal, u1, u2, fibre=None, diffuse=None):
    """A new direction at the collisions, from HG(g) in a medium, from the SGGX specular flakes
    (:func:`sim.sggx.specular_sample`, weight 1) in a fibre medium or from the gloss lobe at a surface event.
    With diffuse flakes (``diffuse``: :func:`_diffuse_uniforms`) a fibre medium's lobe is picked, the
    diffuse one (:func:`sim.sggx.diffuse_sample`) with probability q: each lobe's draw is exact, so the
    weight stays 1."""
    new = hg_sample(d, g, u1, u2)
    if fibre is not None:
        flakes = specular_sample(fibre[1], -d, u1, u2)
        if diffuse is not None:
            pick, u3, u4 = diffuse
            flakes = dr.select(pick < fibre[2], diffuse_sample(fibre[1], -d, u1, u2, u3, u4), flakes)
        new = dr.select(fibre[0], flakes, new)
    if geo.coating_index is not None:
        new = dr.select(surface, gloss_lobe_sample(d, normal, geo.coating_kernel[1], u1, u2), new)
    return new


@dr.syntax
def _walk(geo, p, d, medium, w, ratio, depth, active, rng, cams, n_cams, tally, estimator, absorption, cos_aperture,
          max_collisions, shadow_roulette, nee_sampling, nee_cameras, nee_full_collisions):
    """Trace the photons from their present state to their ends.

    A photon at ``p`` (mm) in ``medium``, travelling along ``d`` with weight ``w`` and channel
    weight ratios ``ratio`` (K of them, :func:`_absorb`) after ``depth`` collisions (a fresh
    photon: above the cloth, ``geo.empty``, 1, (1,) * K, 0). Tallies channel k of camera c into
    ``tally[(lane C + c) K + k]``; returns per-lane (R, T, T_b, A, truncated, segments), R, T, A
    and truncated as tuples of K channels.

    ``estimator``, ``absorption``, ``cos_aperture``, ``max_collisions``,
    ``shadow_roulette``, ``nee_cameras`` (None: every camera at every collision) and
    ``nee_full_collisions`` are fixed while the kernel is traced; everything else is a
    Dr.Jit array.
    """
    n_cams_f = mi.Float(n_cams)
    lane = dr.arange(mi.UInt32, dr.width(p))
    inv_cone = 1.0 / (2.0 * np.pi * (1.0 - cos_aperture))
    K = len(geo.albedo_channels)       # colour channels (fixed while the kernel is traced)
    zero = tuple(mi.Float(0.0) for _ in range(K))
    medium = mi.UInt32(medium)         # medium the photon is in
    w = mi.Float(w)                    # photon weight (the reference channel's: it plays the roulette)
    ratio = tuple(mi.Float(r) for r in ratio)  # per channel: its weight / w
    depth = mi.UInt32(depth)           # collisions so far
    active = mi.Bool(active)           # still travelling
    R = zero                           # per channel: weight left through the front
    T = zero                           # per channel: weight left through the back after scattering
    t_ballistic = mi.Float(0.0)        # weight left through the back unscattered (every channel's)
    A = zero                           # per channel: weight absorbed
    trunc = zero                       # per channel: weight cut at max_collisions (part of A)
    segs = mi.UInt32(0)                # ray segments traced by this lane

    while dr.hint(active, label="photon walk"):
        # Free flight to the next collision; an escape is reflection through the front,
        # transmission through the back (ballistic if never scattered)
        p, medium, collide, esc, surface, normal, s, across = _flight(geo, p, d, medium, rng, active)
        segs += s
        R = tuple(dr.select(esc & (d.z > 0), R[k] + w * ratio[k], R[k]) for k in range(K))
        T = tuple(dr.select(esc & (d.z < 0) & (depth > 0), T[k] + w * ratio[k], T[k]) for k in range(K))
        t_ballistic = dr.select(esc & (d.z < 0) & (depth == 0), t_ballistic + w, t_ballistic)
        if dr.hint(estimator == "bins", mode="scalar"):
            # Baseline: scattered photons leaving inside an aperture cone, per cone solid angle
            count = esc & (depth > 0)
            c = dr.select(count, 0, n_cams)
            while dr.hint(c < n_cams, label="bins"):
                o = dr.gather(mi.Vector3f, cams, c)
                inside = dr.dot(d, o) >= cos_aperture
                for k in range(K):
                    dr.scatter_add(tally, (w * ratio[k]) * inv_cone / dr.abs(o.z), (lane * n_cams + c) * K + k,
                                   inside)
                c += 1
        active &= collide

        albedo, channel_albedo, g = _vertex_media(geo, medium, collide, surface)
        fibre = _diffuse_flakes(geo, _vertex_fibres(geo, medium, collide, p), medium, collide, d, rng)

        if dr.hint(estimator == "nee", mode="scalar"):
            # Next-event estimation: the expected scattered radiance towards the cameras
            # (module docstring), towards all of them or, past the first nee_full_collisions
            # collisions, towards a subset of nee_cameras (see trace)
            if dr.hint(nee_sampling == "all", mode="scalar"):
                c = dr.select(collide, 0, n_cams)
                while dr.hint(c < n_cams, label="nee"):
                    o = dr.gather(mi.Vector3f, cams, c)
                    start, start_medium = _shadow_start(geo, p, o, d, medium, surface, normal, across)
                    tr, s = transmittance(geo, start, o, start_medium, True, rng, shadow_roulette)
                    segs += s
                    for k in range(K):
                        value = ((w * ratio[k]) * channel_albedo[k] * _phase(geo, d, o, g, surface, normal, fibre) * tr
                                 / dr.abs(o.z))
                        dr.scatter_add(tally, value, (lane * n_cams + c) * K + k, value > 0)
                    c += 1
            else:
                full = depth < nee_full_collisions
                count = dr.select(collide, dr.select(full, n_cams, nee_cameras), 0)
                u = dr.select(full, 0.0, rng.next_float32(collide))
                total = mi.Float(0.0)  # unoccluded value summed over the cameras ("phase")
                c = mi.UInt32(0)       # camera reached along the cumulative sum ("phase")
                cum = mi.Float(0.0)    # cumulative unoccluded value up to camera c ("phase")
                if dr.hint(nee_sampling == "phase", mode="scalar"):
                    # the subset is drawn with probabilities v_c / V, stratified along their
                    # cumulative sum (v_c the unoccluded value p / |cos|, V their total)
                    k = dr.select(collide & ~full, 0, n_cams)
                    while dr.hint(k < n_cams, label="nee total"):
                        o = dr.gather(mi.Vector3f, cams, k)
                        total += _phase(geo, d, o, g, surface, normal, fibre) / dr.abs(o.z)
                        k += 1
                    o = dr.gather(mi.Vector3f, cams, c)
                    cum = _phase(geo, d, o, g, surface, normal, fibre) / dr.abs(o.z)
                j = mi.UInt32(0)
                while dr.hint(j < count, label="nee"):
                    if dr.hint(nee_sampling == "phase", mode="scalar"):
                        # the camera whose cumulative value first reaches (j + u) / K of the total
                        target = (mi.Float(j) + u) * (total * (1.0 / nee_cameras))
                        seek = ~full & (cum < target) & (c < n_cams - 1)
                        while dr.hint(seek, label="nee seek"):
                            c += 1
                            o = dr.gather(mi.Vector3f, cams, c)
                            cum += _phase(geo, d, o, g, surface, normal, fibre) / dr.abs(o.z)
                            seek &= (cum < target) & (c < n_cams - 1)
                        cam = dr.select(full, j, c)
                    else:
                        # stratified uniform subset: camera floor((j + u) C / K)
                        cam = dr.minimum(mi.UInt32((mi.Float(j) + u) * (n_cams_f * (1.0 / nee_cameras))), n_cams - 1)
                        cam = dr.select(full, j, cam)
                    o = dr.gather(mi.Vector3f, cams, cam)
                    start, start_medium = _shadow_start(geo, p, o, d, medium, surface, normal, across)
                    tr, s = transmittance(geo, start, o, start_medium, True, rng, shadow_roulette)
                    segs += s
                    unoccluded = _phase(geo, d, o, g, surface, normal, fibre) / dr.abs(o.z)
                    if dr.hint(nee_sampling == "phase", mode="scalar"):
                        weighted = dr.select(full, unoccluded, total * (1.0 / nee_cameras))
                    else:
                        weighted = dr.select(full, unoccluded, unoccluded * (n_cams_f * (1.0 / nee_cameras)))
                    for k in range(K):
                        value = (w * ratio[k]) * channel_albedo[k] * weighted * tr
                        dr.scatter_add(tally, value, (lane * n_cams + cam) * K + k, value > 0)
                    j += 1

        # Absorption and scattering (Russian roulette on low weights)
        w, ratio, depth, A, trunc, scatter = _absorb(w, ratio, depth, A, trunc, collide, albedo, channel_albedo, rng,
                                                     absorption, max_collisions)
        active &= scatter

        # Scattering: a new direction from the medium's phase function (HG, or the fibres' flakes)
        u1 = rng.next_float32(scatter)
        u2 = rng.next_float32(scatter)
        diffuse = _diffuse_uniforms(fibre, scatter, rng)
        new = _scattered(geo, d, g, surface, normal, u1, u2, fibre, diffuse)
        if dr.hint(geo.surface_index is not None, mode="scalar"):
            # at a dielectric surface: reflected or refracted (into the medium across), weighted by G1 (the
            # masking loss booked as absorbed in every channel)
            new, weight, p, medium = _surface_scatter(geo, d, new, p, medium, across, normal, scatter & surface, rng)
            A = tuple(A[k] + (w * ratio[k]) * (1.0 - weight) for k in range(K))
            w = w * weight
        d = dr.select(scatter, new, d)

    return R, T, t_ballistic, A, trunc, segs


def _absorb(w, ratio, depth, A, trunc, collide, albedo, channel_albedo, rng, absorption, max_collisions):
    """Absorption at a collision: returns ``(w, ratio, depth, A, trunc, scatter)``.

    ``absorption="weight"`` books ``w (1 − albedo)`` as absorbed and goes on with
    ``w · albedo``, Russian roulette below :data:`RR_WEIGHT` (unbiased: survivors carry
    RR_WEIGHT); ``"survival"`` absorbs the whole photon with probability 1 − albedo. A walk
    past ``max_collisions`` is cut (booked in A and in ``trunc``). ``scatter``: the lanes
    that go on to scatter.

    Colour channels (``channel_albedo``, ``ratio``, ``A`` and ``trunc`` tuples of K): ``w`` is
    the reference weight, multiplied by the reference albedo (the largest channel's), and
    channel k's weight is ``w · ratio[k]``: its ratio takes the factor albedo_k / albedo, so
    each channel's weight is multiplied by its own albedo, and the roulette on ``w`` leaves
    every channel's expectation unchanged. A channel whose albedo equals the reference keeps
    its ratio exactly (1: the numbers of a one-channel walk). Survival absorption has one
    albedo only (:func:`trace` refuses channels with it).
    """
    K = len(channel_albedo)
    depth = dr.select(collide, depth + 1, depth)
    if absorption == "weight":
        A = tuple(dr.select(collide, A[k] + (w * ratio[k]) * (1.0 - channel_albedo[k]), A[k]) for k in range(K))
        w = dr.select(collide, w * albedo, w)
        ratio = tuple(dr.select(collide & (channel_albedo[k] != albedo),
                                ratio[k] * channel_albedo[k] / dr.maximum(albedo, 1e-30), ratio[k])
                      for k in range(K))
        roulette = collide & (w < RR_WEIGHT)
        survive = rng.next_float32(roulette) * RR_WEIGHT < w
        w = dr.select(roulette, dr.select(survive, RR_WEIGHT, 0.0), w)
        alive = ~roulette | survive
    else:
        alive = ~collide | (rng.next_float32(collide) < albedo)
        A = tuple(dr.select(alive, A[k], A[k] + w * ratio[k]) for k in range(K))
    cut = collide & alive & (depth >= max_collisions)
    A = tuple(dr.select(cut, A[k] + w * ratio[k], A[k]) for k in range(K))
    trunc = tuple(dr.select(cut, trunc[k] + w * ratio[k], trunc[k]) for k in range(K))
    return w, ratio, depth, A, trunc, collide & alive & ~cut


@dr.syntax
def _first_vertex(geo, p, k, lights, n_lights, cams, n_cams, rng, shadow_roulette, density, tr_first):
    """Shared-light walks (``lights="shared"``): the first flight and what every light needs at it.

    Lane ``i`` enters at ``p`` along the beam of light ``k[i]`` and flies to its first
    collision x₁. There, for every light j, the density of first collisions its own beam
    would give at x₁ is written to ``density[i L + j]`` up to a common factor:
    ``Tr(x₁ → front along l_j) / cos θ_j`` (a uniform beam over the tile area A along −l_j
    collides at x₁ with density σ_t(x₁) Tr / (A cos θ_j) per unit volume; σ_t(x₁)/A is the
    same for every light, except in a fibre medium, where σ_t(x₁) along −l_j is the table's times
    σ(l_j), so that factor is kept). These transmittances are exact (no roulette: they divide). And the
    transmittance from x₁ to every camera goes to ``tr_first[i C + c]`` (with the shadow
    rays' roulette: unbiased, it only multiplies).

    With a coating, x₁ may be a surface event (:func:`_flight`), whose density (per unit area) for
    light j is ``Tr(x₁ → front along l_j) |l_j · n| R(|l_j · n|) / cos θ_j`` (its beam crosses the
    surface with that projected density and is reflected with the film's reflectance R), and 0
    for a light on the surface's other side; the factor common to every light is again left out.
    With a dielectric surface, where every beam reaching a yarn scatters, it is
    ``Tr(x₁ → front along l_j) |l_j · n| / cos θ_j`` (0 for a light on the other side); Tr carries 0
    where the ray to the light would cross a yarn (:mod:`sim.shadow`).

    Returns ``(p, d, medium, collide, surface, normal, segments, across)``: x₁, the direction it was
    reached along, its medium, whether the lane collided at all (else it left unscattered),
    whether x₁ is a surface event and its surface normal there, the segments and the medium across a
    dielectric surface at x₁ (:func:`_flight`).
    """
    lane = dr.arange(mi.UInt32, dr.width(p))
    d = -dr.gather(mi.Vector3f, lights, k)
    p, medium, collide, _, surface, normal, segs, across = _flight(geo, p, d, mi.UInt32(geo.empty), rng, True)
    j = dr.select(collide, 0, n_lights)
    while dr.hint(j < n_lights, label="light densities"):
        light = dr.gather(mi.Vector3f, lights, j)
        tr, s = transmittance(geo, p, light, medium, True)
        segs += s
        value = tr / light.z
        if dr.hint(geo.fibres is not None, mode="scalar"):
            # in a fibre medium σ_t(x₁) along the beam is the density times σ(l_j): not common to the lights
            fibre, S = geo.fibre_media(medium, collide, p)
            value = dr.select(fibre, value * projected_area(S, light), value)
        if dr.hint(geo.coating_index is not None, mode="scalar"):
            cos_l = dr.dot(light, normal)
            reflected = value * cos_l * film_reflectance(cos_l, geo.coating_kernel[0], dr.sqrt)
            value = dr.select(surface, dr.select(cos_l > 0, reflected, 0.0), value)
        if dr.hint(geo.surface_index is not None, mode="scalar"):
            cos_l = dr.dot(light, normal)  # the outward normal: the beams arrive from outside
            value = dr.select(surface, dr.select(cos_l > 0, value * cos_l, 0.0), value)
        dr.scatter(density, value, lane * n_lights + j)
        j += 1
    c = dr.select(collide, 0, n_cams)
    while dr.hint(c < n_cams, label="first nee"):
        o = dr.gather(mi.Vector3f, cams, c)
        tr, s = transmittance(geo, p, o, medium, True, rng, shadow_roulette)
        segs += s
        dr.scatter(tr_first, tr, lane * n_cams + c)
        c += 1
    return p, d, medium, collide, surface, normal, segs, across


def trace(scene, light_dirs, camera_dirs, photons_per_light: int, seed: int, estimator: str = "nee",
          absorption: str = "weight", aperture_half_angle_deg: float = 1.0,
          max_collisions: int = MAX_COLLISIONS, shadow_roulette: float = SHADOW_ROULETTE,
          nee_cameras: int | str | None = NEE_CAMERAS, nee_full_collisions: int = NEE_FULL_COLLISIONS,
          nee_sampling: str = NEE_SAMPLING, lights: str = "separate") -> Tally:
    """Shoot a uniform parallel beam per light direction through the tile; tally the cameras.

    Parameters
    ----------
    scene : sim.scene.TracerScene
    light_dirs : (L, 3) float
        Unit vectors from the sample towards each light (front: z > 0). The beam
        travels along ``-light_dir``.
    camera_dirs : (C, 3) float
        Unit vectors from the sample towards each camera: z < 0 transmission (back),
        z > 0 reflection (front).
    photons_per_light : int
        Photons per light direction, spread uniformly over the tile.
    seed : int
        Random seed (>= 0).
    estimator : {"nee", "bins"}
        Next-event estimation at every collision, or the bin-counting baseline.
    absorption : {"weight", "survival"}
        Albedo as a weight (with Russian roulette) or as a survival probability.
    aperture_half_angle_deg : float
        Cone half-angle of the bin-counting baseline, degrees.
    max_collisions : int
        Bound on collisions per photon.
    shadow_roulette : float
        Transmittance below which shadow rays play Russian roulette
        (:func:`sim.shadow.transmittance`); 0 traces them to the end.
    nee_cameras : int, "auto" or None
        Shadow rays per collision after the first ``nee_full_collisions`` collisions: a
        random subset of that many camera directions (module docstring). ``"auto"``
        (default): :data:`NEE_CAMERA_FRACTION` of the C cameras where C >=
        :data:`NEE_SUBSET_MIN_CAMERAS`, else every camera. None, or at least C: every camera
        at every collision.
    nee_full_collisions : int >= 0
        Collisions per photon (the first ones) that send a shadow ray to every camera.
    nee_sampling : {"phase", "uniform"}
        How the subset is drawn: by the cameras' unoccluded values or uniformly.
    lights : {"separate", "shared"}
        ``"separate"``: ``photons_per_light`` photons of each light's own beam.
        ``"shared"``: ``photons_per_light`` walks, each serving every light with
        multiple-importance weights (:func:`_trace_shared`; ``estimator="nee"`` only): the
        walk after the first collision is traced once for all L lights.

    Returns
    -------
    Tally
        With a scene of K > 1 colour channels (module docstring) its fields are the channel
        mean and ``f_channels``, ``R_channels``, ... each channel.

    Examples
    --------
    >>> tally = trace(scene, [[0, 0, 1]], [[0, 0, -1]], 4096, seed=1)  # doctest: +SKIP
    >>> tally.f_scattered.shape
    (1, 1)
    """
    light_dirs = check_unit_dirs(light_dirs, "light_dirs", front=True)
    camera_dirs = check_unit_dirs(camera_dirs, "camera_dirs", front=None)
    if estimator not in ESTIMATORS:
        raise InputError(f"estimator must be one of {ESTIMATORS}, got {estimator!r}", section="estimator")
    if absorption not in ABSORPTION_MODES:
        raise InputError(f"absorption must be one of {ABSORPTION_MODES}, got {absorption!r}", section="absorption")
    if int(photons_per_light) < 2:
        raise InputError(f"photons_per_light must be >= 2, got {photons_per_light}", section="photons")
    if int(seed) < 0:
        raise InputError(f"seed must be >= 0, got {seed}", section="seed")
    if not 0.0 < aperture_half_angle_deg < 90.0:
        raise InputError(f"aperture half-angle must lie in (0, 90) degrees, got {aperture_half_angle_deg}",
                         section="aperture")
    if not 0.0 <= shadow_roulette < 1.0:
        raise InputError(f"shadow_roulette must lie in [0, 1), got {shadow_roulette}", section="shadow_roulette")
    if int(max_collisions) < 1:
        raise InputError(f"max_collisions must be >= 1, got {max_collisions}", section="max_collisions")
    if nee_cameras == "auto":
        nee_cameras = (max(1, int(round(NEE_CAMERA_FRACTION * len(camera_dirs))))
                       if len(camera_dirs) >= NEE_SUBSET_MIN_CAMERAS else None)
    if nee_cameras is not None and not (isinstance(nee_cameras, (int, np.integer)) and nee_cameras >= 1):
        raise InputError(f"nee_cameras must be an integer >= 1, 'auto' or None, got {nee_cameras}", section="nee_cameras")
    if nee_sampling not in NEE_SAMPLINGS:
        raise InputError(f"nee_sampling must be one of {NEE_SAMPLINGS}, got {nee_sampling!r}", section="nee_cameras")
    if int(nee_full_collisions) < 0:
        raise InputError(f"nee_full_collisions must be >= 0, got {nee_full_collisions}", section="nee_cameras")
    if lights not in LIGHT_MODES:
        raise InputError(f"lights must be one of {LIGHT_MODES}, got {lights!r}", section="lights")
    if lights == "shared" and estimator != "nee":
        raise InputError("shared-light walks need the next-event estimator (estimator='nee')", section="lights")
    channels = getattr(scene, "channels", 1)
    if channels > 1 and absorption != "weight":
        raise InputError(f"colour channels ({channels}) ride on one walk as weights: they need absorption='weight', "
                         f"not {absorption!r}", section="absorption")
    n_lights, n_cams_py, per = len(light_dirs), len(camera_dirs), int(photons_per_light)
    subset = None if nee_cameras is None or int(nee_cameras) >= n_cams_py else int(nee_cameras)
    n = per if lights == "shared" else n_lights * per
    if n * max(n_cams_py * channels, n_lights) > MAX_TALLY:
        raise InputError(f"{n} photons × {n_cams_py} cameras × {channels} channels exceed one launch "
                         f"({MAX_TALLY} tallies); use batches", section="photons")

    start = time.perf_counter()
    geo = PeriodicGeometry(scene)
    geo.check_free_paths()  # σ_t the walk cannot resolve in float32 here: refused, not traced
    cams = dirs_to_vector3f(camera_dirs)
    n_cams = dr.opaque(mi.UInt32, n_cams_py)
    walk_settings = (estimator, absorption, float(np.cos(np.radians(aperture_half_angle_deg))), int(max_collisions),
                     float(shadow_roulette), nee_sampling if subset else "all", subset or 0, int(nee_full_collisions))
    if lights == "shared":
        stats, segments = _trace_shared(geo, light_dirs, camera_dirs, cams, n_cams, per, int(seed), walk_settings)
    else:
        stats, segments = _trace_separate(geo, light_dirs, cams, n_cams, n_cams_py, per, int(seed), walk_settings)
    mean, per_channel = stats
    (f_mean, f_err), (R_m, R_e), (T_m, T_e), (A_m, A_e), (t_b, t_b_e), (trunc, _) = mean
    extra = {}
    if channels > 1:  # channel k's moments last: (L, C, K) and (L, K)
        f_k, R_k, T_k, A_k = ([m[i] for m in per_channel] for i in range(4))
        extra = dict(f_channels=np.stack([m for m, _ in f_k], axis=-1),
                     f_channels_stderr=np.stack([e for _, e in f_k], axis=-1),
                     R_channels=np.stack([m for m, _ in R_k], axis=-1),
                     T_channels=np.stack([m for m, _ in T_k], axis=-1),
                     A_channels=np.stack([m for m, _ in A_k], axis=-1))
    return Tally(f_scattered=f_mean, f_stderr=f_err, R=R_m, T=T_m, A=A_m, t_ballistic_sampled=t_b,
                 R_stderr=R_e, T_stderr=T_e, A_stderr=A_e, truncated=trunc, photons=per,
                 segments=segments, seconds=time.perf_counter() - start, t_ballistic_stderr=t_b_e, **extra)


def _mean_err(x, axis: int = 1):
    """Mean over photons and its standard error (photons independent; NaN entries: not samples).

    Without NaN (a C-ordered array) the sums :func:`numpy.nanmean` and :func:`numpy.nanstd` make,
    in their order, without their masked copies: the same numbers, in a third of the passes."""
    n = np.sum(~np.isnan(x), axis=axis)
    if not (x.flags.c_contiguous and x.size and n.min() == x.shape[axis]):
        return np.nanmean(x, axis=axis), np.nanstd(x, axis=axis, ddof=1) / np.sqrt(n)
    count = x.shape[axis]
    mean = np.sum(x, axis=axis, keepdims=True) / count
    deviation = x - mean
    np.multiply(deviation, deviation, out=deviation)
    return np.squeeze(mean, axis=axis), np.sqrt(np.sum(deviation, axis=axis) / (count - 1)) / np.sqrt(n)


def _channel_mean(xs):
    """The mean of per-channel arrays ``xs``; one channel: itself, exactly (a mono trace's numbers)."""
    return xs[0] if len(xs) == 1 else sum(xs) / len(xs)


def _channel_moments(moments, f, R, T, A, t_ballistic, trunc):
    """``(moments of the channel mean, [moments of channel k])`` of per-photon values.

    ``f`` (..., K) and R, T, A, truncated as lists of K per-photon arrays; ``moments(x)`` gives
    (mean, stderr) of one. The channel mean's moments come from its per-photon values (so its
    error is that of the mean, not a combination of the channels' errors); with K = 1 it is the
    channel itself. Returns per channel (f, R, T, A) moments.
    """
    mean = _channel_mean
    K = f.shape[-1]
    overall = (moments(mean([f[..., k] for k in range(K)])), moments(mean(R)), moments(mean(T)), moments(mean(A)),
               moments(t_ballistic), moments(mean(trunc)))
    channels = [(moments(f[..., k]), moments(R[k]), moments(T[k]), moments(A[k])) for k in range(K)] if K > 1 else []
    return overall, channels


def _trace_separate(geo, light_dirs, cams, n_cams, n_cams_py, per, seed, walk_settings):
    """``lights="separate"``: ``per`` photons of each light's own beam; returns the moments
    of (f, R, T, A, T_b, truncated) per light (and camera), of the channel mean and per channel
    (:func:`_channel_moments`), and the segments traced."""
    n_lights = len(light_dirs)
    K = len(geo.albedo_channels)
    n = n_lights * per
    rng = _rng(n, seed)
    light = dr.arange(mi.UInt32, n) // per
    d = -dr.gather(mi.Vector3f, dirs_to_vector3f(light_dirs), light)
    lx, ly = geo.period
    p = mi.Point3f(rng.next_float32() * lx, rng.next_float32() * ly, geo.z_top)
    tally = dr.zeros(mi.Float, n * n_cams_py * K)
    R, T, t_ballistic, A, trunc, segs = _walk(geo, p, d, geo.empty, 1.0, (1.0,) * K, 0, True, rng, cams, n_cams,
                                              tally, *walk_settings)
    dr.eval(tally, R, T, t_ballistic, A, trunc, segs)
    per_photon = lambda o: o.numpy().reshape(n_lights, per).astype(np.float64)  # noqa: E731
    f = tally.numpy().reshape(n_lights, per, n_cams_py, K).astype(np.float64)
    stats = _channel_moments(_mean_err, f, *([per_photon(o) for o in x] for x in (R, T)),
                             [per_photon(o) for o in A], per_photon(t_ballistic), [per_photon(o) for o in trunc])
    return stats, int(segs.numpy().astype(np.int64).sum())


def _trace_shared(geo, light_dirs, camera_dirs, cams, n_cams, per, seed, walk_settings):
    """``lights="shared"``: ``per`` walks, each serving every light (module docstring).

    Walk i enters along light ``i mod L`` (each light's beam the same number of times: a
    balanced mixture). With ``q_j`` light j's first-collision density at x₁ and ``h_j`` its
    phase value for the first scattering direction d₁ (drawn from the lobe of the beam the
    walk came along), light j weights
    - what the walk sends to the cameras from x₁ by ``U_j = q_j / mean_k q_k`` (times its own
      phase value towards each camera), and its absorption at x₁ the same way;
    - everything after x₁ by ``W_j = q_j h_j / mean_k q_k h_k`` (where x₁ has diffuse flakes, h_j an
      unbiased estimate over the exact density of a defensive mixture d₁ was drawn from:
      :func:`_diffuse_first_vertex`)
    (the balance heuristic of multiple importance sampling: unbiased for every light, with
    weights at most L). The sampled T_b of light j (a check on the exact one) counts the walks
    that entered along j and left unscattered. Colour channels share U and W (the walk's
    geometry is every channel's); each has its own albedo at x₁ and its own later tally.
    Returns the moments of (f, R, T, A, T_b, truncated) per light, of the channel mean and per
    channel (:func:`_channel_moments`), and the segments.
    """
    n_lights, n_cams_py = len(light_dirs), len(camera_dirs)
    K = len(geo.albedo_channels)
    rng = _rng(per, seed)
    lx, ly = geo.period
    p = mi.Point3f(rng.next_float32() * lx, rng.next_float32() * ly, geo.z_top)
    k = dr.arange(mi.UInt32, per) % n_lights
    density = dr.zeros(mi.Float, per * n_lights)
    tr_first = dr.zeros(mi.Float, per * n_cams_py)
    p, d, medium, collide, surface, normal, segs, across = _first_vertex(
        geo, p, k, dirs_to_vector3f(light_dirs), dr.opaque(mi.UInt32, n_lights), cams, n_cams, rng, walk_settings[4],
        density, tr_first)
    albedo, channel_albedo, g = _vertex_media(geo, medium, collide, surface)
    fibre = _vertex_fibres(geo, medium, collide, p)
    zero = tuple(mi.Float(0.0) for _ in range(K))
    w, ratio, depth, absorbed, cut, scatter = _absorb(mi.Float(1.0), tuple(mi.Float(1.0) for _ in range(K)),
                                                      mi.UInt32(0), zero, zero, collide, albedo, channel_albedo,
                                                      rng, walk_settings[1], walk_settings[3])
    u1 = rng.next_float32(scatter)
    u2 = rng.next_float32(scatter)
    new = _scattered(geo, d, g, surface, normal, u1, u2, fibre)
    if geo.diffuse is not None:  # d₁ from the defensive mixture where x₁ has diffuse flakes (_diffuse_first_vertex)
        q_diffuse = dr.gather(mi.Float, geo.diffuse, medium, collide)
        mixed = scatter & fibre[0] & ~surface & (q_diffuse > 0)
        uniform = mixed & (rng.next_float32(mixed) < q_diffuse)
        new = dr.select(uniform, mi.warp.square_to_uniform_sphere(mi.Point2f(u1, u2)), new)
    p_walk, medium_walk = p, medium
    if geo.surface_index is not None:  # x₁ a dielectric surface event: d₁ from the walk's own beam's BSDF
        new, weight, p_walk, medium_walk = _surface_scatter(geo, d, new, p, medium, across, normal, scatter & surface,
                                                            rng)
        scatter &= weight > 0  # a draw of weight 0 (masked) is no sample of any light's BSDF: W = 0
    d = dr.select(scatter, new, d)
    later = dr.zeros(mi.Float, per * n_cams_py * K)
    outs = _walk(geo, p_walk, d, medium_walk, w, ratio, depth, scatter, rng, cams, n_cams, later, *walk_settings)
    dr.eval(density, tr_first, later, d, surface, normal, channel_albedo, g, collide, scatter, absorbed, cut, segs,
            *outs)
    if geo.fibres is not None:
        dr.eval(medium)
    axis_at = None
    if geo.crimp is not None:  # the fibre axis at each x₁ (where the medium follows the crimp)
        axis_at = geo.fibre_axis(medium, collide, p)
        dr.eval(axis_at)
        axis_at = np.stack([np.asarray(c.numpy(), dtype=np.float64) for c in (axis_at.x, axis_at.y, axis_at.z)], axis=1)

    f64 = lambda a: np.asarray(a.numpy(), dtype=np.float64)  # noqa: E731
    q = f64(density).reshape(per, n_lights)
    collided, scattered = collide.numpy().astype(bool), scatter.numpy().astype(bool)
    g = f64(g)
    d1 = np.stack([f64(d.x), f64(d.y), f64(d.z)], axis=1)
    h = hg_eval(-d1 @ light_dirs.T, g[:, None])  # (per, L): density of d₁ under light j's phase
    surface_terms = None
    at_surface = surface.numpy().astype(bool) if geo.coating_index is not None else np.zeros(per, dtype=bool)
    dielectric_rows, dielectric_lobe, dielectric_density = _dielectric_first_vertex(
        geo, surface, normal, light_dirs, camera_dirs, d1, h)
    if at_surface.any():  # x₁ a surface event: the gloss lobe about each light's mirror direction
        rows = np.flatnonzero(at_surface)
        normals = np.stack([f64(normal.x), f64(normal.y), f64(normal.z)], axis=1)[rows]
        h[rows] = gloss_lobe_eval(-d1[rows] @ light_dirs.T, np.sum(d1[rows] * normals, axis=1)[:, None],
                                  -normals @ light_dirs.T, geo.coating_gloss)
        surface_terms = (rows, normals, light_dirs, camera_dirs, geo.coating_gloss)
    at_medium = collided & ~at_surface
    fibre_groups, walk_lobes, proposal = [], [], None
    if geo.fibres is not None:  # x₁ in a fibre medium: its flakes for every light (wi = l_j)
        fibre_groups, at_medium, walk_lobes, proposal = _fibre_first_vertex(
            geo, medium.numpy(), at_medium, light_dirs, camera_dirs, d1, h, axis_at,
            np.random.default_rng((seed, DIFFUSE_STREAM)))
    if dielectric_rows is not None and dielectric_rows.size:  # x₁ a dielectric surface event
        at_medium[dielectric_rows] = False
        walk_lobes = [(dielectric_rows, dielectric_lobe)] + list(walk_lobes)
        proposal = h.copy() if proposal is None else proposal
        proposal[dielectric_rows] = dielectric_density
    U = _balance(q, collided)
    W = _balance(q * h, scattered, None if proposal is None else q * proposal)
    R, T, _, A, trunc = ([f64(o) for o in x] if isinstance(x, tuple) else f64(x) for x in outs[:5])
    # T_b from the walks' own beams: walks along light j that left unscattered (L-fold fewer samples)
    beam = np.arange(per) % n_lights
    unscattered = np.where(beam[:, None] == np.arange(n_lights), ~collided[:, None], np.nan)

    # f per walk, light, camera and channel: U_j a_k p_j(c) Tr_c / |cos_c| from x₁ plus W_j × the walk's
    # later tally of channel k; moments over the walks as matrix products (:func:`_shared_f_moments`)
    mu = -light_dirs @ camera_dirs.T                                  # (L, C): scattering cosine at x₁
    tr = f64(tr_first).reshape(per, n_cams_py) / np.abs(camera_dirs[:, 2])
    # per channel (per, C) arrays, each contiguous: the matrix products then round as a one-channel trace's
    first = [tr * f64(a)[:, None] for a in channel_albedo]
    later = f64(later).reshape(per, n_cams_py, K)
    rest = [np.ascontiguousarray(later[..., i]) for i in range(K)]
    absorbed, cut = [f64(a) for a in absorbed], [f64(c) for c in cut]
    if dielectric_rows is not None:  # the masking loss at x₁: U_j − W_j, as U_j · 1 + W_j (A later − 1)
        for k in range(K):
            absorbed[k][dielectric_rows] = 1.0
            A[k][dielectric_rows] -= 1.0

    def f_moments(first_k, rest_k):
        return _shared_f_moments(U, W, first_k, rest_k, g, at_medium, mu, per, surface_terms, fibre_groups,
                                 walk_lobes)

    def per_light(later_k, at_first_k=None):
        """Moments per light of a walk's tally after x₁ (weighted by W) plus at x₁ (by U)."""
        x = W * later_k[:, None]
        return _mean_err(x if at_first_k is None else U * at_first_k[:, None] + x, axis=0)

    mean = _channel_mean
    overall = (f_moments(mean(first), mean(rest)), per_light(mean(R)), per_light(mean(T)),
               per_light(mean(A), mean(absorbed)), _mean_err(unscattered, axis=0), per_light(mean(trunc), mean(cut)))
    channels = [(f_moments(first[i], rest[i]), per_light(R[i]), per_light(T[i]), per_light(A[i], absorbed[i]))
                for i in range(K)] if K > 1 else []
    segments = int(f64(segs).sum() + outs[5].numpy().astype(np.int64).sum())
    return (overall, channels), segments


def _dielectric_first_vertex(geo, surface, normal, light_dirs, camera_dirs, d1, h):
    """Shared walks whose x₁ is a dielectric surface event: ``(rows, lobe, density)``, None for each where the
    scene has no dielectric surface. Light j's beam arrives from outside along −l_j, so its BSDF value
    towards d₁ is f(l_j, d₁) |d₁ · n| (:func:`sim.dielectric.evaluate`, wi = l_j), written into ``h``'s
    rows; ``density`` (rows, L) is the density d₁ is drawn with under beam j (:func:`sim.dielectric.pdf`:
    the draws of weight 0 are no samples, :func:`_trace_shared`), the proposal of the balance heuristic;
    ``lobe(block)`` the (b, L, C) values f(l_j, c) |c · n| of the walks ``rows[block]`` towards the
    cameras (:func:`_shared_f_moments`). A walk's weights W_j for the rest of its path then carry its
    BSDF value and U_j − W_j is its estimate of the masking loss at x₁ (booked in A)."""
    if geo.surface_index is None:
        return None, None, None
    rows = np.flatnonzero(surface.numpy().astype(bool))
    n = np.stack([np.asarray(c.numpy(), dtype=np.float64) for c in (normal.x, normal.y, normal.z)], axis=1)[rows]
    index, alpha = geo.surface_kernel

    def values(function, shape, *arguments):
        """``function`` of sim.dielectric at every index of ``shape``, as a float64 array of that shape: each
        argument (wi, wo, n) a (k, 3) numpy table and the axis of ``shape`` whose index picks its row (the
        tables are gathered in the kernel: the broadcast arrays are never made)."""
        flat = dr.arange(mi.UInt32, int(np.prod(shape)))
        strides = np.cumprod((1,) + tuple(shape[:0:-1]))[::-1]
        vectors = [dr.gather(mi.Vector3f, dirs_to_vector3f(table), (flat // int(strides[axis])) % int(shape[axis]))
                   for table, axis in arguments]
        return np.asarray(function(*vectors, index, alpha).numpy(), dtype=np.float64).reshape(shape)

    L = len(light_dirs)
    h[rows] = values(dielectric.evaluate, (rows.size, L), (light_dirs, 1), (d1[rows], 0), (n, 0))
    density = values(dielectric.pdf, (rows.size, L), (light_dirs, 1), (d1[rows], 0), (n, 0))
    chunk = {"lo": 0, "hi": 0, "values": None}  # the values of walks lo..hi, one kernel launch for many blocks

    def lobe(block):
        if not (chunk["lo"] <= block[0] and block[-1] < chunk["hi"]):
            lo = int(block[0])
            hi = max(min(lo + DIELECTRIC_CHUNK, rows.size), int(block[-1]) + 1)
            chunk.update(lo=lo, hi=hi, values=values(dielectric.evaluate, (hi - lo, L, len(camera_dirs)),
                                                     (light_dirs, 1), (camera_dirs, 2), (n[lo:hi], 0)))
        return chunk["values"][block - chunk["lo"]]

    return rows, lobe, density


def _fibre_first_vertex(geo, medium, at_medium, light_dirs, camera_dirs, d1, h, axis_at=None, rng=None):
    """Shared walks whose x₁ is in an SGGX fibre medium: ``(groups, at_hg, walk_lobes, proposal)``. Writes
    their rows of ``h`` (per, L), the density of d₁ under light j's phase, as the specular flakes'
    (:func:`sim.sggx.specular_eval` with wi = l_j, wo = d₁); ``groups`` holds per fibre medium of one
    axis the walks at it and its phase values p_j(c) (L, C) towards the cameras, ``at_hg`` the medium
    collisions that are not in one (HG's). Where the axis follows the crimp (``axis_at``: (per, 3),
    the axis at each x₁) every walk has its own: ``walk_lobes`` then holds ``(rows, lobe)``, ``lobe(block)``
    the (b, L, C) phase values of the walks ``rows[block]`` (:func:`_shared_f_moments`). Walks in a
    medium with diffuse flakes are :func:`_diffuse_first_vertex`'s (``rng`` draws their normals), and
    ``proposal`` (per, L) is then the density d₁ was drawn from under each light's beam; None where
    there are none (it is ``h``)."""
    is_fibre, axis, roughness = geo.fibres
    is_fibre, roughness = is_fibre.numpy(), np.asarray(roughness.numpy(), dtype=np.float64)
    axis = np.stack([np.asarray(c.numpy(), dtype=np.float64) for c in (axis.x, axis.y, axis.z)], axis=1)
    at_fibre = at_medium & (is_fibre[medium] != 0)
    diffuse = None if geo.diffuse is None else np.asarray(geo.diffuse.numpy(), dtype=np.float64)
    mixed = np.zeros_like(at_fibre) if diffuse is None else at_fibre & (diffuse[medium] > 0)
    walk_lobes = []
    fixed = at_fibre & ~mixed
    if axis_at is not None:
        at_crimp = fixed & (geo.crimp[0].numpy()[medium] != 0)
        fixed = fixed & ~at_crimp
        rows = np.flatnonzero(at_crimp)
    if axis_at is not None and rows.size:
        S_walk = fibre_matrix(axis_at[rows], roughness[medium[rows]])  # (n, 3, 3)
        h[rows] = specular_eval(S_walk[:, None], light_dirs[None, :, :], d1[rows][:, None, :])
        walk_lobes.append((rows, lambda block: specular_eval(S_walk[block][:, None, None], light_dirs[None, :, None, :],
                                                             camera_dirs[None, None, :, :])))
    groups = []
    for m in np.unique(medium[fixed]):
        at = fixed & (medium == m)
        S = fibre_matrix(axis[m], roughness[m])
        h[at] = specular_eval(S, light_dirs[None, :, :], d1[at][:, None, :])
        groups.append((at, specular_eval(S, light_dirs[:, None, :], camera_dirs[None, :, :])))
    proposal = None
    if mixed.any():
        rows = np.flatnonzero(mixed)
        axes = axis_at[rows] if axis_at is not None else axis[medium[rows]]
        proposal, lobe = _diffuse_first_vertex(fibre_matrix(axes, roughness[medium[rows]]), diffuse[medium[rows]],
                                               light_dirs, camera_dirs, d1[rows], h, rows, rng)
        walk_lobes.append((rows, lobe))
    return groups, at_medium & ~at_fibre, walk_lobes, proposal


def _diffuse_first_vertex(S, q, light_dirs, camera_dirs, d1, h, rows, rng):
    """Shared walks whose x₁ is in a medium with diffuse flakes, ``q`` (n,) the fraction ϕ of them there and
    S (n, 3, 3) its matrix: ``(proposal, lobe)``.

    Light j's phase there, f_j = (1 − ϕ) s_j + ϕ δ_j (s_j the specular flakes', δ_j the diffuse ones',
    wi = l_j), has no closed form for δ_j, and the balance heuristic divides by the mixture that drew
    d₁: an unbiased estimate is fine in a weight's numerator, but one in its denominator biases the
    ratio. So at such an x₁ the kernel draws d₁ from the defensive mixture g_k = (1 − ϕ) s_k + ϕ/(4π)
    of the beam k the walk came along (the specular lobe, else uniformly on the sphere:
    :func:`_trace_shared`), whose density is exact, and light j (first-collision density q_j,
    :func:`_trace_shared`) weights the walk after x₁ by W_j = q_j f̂_j(d₁) / mean_k q_k g_k(d₁)
    (:func:`_balance`): unbiased for every light, as g_j's support covers f_j's, and W_j ≤ 4L
    (f̂_j ≤ (1 − ϕ) s_j + ϕ/π against g_j). f̂_j = (1 − ϕ) s_j + ϕ ⟨d₁, m⟩⁺/π, m drawn from D_{l_j}
    by ``rng`` (:func:`sim.sggx.diffuse_eval`), is written into ``h``'s ``rows`` (d₁: ``d1``, (n, 3)),
    and ``proposal`` (per, L) is ``h`` with g_j(d₁) in those rows. The first next-event estimates
    (weighted by U_j, whose densities are exact) take p_j(c) = (1 − ϕ) s_j(c) + ϕ ⟨c, m'⟩⁺/π, with a
    fresh m' from D_{l_j} per walk and light: ``lobe(block)`` gives them (b, L, C) for ``rows[block]``
    (:func:`_shared_f_moments`).
    """
    n, L = len(rows), len(light_dirs)
    wi = light_dirs[None, :, :]
    spec = specular_eval(S[:, None], wi, d1[:, None, :])
    weight = q[:, None]
    proposal = h.copy()
    proposal[rows] = (1.0 - weight) * spec + weight * (0.25 * INV_PI)
    m = sample_visible_normal(S[:, None], wi, rng.random((n, L)), rng.random((n, L)))
    h[rows] = (1.0 - weight) * spec + weight * np.maximum(np.sum(m * d1[:, None, :], axis=-1), 0.0) * INV_PI
    m_nee = sample_visible_normal(S[:, None], wi, rng.random((n, L)), rng.random((n, L)))

    def lobe(block):
        flakes = specular_eval(S[block][:, None, None], light_dirs[None, :, None, :], camera_dirs[None, None, :, :])
        cosines = np.maximum(m_nee[block] @ camera_dirs.T, 0.0)  # (b, L, C)
        return (1.0 - weight[block][:, :, None]) * flakes + weight[block][:, :, None] * cosines * INV_PI

    return proposal, lobe


def _shared_f_moments(U, W, first, rest, g, at_medium, mu, per, surface_terms=None, fibre_groups=(),
                      walk_lobes=()):
    """(mean, stderr) (L, C) of f over ``per`` shared walks: walk i gives light j and camera c
    ``U_ij p_ij(c) first_ic + W_ij rest_ic``; its sums and sums of squares as matrix products, per
    phase parameter g over the walks whose x₁ is an HG medium collision (``at_medium``: p_ij(c) =
    HG(mu_jc; g_i)), per SGGX fibre medium over the walks at it (``fibre_groups``: their mask and
    p_j(c), :func:`_fibre_first_vertex`), and in blocks of walks where each has its own p_ij(c):
    those whose x₁ is a coating's surface event (``surface_terms``: their rows, normals there, the
    lights, the cameras and the gloss), with p_ij(c) the gloss lobe about light j's mirror direction
    (:func:`sim.phase.gloss_lobe_eval`), and those in fibres whose axis follows the crimp
    (``walk_lobes``: rows and their p_ij(c), :func:`_fibre_first_vertex`)."""
    total, square = W.T @ rest, np.square(W).T @ np.square(rest)
    groups = [(at_medium & (g == g_value), hg_eval(mu, g_value)) for g_value in np.unique(g[at_medium])]
    for at, phase in groups + list(fibre_groups):
        Ua, Fa = U[at], first[at]
        total += phase * (Ua.T @ Fa)
        square += (np.square(phase) * (np.square(Ua).T @ np.square(Fa))
                   + 2.0 * phase * ((Ua * W[at]).T @ (Fa * rest[at])))
    walk_lobes = list(walk_lobes)
    if surface_terms is not None:
        rows, normals, light_dirs, camera_dirs, gloss = surface_terms
        arrive = -light_dirs @ camera_dirs.T  # (L, C): o · d for arrival d = −l_j
        walk_lobes.insert(0, (rows, lambda block: gloss_lobe_eval(  # (b, L, C)
            arrive[None], (normals[block] @ camera_dirs.T)[:, None, :], (-normals[block] @ light_dirs.T)[:, :, None],
            gloss)))
    for rows, walk_lobe in walk_lobes:
        for block in np.array_split(np.arange(rows.size), max(1, rows.size // SURFACE_BLOCK)):
            at = rows[block]
            x = U[at][:, :, None] * walk_lobe(block) * first[at][:, None, :]
            total += x.sum(axis=0)
            square += (x * (x + 2.0 * W[at][:, :, None] * rest[at][:, None, :])).sum(axis=0)
    f_mean = total / per
    f_err = np.sqrt(np.maximum(square - per * np.square(f_mean), 0.0) / (per - 1) / per)
    return f_mean, f_err


def _balance(values: np.ndarray, valid: np.ndarray, proposal: np.ndarray | None = None) -> np.ndarray:
    """Balance-heuristic weights ``v_j / mean_k v_k`` per row (0 in rows not ``valid`` or all 0); with
    ``proposal``, ``v_j / mean_k proposal_k`` (the walk was drawn from that mixture, not from the v's)."""
    mean = (values if proposal is None else proposal).mean(axis=1)
    ok = valid & (mean > 0)
    return np.where(ok[:, None], values / np.where(ok, mean, 1.0)[:, None], 0.0)
