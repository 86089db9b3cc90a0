"""The yarn's rough dielectric surface: a GGX microfacet BSDF of reflection and refraction, in Dr.Jit.

The boundary between air (or the fibre fuzz, index 1) and a yarn of refractive index n
(:class:`sim.optics.Surface`). Walter et al. 2007 ("Microfacet models for refraction through rough
surfaces"): the isotropic GGX distribution of normals of roughness α, Smith's separable masking
G = G1(wi, m) G1(wo, m), and the unpolarised Fresnel reflectance F of the dielectric, 1 past the
critical angle (total internal reflection). Directions are sampled from the distribution of visible
normals (Heitz 2018, "Sampling the GGX distribution of visible normals"), then reflected with
probability F, else refracted. The surface absorbs nothing; the single-scattering microfacet model
loses the light that masking turns away (a few per cent at α = 0.3, more at grazing incidence and
high α), as Mitsuba's does.

Conventions (Mitsuba 3's ``roughdielectric``, whose conventions these are: ``eta`` = int_ior /
ext_ior, ``alpha``, ``distribution="ggx"``, ``sample_visible=true``; ``tests/test_tracer_dielectric.py``
holds them together):

* ``n`` is the surface's outward unit normal (from the yarn into the air), ``index`` the yarn's
  refractive index relative to outside. ``wi`` is the unit direction from the surface back towards
  where the photon came from (−d for a photon travelling along d); ``wo`` the direction it leaves
  along. A photon with wi · n > 0 arrives from outside (relative index n), one with wi · n < 0 from
  inside (1/n).
* The photon tracer carries flux (importance): the values are Mitsuba's in
  ``TransportMode.Importance``, without the radiance's (η_i / η_t)² on refraction.
* :func:`evaluate` gives f(wi, wo) |wo · n| (sr⁻¹): what the tracer's next-event estimates use in place
  of a phase function's density; :func:`pdf` the density (sr⁻¹) of :func:`sample`'s directions, and
  :func:`sample` the direction and its weight f |wo · n| / pdf (= G1(wo, m) ≤ 1).
"""

from __future__ import annotations

from sim.variant import prepare_llvm

prepare_llvm()  # before Dr.Jit loads: it must pick libLLVM >= 16

import drjit as dr
import mitsuba as mi

INV_PI = 1.0 / dr.pi


def fresnel(cos_i, eta):
    """Unpolarised Fresnel reflectance of a dielectric interface: ``cos_i`` > 0 the incidence cosine on
    the side of the light, ``eta`` = η_t / η_i the relative index across; 1 past the critical angle."""
    cos_t2 = 1.0 - (1.0 - cos_i * cos_i) * dr.rcp(eta * eta)
    cos_t = dr.sqrt(dr.maximum(cos_t2, 0.0))
    a_s = (cos_i - eta * cos_t) * dr.rcp(cos_i + eta * cos_t)
    a_p = (eta * cos_i - cos_t) * dr.rcp(eta * cos_i + cos_t)
    return dr.select(cos_t2 > 0.0, 0.5 * (a_s * a_s + a_p * a_p), 1.0)


def ggx(cos_m, alpha):
    """GGX density of microfacet normals (per unit solid angle, projected: ∫ D cos_m dω = 1) at cosine
    ``cos_m`` from the macro normal."""
    c2 = cos_m * cos_m
    a2 = alpha * alpha
    t = c2 * (a2 - 1.0) + 1.0
    return dr.select(cos_m > 0.0, a2 * INV_PI * dr.rcp(t * t), 0.0)


def smith_g1(v, m, n, alpha):
    """Smith's masking of GGX for direction ``v`` and microfacet normal ``m`` (0 where v sees m's back)."""
    cos_v = dr.dot(v, n)
    c2 = cos_v * cos_v
    tan2 = dr.maximum(1.0 - c2, 0.0) * dr.rcp(c2)
    g1 = 2.0 * dr.rcp(1.0 + dr.sqrt(1.0 + alpha * alpha * tan2))
    return dr.select(dr.dot(v, m) * cos_v > 0.0, g1, 0.0)


def _side(wi, n, index):
    """``(ns, eta)``: the normal on wi's side and the relative index η_t / η_i across towards the other."""
    outside = dr.dot(wi, n) > 0.0
    return dr.select(outside, n, -n), dr.select(outside, index, dr.rcp(index))


def _pair(wi, wo, n, index):
    """What :func:`evaluate` and :func:`pdf` share for the pair (wi, wo): ``(ns, eta, m, reflect, valid,
    cos_i, wi_m, wo_m, F, denom)``: the normal on wi's side and the relative index across (:func:`_side`),
    the microfacet normal that takes wi to wo (on ns's side), whether wo is a reflection, whether both
    directions lie on the sides of m they must (Walter's), cos_i = wi · ns, wi · m, wo · m, the Fresnel
    reflectance at m and refraction's wi · m + η wo · m."""
    ns, eta = _side(wi, n, index)
    cos_o = dr.dot(wo, ns)
    reflect = cos_o > 0.0
    m = dr.normalize(wi + wo * dr.select(reflect, 1.0, eta))
    m = dr.select(dr.dot(m, ns) < 0.0, -m, m)
    wi_m, wo_m = dr.dot(wi, m), dr.dot(wo, m)
    cos_i = dr.dot(wi, ns)
    valid = (wi_m > 0.0) & (wo_m * cos_o > 0.0) & (cos_i > 0.0) & (cos_o != 0.0)
    return ns, eta, m, reflect, valid, cos_i, wi_m, wo_m, fresnel(wi_m, eta), wi_m + eta * wo_m


def evaluate(wi, wo, n, index, alpha):
    """f(wi, wo) |wo · n| (sr⁻¹, importance transport; module docstring), 0 for grazing or invalid pairs."""
    ns, eta, m, reflect, valid, cos_i, wi_m, wo_m, F, denom = _pair(wi, wo, n, index)
    DG = ggx(dr.dot(m, ns), alpha) * smith_g1(wi, m, ns, alpha) * smith_g1(wo, m, ns, alpha)
    refracted = (1.0 - F) * DG * eta * eta * dr.abs(wi_m * wo_m) * dr.rcp(cos_i * denom * denom)
    value = dr.select(reflect, F * DG * dr.rcp(4.0 * cos_i), refracted)
    return dr.select(valid, value, 0.0)


def pdf(wi, wo, n, index, alpha):
    """Density (sr⁻¹) of :func:`sample`'s direction wo given wi: D_wi(m) × (F or 1 − F) × |dm/dwo|."""
    ns, eta, m, reflect, valid, cos_i, wi_m, wo_m, F, denom = _pair(wi, wo, n, index)
    visible = ggx(dr.dot(m, ns), alpha) * smith_g1(wi, m, ns, alpha) * wi_m * dr.rcp(cos_i)
    jacobian = dr.select(reflect, dr.rcp(4.0 * wo_m), eta * eta * wo_m * dr.rcp(denom * denom))
    return dr.select(valid, visible * dr.select(reflect, F, 1.0 - F) * dr.abs(jacobian), 0.0)


def visible_normal(wi, ns, alpha, u1, u2):
    """A microfacet normal drawn from GGX's distribution of normals visible from ``wi`` (Heitz 2018),
    ``ns`` the macro normal on wi's side, in world coordinates."""
    frame = mi.Frame3f(ns)
    v = frame.to_local(wi)
    vh = dr.normalize(mi.Vector3f(alpha * v.x, alpha * v.y, v.z))
    lensq = vh.x * vh.x + vh.y * vh.y
    inv = dr.rsqrt(dr.maximum(lensq, 1e-30))
    t1 = dr.select(lensq > 0.0, mi.Vector3f(-vh.y * inv, vh.x * inv, 0.0), mi.Vector3f(1.0, 0.0, 0.0))
    t2 = dr.cross(vh, t1)
    r = dr.sqrt(u1)
    sin_phi, cos_phi = dr.sincos(2.0 * dr.pi * u2)
    p1 = r * cos_phi
    s = 0.5 * (1.0 + vh.z)
    p2 = (1.0 - s) * dr.sqrt(dr.maximum(1.0 - p1 * p1, 0.0)) + s * r * sin_phi
    nh = p1 * t1 + p2 * t2 + dr.sqrt(dr.maximum(1.0 - p1 * p1 - p2 * p2, 0.0)) * vh
    m = dr.normalize(mi.Vector3f(alpha * nh.x, alpha * nh.y, dr.maximum(nh.z, 0.0)))
    return frame.to_world(m)


def sample(wi, n, index, alpha, u1, u2, u3):
    """``(wo, weight)``: a direction leaving the surface for a photon arriving from ``wi`` (module
    docstring), drawn by three uniforms: a visible normal m (u1, u2), then reflection about m with
    probability F(wi · m), else refraction through it (u3). ``weight`` = f |wo · n| / pdf = G1(wo, m)
    (0 where wo ends on the wrong side of the surface)."""
    ns, eta = _side(wi, n, index)
    m = visible_normal(wi, ns, alpha, u1, u2)
    wi_m = dr.dot(wi, m)
    F = fresnel(wi_m, eta)
    reflect = u3 < F
    inv_eta = dr.rcp(eta)
    cos_t = dr.sqrt(dr.maximum(1.0 - inv_eta * inv_eta * (1.0 - wi_m * wi_m), 0.0))
    refracted = m * (inv_eta * wi_m - cos_t) - wi * inv_eta
    wo = dr.normalize(dr.select(reflect, 2.0 * wi_m * m - wi, refracted))
    on_side = dr.select(reflect, dr.dot(wo, ns) > 0.0, dr.dot(wo, ns) < 0.0)
    return wo, dr.select(on_side, smith_g1(wo, m, ns, alpha), 0.0)
