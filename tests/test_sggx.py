"""SGGX fibre media (:mod:`sim.sggx`): numpy and Dr.Jit forms, the SGGX identities, normalisation
and reciprocity of the phase functions, and agreement with Mitsuba 3's ``sggx`` phase plugin (its
eval, and chi-square tests of the samplers against it and against the module's own densities).

Mitsuba's plugin reads S from a six-channel ``gridvolume`` (a ``constvolume`` has no six-value
evaluation) and has no diffuse variant; the diffuse references are quadratures: of the module's
own one-sample estimate over its two uniforms, and, independent of the module, of
(1/(π σ(wi))) ∫ D(m) ⟨wi, m⟩⁺ ⟨wo, m⟩⁺ dm over the sphere with Mitsuba's ``sggx_pdf`` for D.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from helpers import REPO
from sim import sggx
from weave.errors import InputError

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0), "oblique": (1 / 3, 2 / 3, -2 / 3)}
ROUGHNESS = (0.05, 0.3, 1.0)
EPS32 = 2.0**-24
SIGNIFICANCE = 0.01
SEED = 7


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


#: The incident direction of the chi-square tests: 36° to 140° from the axes above, so that no
#: specular cone degenerates into the forward peak of light travelling along the fibres.
WI = tuple(float(x) for x in _unit([0.3, -0.5, 0.8]))


def float32_tolerance(roughness: float) -> float:
    """Relative agreement of a float32 (Dr.Jit) and a float64 (numpy) result: the rounding of S's
    entries, ε = 2⁻²⁴, amplified by S's condition number 1/r² (S⁻¹ in D, its square root in the
    visible-normal map); 32 ε / r², where at most 10 ε / r² was seen over these cases."""
    return 32.0 * EPS32 / roughness**2


def random_pairs(n: int, seed: int = SEED):
    """n random (wi, wo) pairs, unit to float32 rounding, and four rows of uniforms, all exact in
    float32 (the Dr.Jit and numpy forms see the same numbers)."""
    rng = np.random.default_rng(seed)
    wi = _unit(rng.normal(size=(n, 3))).astype(np.float32).astype(float)
    wo = _unit(rng.normal(size=(n, 3))).astype(np.float32).astype(float)
    u = rng.random((4, n)).astype(np.float32).astype(float)
    return wi, wo, u


def perpendiculars(axis):
    """Two unit vectors that make an orthonormal frame with the unit ``axis``."""
    helper = np.eye(3)[np.argmin(np.abs(axis))]
    e1 = _unit(np.cross(axis, helper))
    return e1, np.cross(axis, e1)


def fibre_sphere_nodes(axis, roughness, n_polar=128, n_azimuth=256):
    """Nodes m (Q, 3) and weights (Q,) for ∫ f(m) dm over the sphere, dense where a fibre D is.

    Polar coordinate c = a·m from the fibre axis, substituted c = tan β / √k with k = 1/r² − 1
    so that D(m) dc ∝ cos²β dβ is smooth (Gauss–Legendre in β); uniform in the azimuth. Exact for
    ∫ D dm; second order for integrands with a kink (⟨ω, m⟩⁺): 1.2e-4 relative at 128 × 256.
    """
    a = _unit(axis)
    e1, e2 = perpendiculars(a)
    x, wx = np.polynomial.legendre.leggauss(n_polar)
    k = 1.0 / roughness**2 - 1.0
    if k > 0.0:
        beta_max = np.arctan(np.sqrt(k))
        c = np.tan(beta_max * x) / np.sqrt(k)
        wc = wx * beta_max / (np.cos(beta_max * x) ** 2 * np.sqrt(k))
    else:
        c, wc = x, wx
    psi = (np.arange(n_azimuth) + 0.5) * 2.0 * np.pi / n_azimuth
    ring = np.cos(psi)[:, None] * e1 + np.sin(psi)[:, None] * e2
    m = c[:, None, None] * a + np.sqrt(1.0 - c * c)[:, None, None] * ring[None]
    w = np.repeat(wc * (2.0 * np.pi / n_azimuth), n_azimuth)
    return m.reshape(-1, 3), w


def visible_normal_nodes(S, wi, n_t=32, n_phi=64):
    """Normals m_q and weights w_q (Σ = 1) of a midpoint rule for the mean over the sampler's two
    uniforms: u1 = sin²(πt/2) (smooth in t where √u1 and √(1 − u1) are not), t and u2 midpoints."""
    t, u2 = np.meshgrid((np.arange(n_t) + 0.5) / n_t, (np.arange(n_phi) + 0.5) / n_phi, indexing="ij")
    w = np.sin(np.pi * t).ravel()
    m = sggx.sample_visible_normal(S, wi, np.sin(0.5 * np.pi * t).ravel() ** 2, u2.ravel())
    return m, w / w.sum()


def clamped_cosine_mixture(nodes, coefficients, wo):
    """Σ_q c_q ⟨wo, m_q⟩⁺ for wo (N, 3)."""
    return np.maximum(wo @ nodes.T, 0.0) @ coefficients


def cosine_mixture_pdf(mi, nodes, coefficients):
    """:func:`clamped_cosine_mixture` as a Dr.Jit function of wo (a loop over the nodes: the χ²
    harness tabulates it at 10⁵ directions)."""
    import drjit as dr

    normals = mi.Vector3f(*(mi.Float(nodes[:, i]) for i in range(3)))
    weights = mi.Float(coefficients)

    def pdf(wo):
        def add_node(q, total):
            cosine = dr.dot(wo, dr.gather(mi.Vector3f, normals, q))
            return q + 1, total + dr.gather(mi.Float, weights, q) * dr.maximum(cosine, 0.0)

        start = (dr.zeros(mi.UInt32, dr.width(wo)), dr.zeros(mi.Float, dr.width(wo)))
        return dr.while_loop(start, lambda q, total: q < len(coefficients), add_node, label="cosine mixture")[1]

    return pdf


def spheroid_ndf_integral(roughness: float) -> float:
    """∫ D dm for a fibre S: the needle spheroid's area over π, 2 (r + asin(e)/e), e = √(1 − r²)."""
    e = np.sqrt(1.0 - roughness**2)
    return 4.0 if e == 0.0 else 2.0 * (roughness + np.arcsin(e) / e)


def lambertian_sphere_phase(cos_alpha):
    """The phase function of a diffuse sphere, α the angle between wi and wo (both away)."""
    alpha = np.arccos(np.clip(cos_alpha, -1.0, 1.0))
    return 2.0 / (3.0 * np.pi**2) * (np.sin(alpha) + (np.pi - alpha) * np.cos(alpha))


# --- Conventions and the numpy form on its own --------------------------------------------------------

def test01_numpy_form_does_not_load_drjit():
    code = "import sys, sim.sggx; sys.exit('drjit' in sys.modules or 'mitsuba' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], cwd=REPO).returncode == 0


def test02_mitsuba_directions_point_away(mi):
    """What the module docstring says of Mitsuba: a medium interaction's wi is −ray.d, and HG with
    g > 0 peaks at wo = −wi, there (1 − g²) / (4π (1 − g)³)."""
    import drjit as dr

    medium = mi.load_dict({"type": "homogeneous", "sigma_t": 1.0, "albedo": 0.5})
    ray = mi.Ray3f(mi.Point3f(0.0, 0.0, 0.0), mi.Vector3f(0.6, 0.0, 0.8))
    interaction = medium.sample_interaction(ray, mi.Float(0.5), mi.UInt32(0), mi.Bool(True))
    assert np.allclose(np.array(interaction.wi).ravel(), [-0.6, 0.0, -0.8])

    g = 0.8
    hg = mi.load_dict({"type": "hg", "g": g})
    mei = dr.zeros(mi.MediumInteraction3f, 2)
    mei.wi = mi.Vector3f(0.0, 0.0, 1.0)
    mei.sh_frame = mi.Frame3f(mei.wi)
    forward, backward = np.array(hg.eval_pdf(mi.PhaseFunctionContext(), mei, mi.Vector3f([0, 0], [0, 0], [-1, 1]))[1])
    assert forward == pytest.approx((1 - g * g) / (4 * np.pi * (1 - g) ** 3), rel=1e-5)
    assert backward == pytest.approx((1 - g * g) / (4 * np.pi * (1 + g) ** 3), rel=1e-5)


@pytest.mark.parametrize("name", AXES)
@pytest.mark.parametrize("roughness", ROUGHNESS)
def test03_fibre_matrix(name, roughness):
    a = np.asarray(AXES[name])
    S = sggx.fibre_matrix(a, roughness)
    across = np.asarray(perpendiculars(a))
    assert np.allclose(S @ a, roughness**2 * a, atol=1e-15)
    assert np.allclose(across @ S, across, atol=1e-15)
    assert sggx.projected_area(S, a) == pytest.approx(roughness, rel=1e-14)
    assert np.allclose(sggx.projected_area(S, across), 1.0, rtol=1e-14)
    assert np.allclose(sggx.sigma_t(2.5, S, across), 2.5, rtol=1e-14)
    frame = np.stack([a, *across], axis=-1)  # eigenvectors as columns
    assert np.allclose(sggx.matrix_from_eigen(frame, [roughness**2, 1.0, 1.0]), S, atol=1e-15)
    assert np.allclose(sggx.fibre_matrix(-3.0 * a, roughness), S, atol=1e-15)  # any length, either sign


def test04_matrix_from_eigen_inverts_eigh():
    rng = np.random.default_rng(SEED)
    A = rng.normal(size=(5, 3, 3))
    S = A @ np.swapaxes(A, -1, -2) + 0.1 * np.eye(3)
    eigenvalues, eigenvectors = np.linalg.eigh(S)
    assert np.allclose(sggx.matrix_from_eigen(eigenvectors, eigenvalues), S, atol=1e-12)
    upper = (S[:, 0, 0], S[:, 1, 1], S[:, 2, 2], S[:, 0, 1], S[:, 0, 2], S[:, 1, 2])  # Mitsuba's order
    assert np.array_equal(sggx.mitsuba_parameters(S), np.stack(upper, axis=-1))


@pytest.mark.parametrize("call, section", [
    (lambda: sggx.fibre_matrix([1.0, 0.0, 0.0], 0.0), "roughness"),
    (lambda: sggx.fibre_matrix([1.0, 0.0, 0.0], 1.5), "roughness"),
    (lambda: sggx.fibre_matrix([0.0, 0.0, 0.0], 0.3), "axis"),
    (lambda: sggx.fibre_matrix([1.0, np.nan, 0.0], 0.3), "axis"),
    (lambda: sggx.matrix_from_eigen(np.eye(3), [1.0, -0.1, 1.0]), "eigenvalues"),
    (lambda: sggx.matrix_from_eigen(2.0 * np.eye(3), [1.0, 1.0, 1.0]), "eigenvectors"),
    (lambda: sggx.projected_area(np.eye(2), [1.0, 0.0]), "sim.sggx"),
])
def test05_bad_input(call, section):
    with pytest.raises(InputError) as err:
        call()
    assert err.value.section == section


# --- numpy and Dr.Jit forms ----------------------------------------------------------------------------

@pytest.mark.parametrize("name", AXES)
@pytest.mark.parametrize("roughness", ROUGHNESS)
def test06_numpy_and_drjit_forms_agree(mi, name, roughness):
    """Every function, on 1024 random pairs, within :func:`float32_tolerance`."""
    import drjit as dr

    wi, wo, u = random_pairs(1024)
    axis = np.asarray(AXES[name], dtype=np.float32).astype(float)
    tol = float32_tolerance(roughness)

    def jit_vector(v):
        return mi.Vector3f(*(mi.Float(v[..., i]) for i in range(3)))

    # Opaque S entries: one compiled kernel per function for all the cases
    S_jit = sggx.fibre_matrix(mi.Vector3f(*(dr.opaque(mi.Float, float(x)) for x in axis)),
                              dr.opaque(mi.Float, roughness))
    S = sggx.fibre_matrix(axis, roughness)
    assert np.allclose(np.array(S_jit).reshape(3, 3), S, rtol=0.0, atol=4 * EPS32)
    eigen_jit = sggx.matrix_from_eigen(mi.Matrix3f(*(float(x) for x in np.eye(3).ravel())),
                                       mi.Vector3f(roughness**2, 1.0, 1.0))
    assert np.allclose(np.array(eigen_jit).reshape(3, 3), np.diag([roughness**2, 1.0, 1.0]), atol=4 * EPS32)

    Wi, Wo, U = jit_vector(wi), jit_vector(wo), [mi.Float(x) for x in u]
    checks = {  # name: (Dr.Jit result, numpy result, magnitude the error is relative to)
        "projected_area": (sggx.projected_area(S_jit, Wi), sggx.projected_area(S, wi), 0.0),
        "sigma_t": (sggx.sigma_t(3.0, S_jit, Wi), sggx.sigma_t(3.0, S, wi), 0.0),
        "ndf": (sggx.ndf(S_jit, Wi), sggx.ndf(S, wi), 0.0),
        "visible_ndf": (sggx.visible_ndf(S_jit, Wi, Wo), sggx.visible_ndf(S, wi, wo), 1 / np.pi),
        "specular_eval": (sggx.specular_eval(S_jit, Wi, Wo), sggx.specular_eval(S, wi, wo), 0.0),
        "diffuse_eval": (sggx.diffuse_eval(S_jit, Wi, Wo, U[0], U[1]), sggx.diffuse_eval(S, wi, wo, u[0], u[1]),
                         1 / np.pi),
        "sample_visible_normal": (sggx.sample_visible_normal(S_jit, Wi, U[0], U[1]),
                                  sggx.sample_visible_normal(S, wi, u[0], u[1]), 1.0),
        "specular_sample": (sggx.specular_sample(S_jit, Wi, U[0], U[1]), sggx.specular_sample(S, wi, u[0], u[1]),
                            1.0),
        "diffuse_sample": (sggx.diffuse_sample(S_jit, Wi, *U), sggx.diffuse_sample(S, wi, *u), 1.0),
    }
    for what, (jit, ref, scale) in checks.items():
        jit = np.array(jit, dtype=float)
        jit = jit.T if jit.ndim == 2 else jit
        error = np.max(np.abs(jit - ref) / (np.abs(ref) + scale))
        assert error <= tol, f"{what}: {error:.2e} > {tol:.2e}"


# --- The distribution ----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", AXES)
@pytest.mark.parametrize("roughness", ROUGHNESS)
def test07_sggx_identities(name, roughness):
    """∫ D dm = the spheroid's area / π (exact for the quadrature), and scaled by (π/A)² to a unit
    density; ∫ D(m) ⟨ω, m⟩⁺ dm = σ(ω) and ∫ D_ω = 1, to the quadrature's second-order error."""
    S = sggx.fibre_matrix(AXES[name], roughness)
    m, w = fibre_sphere_nodes(AXES[name], roughness)
    area_over_pi = spheroid_ndf_integral(roughness)
    assert w @ sggx.ndf(S, m) == pytest.approx(area_over_pi, rel=1e-12)
    assert w @ sggx.ndf(S / area_over_pi**2, m) == pytest.approx(1.0, rel=1e-12)

    omegas = _unit(np.array([WI, AXES[name], (1.0, 0.0, 0.0), (0.0, 1.0, 1.0), (-0.2, 0.9, -0.4)]))
    projected = (np.maximum(m @ omegas.T, 0.0) * sggx.ndf(S, m)[:, None]).T @ w
    assert np.allclose(projected, sggx.projected_area(S, omegas), rtol=3e-4, atol=0.0)
    visible = np.array([w @ sggx.visible_ndf(S, omega, m) for omega in omegas])
    assert np.allclose(visible, 1.0, rtol=3e-4, atol=0.0)


@pytest.mark.parametrize("form", ["numpy", "drjit"])
def test08_isotropic_roughness(mi, form):
    """r = 1: S = I, σ ≡ 1, D = 1/π, specular flakes 1/(4π); diffuse flakes (mean of the estimate
    over the uniforms) the Lambertian sphere, to the midpoint rule's 1e-4 of the maximum."""
    wi, wo = (_unit(v) for v in random_pairs(256)[:2])
    S = sggx.fibre_matrix(AXES["oblique"], 1.0)
    assert np.allclose(S, np.eye(3), atol=1e-15)
    if form == "drjit":
        S_jit = mi.Matrix3f(*(float(x) for x in S.ravel()))
        Wi, Wo = (mi.Vector3f(*(mi.Float(v[:, i]) for i in range(3))) for v in (wi, wo))
        area, d, f = (np.array(x) for x in (sggx.projected_area(S_jit, Wi), sggx.ndf(S_jit, Wo),
                                             sggx.specular_eval(S_jit, Wi, Wo)))
        rtol = float32_tolerance(1.0)
    else:
        area, d, f = sggx.projected_area(S, wi), sggx.ndf(S, wo), sggx.specular_eval(S, wi, wo)
        rtol = 1e-13
    assert np.allclose(area, 1.0, rtol=rtol, atol=0.0)
    assert np.allclose(d, 1.0 / np.pi, rtol=rtol, atol=0.0)
    assert np.allclose(f, 0.25 / np.pi, rtol=rtol, atol=0.0)

    nodes, weights = visible_normal_nodes(S, wi[0])
    diffuse = clamped_cosine_mixture(nodes, weights / np.pi, wo)
    lambert = lambertian_sphere_phase(wo @ wi[0])
    assert np.max(np.abs(diffuse - lambert)) <= 2e-4 * lambert.max()


@pytest.mark.parametrize("name", AXES)
@pytest.mark.parametrize("roughness", (0.05, 0.3))
def test09_reciprocity(name, roughness):
    """σ(wi) f(wi → wo) = σ(wo) f(wo → wi), though f itself is not symmetric: specular to rounding,
    diffuse to the midpoint rule's error (2e-4 of the largest value)."""
    S = sggx.fibre_matrix(AXES[name], roughness)
    wi, wo, _ = random_pairs(512)
    forward = sggx.projected_area(S, wi) * sggx.specular_eval(S, wi, wo)
    backward = sggx.projected_area(S, wo) * sggx.specular_eval(S, wo, wi)
    assert np.allclose(forward, backward, rtol=1e-12, atol=0.0)
    asymmetry = np.abs(sggx.specular_eval(S, wi, wo) / sggx.specular_eval(S, wo, wi) - 1.0)
    assert asymmetry.max() > 0.5  # f(wi → wo) ≠ f(wo → wi) where σ(wi) ≠ σ(wo)

    def diffuse(a, b):
        nodes, weights = visible_normal_nodes(S, a)
        return sggx.projected_area(S, a) * clamped_cosine_mixture(nodes, weights / np.pi, b[None])[0]

    forward = np.array([diffuse(a, b) for a, b in zip(wi[:24], wo[:24])])
    backward = np.array([diffuse(b, a) for a, b in zip(wi[:24], wo[:24])])
    assert np.max(np.abs(forward - backward)) <= 2e-4 * forward.max()


# --- Mitsuba's sggx plugin ----------------------------------------------------------------------------

def mitsuba_sggx(mi, S):
    """Mitsuba's ``sggx`` phase function for S: six entries in a 1×1×1 six-channel ``gridvolume``."""
    data = mi.TensorXf(sggx.mitsuba_parameters(S).astype(np.float32), (1, 1, 1, 6))
    return mi.load_dict({"type": "sggx", "S": {"type": "gridvolume", "data": data}})


def mitsuba_interaction(mi, wi, n):
    import drjit as dr

    mei = dr.zeros(mi.MediumInteraction3f, n)
    mei.wi = wi
    mei.sh_frame = mi.Frame3f(mei.wi)
    return mei


@pytest.mark.parametrize("name", AXES)
@pytest.mark.parametrize("roughness", ROUGHNESS)
def test10_mitsuba_eval(mi, name, roughness):
    """The plugin's eval and projected area, and the density its sampler reports, against the
    numpy form at 1024 random pairs, within :func:`float32_tolerance` (Mitsuba computes in float32)."""
    wi, wo, u = random_pairs(1024)
    S = sggx.fibre_matrix(AXES[name], roughness)
    plugin = mitsuba_sggx(mi, S)
    Wi, Wo = (mi.Vector3f(*(mi.Float(v[:, i]) for i in range(3))) for v in (wi, wo))
    mei = mitsuba_interaction(mi, Wi, len(wi))
    ctx = mi.PhaseFunctionContext()
    tol = float32_tolerance(roughness)

    value, pdf = (np.array(x).ravel() for x in plugin.eval_pdf(ctx, mei, Wo))  # value: a Spectrum
    ours = sggx.specular_eval(S, wi, wo)
    assert np.max(np.abs(value - ours) / ours) <= tol
    assert np.array_equal(value, pdf)
    assert np.max(np.abs(np.array(plugin.projected_area(mei)) - sggx.projected_area(S, wi))) <= tol

    sampled, weight, sampled_pdf = plugin.sample(ctx, mei, mi.Float(u[0]), mi.Point2f(u[1], u[2]))
    sampled = np.array(sampled, dtype=float).T
    assert np.all(np.array(weight) == 1.0)
    # The half vector of a float32 wo is off by ε / |wi + wo| (wo near −wi: flakes seen edge-on)
    error = np.abs(np.array(sampled_pdf) / sggx.specular_eval(S, wi, sampled) - 1.0)
    assert np.max(error * np.linalg.norm(wi + sampled, axis=-1)) <= tol


def chi2_run(mi, sample, pdf, sample_dim, ires, test_count, sample_count=1_000_000, res=101):
    """Mitsuba's χ² harness on the sphere about +z, at :data:`SIGNIFICANCE` Šidák-corrected for
    ``test_count`` tests; the tabulated density must integrate to 1 to the trapezoid rule's error."""
    from mitsuba import chi2

    test = chi2.ChiSquareTest(domain=chi2.SphericalDomain(), sample_func=sample, pdf_func=pdf,
                              sample_dim=sample_dim, sample_count=sample_count, res=res, ires=ires, seed=SEED)
    accepted = test.run(SIGNIFICANCE, test_count, quiet=True)  # quiet: no chi2_data.py left behind
    assert accepted, test.messages
    assert test.pdf_sum[0] == pytest.approx(1.0, abs=1e-3), test.messages


ZENITH = (0.0, 0.0, 1.0)
#: Mitsuba's sampler projects S into the frame of wi with the rotation transposed (it draws the
#: visible normals of R^T S R, not R S R^T), which is right only where Frame3f(wi) is the identity
#: (wi = +z, the case of Mitsuba's own tests): it is checked there, and expected to fail at WI.
MITSUBA_SAMPLER_BUG = ("Mitsuba's sggx_sample rotates S into the frame of wi with the transposed rotation; "
                       "fixed in Mitsuba, this passes: drop the xfail and the note in sim.sggx")
SPECULAR_CASES = ([(name, r, source, WI) for name in AXES for r in (0.05, 0.3)
                   for source in ("own sampler, own pdf", "own sampler, Mitsuba's pdf")]
                  + [(name, r, "Mitsuba's sampler, own pdf", ZENITH) for name in ("x", "y", "oblique")
                     for r in (0.05, 0.3)]
                  + [pytest.param("oblique", 0.3, "Mitsuba's sampler, own pdf", WI,
                                  marks=pytest.mark.xfail(strict=True, reason=MITSUBA_SAMPLER_BUG))])
DIFFUSE_CASES = [(name, r, source) for name in AXES for r in (0.05, 0.3)
                 for source in ("own estimate's mean", "quadrature of Mitsuba's D")]
CHI2_TESTS = len(SPECULAR_CASES) + len(DIFFUSE_CASES)


@pytest.mark.parametrize("name, roughness, source, incident", SPECULAR_CASES)
def test11_chi2_specular(mi, name, roughness, source, incident):
    """Samples of wo for ``incident`` against the tabulated density; ires 32 resolves the
    specular cone of r = 0.05 (at ires 8 its trapezoid rule alone fails the test). The zenith
    is not used with fibres along z: light along the fibres gives a forward peak, no cone."""
    import drjit as dr

    S = sggx.fibre_matrix(AXES[name], roughness)
    S_jit = mi.Matrix3f(*(float(x) for x in S.ravel()))
    wi = mi.Vector3f(*incident)
    plugin = mitsuba_sggx(mi, S)

    def own_sample(u):
        return sggx.specular_sample(S_jit, wi, u[0], u[1])

    def mitsuba_sample(u):
        return plugin.sample(mi.PhaseFunctionContext(), mitsuba_interaction(mi, wi, dr.width(u)), u[0],
                             mi.Point2f(u[1], u[2]))[0]

    def own_pdf(wo):
        return sggx.specular_eval(S_jit, wi, wo)

    def mitsuba_pdf(wo):
        return plugin.eval_pdf(mi.PhaseFunctionContext(), mitsuba_interaction(mi, wi, 1), wo)[1]

    sample, dim = (mitsuba_sample, 3) if source.startswith("Mitsuba's sampler") else (own_sample, 2)
    pdf = mitsuba_pdf if source.endswith("Mitsuba's pdf") else own_pdf
    chi2_run(mi, sample, pdf, dim, ires=32, test_count=CHI2_TESTS)


def diffuse_reference(mi, S, name, roughness, source):
    """The diffuse density for :data:`WI` as a mixture of clamped cosines Σ c_q ⟨wo, m_q⟩⁺: the
    mean of the module's estimate over a midpoint grid of its uniforms, or the sphere quadrature
    of Mitsuba's D (``mi.sggx_pdf``, ``mi.sggx_projected_area``), 2048 nodes each. Both are within
    5e-4 of the maximum of the converged value (256 × 512 nodes), far below the statistical error
    of the densest cell (about 2 % at 10⁶ samples, 0.6 % at 10⁷)."""
    wi = np.asarray(WI)
    if source == "own estimate's mean":
        nodes, weights = visible_normal_nodes(S, wi)
        return nodes, weights / np.pi
    nodes, weights = fibre_sphere_nodes(AXES[name], roughness, 32, 64)
    params = mi.SGGXPhaseFunctionParams(sggx.mitsuba_parameters(S).tolist())
    d = np.array(mi.sggx_pdf(mi.Vector3f(*(mi.Float(nodes[:, i]) for i in range(3))), params), dtype=float)
    area = np.array(mi.sggx_projected_area(mi.Vector3f(*WI), params), dtype=float)[0]
    return nodes, weights * d * np.maximum(nodes @ wi, 0.0) / (np.pi * area)


@pytest.mark.parametrize("name, roughness, source", DIFFUSE_CASES)
def test12_chi2_diffuse(mi, name, roughness, source):
    S = sggx.fibre_matrix(AXES[name], roughness)
    S_jit = mi.Matrix3f(*(float(x) for x in S.ravel()))
    wi = mi.Vector3f(*WI)
    pdf = cosine_mixture_pdf(mi, *diffuse_reference(mi, S, name, roughness, source))

    def sample(u):
        return sggx.diffuse_sample(S_jit, wi, u[0], u[1], u[2], u[3])

    chi2_run(mi, sample, pdf, 4, ires=8, test_count=CHI2_TESTS, res=51)


@pytest.mark.validate
@pytest.mark.parametrize("name", AXES)
@pytest.mark.parametrize("roughness", (0.1, 0.6))
def test13_chi2_heavier(mi, name, roughness):
    """Ten times the samples, two more roughnesses, both phase functions against Mitsuba's D."""
    S = sggx.fibre_matrix(AXES[name], roughness)
    S_jit = mi.Matrix3f(*(float(x) for x in S.ravel()))
    wi = mi.Vector3f(*WI)
    plugin = mitsuba_sggx(mi, S)
    test_count = 2 * len(AXES) * 2
    diffuse_pdf = cosine_mixture_pdf(mi, *diffuse_reference(mi, S, name, roughness, "quadrature of Mitsuba's D"))
    chi2_run(mi, lambda u: sggx.specular_sample(S_jit, wi, u[0], u[1]),
             lambda wo: plugin.eval_pdf(mi.PhaseFunctionContext(), mitsuba_interaction(mi, wi, 1), wo)[1],
             2, ires=32, test_count=test_count, sample_count=10_000_000)
    chi2_run(mi, lambda u: sggx.diffuse_sample(S_jit, wi, u[0], u[1], u[2], u[3]),
             diffuse_pdf, 4, ires=8, test_count=test_count, sample_count=10_000_000, res=51)
