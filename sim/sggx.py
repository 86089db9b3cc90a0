"""SGGX microflake media for fibre-aligned yarns: projected area, flake normals, phase functions.

A yarn seen as a medium of fibres is a *microflake* medium: tiny flakes whose normals are spread
about the plane across the fibres. Heitz, Dupuy, Crassin and Dachsbacher's SGGX distribution
("The SGGX microflake distribution", SIGGRAPH 2015) describes their normals by one symmetric
positive-definite 3×3 matrix S, the normals of an ellipsoid:

* projected area         σ(ω)   = √(ωᵀ S ω)                            (:func:`projected_area`)
* normal distribution    D(m)   = 1 / (π √|S| (mᵀ S⁻¹ m)²)             (:func:`ndf`)
* visible normals        D_ω(m) = ⟨ω, m⟩⁺ D(m) / σ(ω)                 (:func:`visible_ndf`)
* extinction             σ_t(ω) = density · σ(ω), 1/mm                 (:func:`sigma_t`)

with ⟨a, b⟩⁺ = max(a·b, 0). D is normalised by its projected area: ∫ D(m) ⟨ω, m⟩⁺ dm = σ(ω) for
every ω, so that D_ω is a density over the sphere. Its own integral ∫ D(m) dm is A/π, A the
surface area of the ellipsoid (4 for S = I): a unit density only where S is scaled to A = π.

Fibres (:func:`fibre_matrix`)
-----------------------------
Fibres along a unit axis a, with projected-area ratio r ("fibre roughness": σ along the fibres
over σ across them; small r, well-aligned fibres), have

    S = r² a aᵀ + (I − a aᵀ) = I − (1 − r²) a aᵀ,   σ(ω)² = 1 − (1 − r²) (a·ω)²,

eigenvalue r² along a and 1 across it. Its ellipsoid is a needle along the fibres, semi-axes
1/√r along a and √r across (projected areas πr end-on and π side-on), and ∫ D dm = 2 (r + asin(e)/e),
e = √(1 − r²). r = 1 is the isotropic medium: S = I, σ ≡ 1, D = 1/π.

The scale of S is a choice (largest eigenvalue 1). Scaling S by c scales D and σ by √c and leaves
D_ω and both phase functions unchanged; it only gives ``density`` its meaning, here σ_t across the
fibres, where it is largest. Chosen so because at r = 1 σ_t = density, the isotropic yarn medium
the tracer has now with the same number; because ``density`` is then a majorant of σ_t(ω) over
every direction (delta tracking); and because it needs no r-dependent factor. (Jakob et al.'s
unit-area normalisation, ∫ D = 1, would make ``density`` the fibre surface per unit volume, with
σ_t = density/4 at r = 1 and a factor that depends on r through the ellipsoid's area.)

Directions
----------
Unit vectors in the sample frame (docs/formats.md). ``wi`` and ``wo`` both point *away* from the
scattering point, as docs/formats.md's directions say where a light is seen from the sample: wi
back towards where the light came from, wo where it goes. This is Mitsuba's convention for phase
functions (its medium interactions carry wi = −ray.d, and its ``hg`` plugin with g > 0 peaks at
wo = −wi; ``tests/test_sggx.py`` pins both). The tracer (:mod:`sim.phase`) works with propagation
directions d_in → d_out and the cosine μ = d_in·d_out, so here wi = −d_in, wo = d_out and
μ = −wi·wo. σ(ω) = σ(−ω): for σ_t the sign does not matter.

Phase functions
---------------
*Specular flakes* (mirrors): f(wi → wo) = D(h) / (4 σ(wi)), h = (wi + wo) / |wi + wo|
(:func:`specular_eval`). :func:`specular_sample` draws it exactly: a normal m from D_wi
(:func:`sample_visible_normal`, Heitz et al.'s algorithm), then wi mirrored about m, so a walk's
weight is 1 (times the albedo). At r = 1, f = 1/(4π). For fibres the lobe is a cone about the
axis (wo·a = −wi·a, the specular cone of a hair), as wide as r allows; light along the fibres
(σ(wi) = r) goes on forwards. Mitsuba's ``sggx`` plugin evaluates this same f; its sampler (3.9)
projects S into the frame of wi with that rotation transposed, right only where Mitsuba's frame
of wi is the identity (wi = +z): do not use it as a reference elsewhere.

*Diffuse flakes* (Lambertian): f(wi → wo) = (1/π) ∫ D_wi(m) ⟨wo, m⟩⁺ dm, which has no closed form.
:func:`diffuse_sample` draws m from D_wi, then wo cosine-distributed about m; :func:`diffuse_eval`
is the unbiased one-sample estimate ⟨wo, m⟩⁺ / π with m drawn from D_wi by two uniforms of its
own: its mean over them is f (next-event estimation can use it as it is). This is the variant of
Heitz et al.; Mitsuba's ``sggx`` plugin has it commented out and takes no ``diffuse`` parameter.
At r = 1, f is the Lambertian sphere's, (2/(3π²)) (sin α + (π − α) cos α), cos α = wi·wo.

Both integrate to 1 over wo. Reciprocity holds for the scattering coefficient, not for f:
σ(wi) f(wi → wo) = σ(wo) f(wo → wi) (= D(h)/4 for mirrors), so f(wi → wo) = f(wo → wi) only
where σ(wi) = σ(wo).

Arrays
------
Every function takes numpy arrays (S ``(..., 3, 3)``, directions ``(..., 3)``, uniforms ``(...)``,
broadcast together; computed in float64) or Dr.Jit arrays (``mi.Matrix3f``, ``mi.Vector3f``,
``mi.Float``, for the tracer's kernels: lanes switched by masks, no Python branch on values) and
returns the same kind. The kind is read from the direction argument (the axis, the eigenvectors).
The mathematics is written once, on the entries (S as Mitsuba's six S_xx, S_yy, S_zz, S_xy, S_xz,
S_yz); this module imports numpy only, and Dr.Jit is imported when Dr.Jit arrays come in (so it
is loaded already). Only the numpy forms of :func:`fibre_matrix` and :func:`matrix_from_eigen`
check their input; the others trust S to be symmetric positive definite and directions to be
unit vectors.
"""

from __future__ import annotations

import functools
import sys
from dataclasses import dataclass
from typing import Callable

import numpy as np

from weave.errors import InputError

INV_PI = 1.0 / np.pi

#: Floor of mᵀ adj(S) m in :func:`ndf`: positive for a positive-definite S, floored so that its
#: square stays a normal float32 (> 1.2e-38) and D stays finite for a degenerate one.
QUADRATIC_FLOOR = 1e-18

#: |wi + wo|² below which the half vector is undefined (wo = −wi, light going straight on, which
#: only a flake seen exactly edge-on reflects): :func:`specular_eval` gives 0 there.
HALF_VECTOR_FLOOR = 1e-12

#: Tolerance of :func:`matrix_from_eigen`'s check that the eigenvectors are orthonormal.
UNIT_TOLERANCE = 1e-6


@dataclass(frozen=True)
class _ArrayKind:
    """The operations the mathematics needs on one kind of array, and its reading and writing of
    vectors (three entries) and matrices (nine entries, row by row)."""
    select: Callable
    sqrt: Callable
    rsqrt: Callable
    maximum: Callable
    copysign: Callable
    sincos: Callable
    vector_entries: Callable   # v -> (x, y, z)
    matrix_entries: Callable   # M -> ((M00, M01, M02), (M10, ...), ...)
    vector: Callable           # (x, y, z) -> v
    matrix: Callable           # nine entries, row by row -> M

    def safe_sqrt(self, x):
        return self.sqrt(self.maximum(x, 0.0))


def _numpy_vector(x, y, z):
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def _numpy_matrix(*entries):
    return np.stack(np.broadcast_arrays(*entries), axis=-1).reshape(np.broadcast(*entries).shape + (3, 3))


def _numpy_vector_entries(v):
    v = np.asarray(v, dtype=float)
    if v.ndim < 1 or v.shape[-1] != 3:
        raise InputError(f"a direction must have shape (..., 3), got {v.shape}", section="sim.sggx")
    return v[..., 0], v[..., 1], v[..., 2]


def _numpy_matrix_entries(m):
    m = np.asarray(m, dtype=float)
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise InputError(f"a matrix must have shape (..., 3, 3), got {m.shape}", section="sim.sggx")
    return tuple(tuple(m[..., r, c] for c in range(3)) for r in range(3))


NUMPY = _ArrayKind(select=np.where, sqrt=np.sqrt, rsqrt=lambda x: 1.0 / np.sqrt(x), maximum=np.maximum,
                   copysign=np.copysign, sincos=lambda x: (np.sin(x), np.cos(x)),
                   vector_entries=_numpy_vector_entries, matrix_entries=_numpy_matrix_entries,
                   vector=_numpy_vector, matrix=_numpy_matrix)


@functools.cache
def _drjit_kind() -> _ArrayKind:
    """The Dr.Jit kind (``mi.Vector3f``, ``mi.Matrix3f`` of the variant set)."""
    import drjit as dr
    import mitsuba as mi

    return _ArrayKind(select=dr.select, sqrt=dr.sqrt, rsqrt=dr.rsqrt, maximum=dr.maximum, copysign=dr.copysign,
                      sincos=dr.sincos, vector_entries=lambda v: (v.x, v.y, v.z),
                      matrix_entries=lambda m: tuple(tuple(m[r, c] for c in range(3)) for r in range(3)),
                      vector=lambda x, y, z: mi.Vector3f(x, y, z), matrix=lambda *entries: mi.Matrix3f(*entries))


def _kind(x) -> _ArrayKind:
    """The kind of ``x``: Dr.Jit for a Dr.Jit array (Dr.Jit is loaded if ``x`` is one), numpy else."""
    dr = sys.modules.get("drjit")
    return _drjit_kind() if dr is not None and dr.is_array_v(x) else NUMPY


# --- The mathematics, on entries: S as (xx, yy, zz, xy, xz, yz), vectors as (x, y, z) -------------

def _sym(kind, S):
    """The six entries of a symmetric S (its upper triangle)."""
    (xx, xy, xz), (_, yy, yz), (_, _, zz) = kind.matrix_entries(S)
    return xx, yy, zz, xy, xz, yz


def _sym_matrix(kind, s):
    xx, yy, zz, xy, xz, yz = s
    return kind.matrix(xx, xy, xz, xy, yy, yz, xz, yz, zz)


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _bilinear(s, a, b):
    """aᵀ S b."""
    xx, yy, zz, xy, xz, yz = s
    return (xx * a[0] * b[0] + yy * a[1] * b[1] + zz * a[2] * b[2]
            + xy * (a[0] * b[1] + a[1] * b[0]) + xz * (a[0] * b[2] + a[2] * b[0]) + yz * (a[1] * b[2] + a[2] * b[1]))


def _det(s):
    xx, yy, zz, xy, xz, yz = s
    return xx * yy * zz + 2.0 * xy * xz * yz - xx * yz * yz - yy * xz * xz - zz * xy * xy


def _adjugate(s):
    """adj(S) = |S| S⁻¹, symmetric: D needs no division by |S|, which is small for thin fibres."""
    xx, yy, zz, xy, xz, yz = s
    return (yy * zz - yz * yz, xx * zz - xz * xz, xx * yy - xy * xy,
            xz * yz - zz * xy, xy * yz - yy * xz, xy * xz - xx * yz)


def _scale(v, c):
    return (v[0] * c, v[1] * c, v[2] * c)


def _normalize(kind, v):
    return _scale(v, kind.rsqrt(_dot(v, v)))


def _combine(frame, local):
    """local[0] frame[0] + local[1] frame[1] + local[2] frame[2]."""
    return tuple(local[0] * frame[0][i] + local[1] * frame[1][i] + local[2] * frame[2][i] for i in range(3))


def _tangents(kind, n):
    """Two unit vectors that make (t, b, n) a right-handed orthonormal frame, without a branch
    (Duff et al. 2017, "Building an orthonormal basis, revisited")."""
    sign = kind.copysign(1.0, n[2])
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    return (1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]), (b, sign + n[1] * n[1] * a, -n[1])


def _cosine_local(kind, u1, u2):
    """A cosine-distributed direction about +z from two uniforms (Malley's method: a uniform point
    of the unit disc, radius √u1 and angle 2π u2, lifted onto the hemisphere)."""
    radius = kind.sqrt(u1)
    sin_phi, cos_phi = kind.sincos(2.0 * np.pi * u2)
    return radius * cos_phi, radius * sin_phi, kind.safe_sqrt(1.0 - u1)


def _area(kind, s, w):
    return kind.safe_sqrt(_bilinear(s, w, w))


def _ndf(kind, s, m):
    det = kind.maximum(_det(s), 0.0)
    q = kind.maximum(_bilinear(_adjugate(s), m, m), QUADRATIC_FLOOR)  # |S| mᵀ S⁻¹ m
    return det * kind.sqrt(det) * INV_PI / (q * q)


def _visible_normal(kind, s, w, u1, u2):
    """A normal drawn from D_w (Heitz et al. 2015, section 5).

    In a frame (k, j, w) the projection of S is S' = M Mᵀ with M upper triangular (columns M_k,
    M_j, M_w below); a cosine-distributed c about w, mapped to M c, is the normal of the
    ellipsoid at the point seen through a uniform point of its outline, i.e. a visible normal.
    """
    k, j = _tangents(kind, w)
    s_kk, s_jj, s_ww = _bilinear(s, k, k), _bilinear(s, j, j), _bilinear(s, w, w)
    s_kj, s_kw, s_jw = _bilinear(s, k, j), _bilinear(s, k, w), _bilinear(s, j, w)
    minor = kind.safe_sqrt(s_jj * s_ww - s_jw * s_jw)  # √ of the (j, w) minor of S'
    inv_sqrt_ww = kind.rsqrt(s_ww)
    inv_minor = 1.0 / minor
    m_kk = kind.safe_sqrt(_det(s)) * inv_minor
    m_kj = -inv_sqrt_ww * (s_kw * s_jw - s_kj * s_ww) * inv_minor
    m_jj = inv_sqrt_ww * minor
    cx, cy, cz = _cosine_local(kind, u1, u2)
    local = (cx * m_kk + cy * m_kj + cz * inv_sqrt_ww * s_kw,
             cy * m_jj + cz * inv_sqrt_ww * s_jw,
             cz * inv_sqrt_ww * s_ww)
    return _normalize(kind, _combine((k, j, w), local))


def _reflect(wi, m):
    """wi mirrored about the normal m (both unit): 2 (wi·m) m − wi."""
    c = 2.0 * _dot(wi, m)
    return tuple(c * m[i] - wi[i] for i in range(3))


# --- S ------------------------------------------------------------------------------------------

def fibre_matrix(axis, roughness):
    """S of fibres along ``axis`` with projected-area ratio ``roughness`` (module docstring).

    Parameters
    ----------
    axis : (..., 3) float, or mi.Vector3f
        The fibre direction (sign irrelevant). The numpy form normalises it; the Dr.Jit form
        takes it as a unit vector.
    roughness : float or (...) float, or mi.Float
        r = σ(axis) / σ(across), in (0, 1]; 1 is isotropic.

    Returns
    -------
    S : (..., 3, 3) float, or mi.Matrix3f
        I − (1 − r²) a aᵀ: eigenvalue r² along the axis, 1 across.

    Examples
    --------
    >>> S = fibre_matrix([1.0, 0.0, 0.0], 0.3)
    >>> round(float(projected_area(S, [1.0, 0.0, 0.0])), 12), float(projected_area(S, [0.0, 0.0, 1.0]))
    (0.3, 1.0)
    """
    kind = _kind(axis)
    a = kind.vector_entries(axis)
    if kind is NUMPY:
        r = np.asarray(roughness, dtype=float)
        if not np.all((r > 0.0) & (r <= 1.0)):
            raise InputError(f"the fibre roughness must lie in (0, 1], got {roughness!r}", section="roughness")
        length = np.sqrt(_dot(a, a))
        if not np.all(np.isfinite(length) & (length > 0.0)):
            raise InputError("the fibre axis must be a finite, non-zero vector", section="axis")
        a = _scale(a, 1.0 / length)
        roughness = r
    c = 1.0 - roughness * roughness
    s = (1.0 - c * a[0] * a[0], 1.0 - c * a[1] * a[1], 1.0 - c * a[2] * a[2],
         -c * a[0] * a[1], -c * a[0] * a[2], -c * a[1] * a[2])
    return _sym_matrix(kind, s)


def matrix_from_eigen(eigenvectors, eigenvalues):
    """S = V diag(λ) Vᵀ from its eigen-decomposition (what ``np.linalg.eigh`` returns, swapped).

    Parameters
    ----------
    eigenvectors : (..., 3, 3) float, or mi.Matrix3f
        V, orthonormal, eigenvectors as columns.
    eigenvalues : (..., 3) float, or mi.Vector3f
        λ, positive: the squared projected areas σ² seen along each eigenvector.

    Examples
    --------
    >>> S = matrix_from_eigen(np.eye(3), [0.09, 1.0, 1.0])   # fibres along x, r = 0.3
    >>> bool(np.allclose(S, fibre_matrix([1.0, 0.0, 0.0], 0.3)))
    True
    """
    kind = _kind(eigenvectors)
    v = kind.matrix_entries(eigenvectors)
    lam = kind.vector_entries(eigenvalues)
    if kind is NUMPY:
        if not np.all(np.stack(lam) > 0.0):
            raise InputError(f"the eigenvalues must be positive, got {np.asarray(eigenvalues).tolist()}",
                             section="eigenvalues")
        gram = np.einsum("...ri,...rj->...ij", np.asarray(eigenvectors, dtype=float), np.asarray(eigenvectors, float))
        if not np.allclose(gram, np.eye(3), rtol=0.0, atol=UNIT_TOLERANCE):
            raise InputError("the eigenvectors must be orthonormal columns", section="eigenvectors")

    def entry(r, c):
        return sum(lam[i] * v[r][i] * v[c][i] for i in range(3))

    return _sym_matrix(kind, (entry(0, 0), entry(1, 1), entry(2, 2), entry(0, 1), entry(0, 2), entry(1, 2)))


def mitsuba_parameters(S) -> np.ndarray:
    """S's six entries (..., 6) in the order of Mitsuba's ``sggx`` plugin: S_xx, S_yy, S_zz, S_xy,
    S_xz, S_yz (numpy only; the plugin reads them from a six-channel ``gridvolume``)."""
    return np.stack(np.broadcast_arrays(*_sym(NUMPY, S)), axis=-1)


# --- The distribution -----------------------------------------------------------------------------

def projected_area(S, w):
    """σ(w) = √(wᵀ S w), the flakes' projected area seen along ``w`` (a unit vector)."""
    kind = _kind(w)
    return _area(kind, _sym(kind, S), kind.vector_entries(w))


def sigma_t(density, S, w):
    """The extinction coefficient along ``w``, density · σ(w) (1/mm for ``density`` in 1/mm: σ_t
    across the fibres, module docstring)."""
    return density * projected_area(S, w)


def ndf(S, m):
    """D(m), sr⁻¹, at the unit normal ``m``: normalised by projected area (module docstring)."""
    kind = _kind(m)
    return _ndf(kind, _sym(kind, S), kind.vector_entries(m))


def visible_ndf(S, w, m):
    """D_w(m) = ⟨w, m⟩⁺ D(m) / σ(w), sr⁻¹: the normals of the flakes seen from ``w``, a density."""
    kind = _kind(m)
    s, w, m = _sym(kind, S), kind.vector_entries(w), kind.vector_entries(m)
    return kind.maximum(_dot(w, m), 0.0) * _ndf(kind, s, m) / _area(kind, s, w)


def sample_visible_normal(S, w, u1, u2):
    """A unit normal drawn from D_w by two uniforms in [0, 1) (Heitz et al.'s algorithm)."""
    kind = _kind(w)
    return kind.vector(*_visible_normal(kind, _sym(kind, S), kind.vector_entries(w), u1, u2))


# --- Phase functions ------------------------------------------------------------------------------

def specular_eval(S, wi, wo):
    """The specular flakes' phase function f(wi → wo) = D(h) / (4 σ(wi)), sr⁻¹ (both directions
    away from the scattering point; 0 at wo = −wi, where h is undefined)."""
    kind = _kind(wi)
    s, wi, wo = _sym(kind, S), kind.vector_entries(wi), kind.vector_entries(wo)
    h = tuple(wi[i] + wo[i] for i in range(3))
    length2 = _dot(h, h)
    h = _scale(h, kind.rsqrt(kind.maximum(length2, HALF_VECTOR_FLOOR)))
    value = 0.25 * _ndf(kind, s, h) / _area(kind, s, wi)
    return kind.select(length2 > HALF_VECTOR_FLOOR, value, 0.0)


def specular_sample(S, wi, u1, u2):
    """wo drawn from :func:`specular_eval` (S, wi, ·) by two uniforms: wi mirrored about a normal
    drawn from D_wi. The density is :func:`specular_eval`, so the weight is 1."""
    kind = _kind(wi)
    s, wi = _sym(kind, S), kind.vector_entries(wi)
    m = _visible_normal(kind, s, wi, u1, u2)
    return kind.vector(*_normalize(kind, _reflect(wi, m)))


def diffuse_eval(S, wi, wo, u1, u2):
    """One-sample estimate of the diffuse flakes' phase function f(wi → wo), sr⁻¹: ⟨wo, m⟩⁺ / π
    at a normal m drawn from D_wi by ``u1``, ``u2``. Unbiased: its mean over uniform (u1, u2) is
    f (module docstring); draw them independently of those that drew wo."""
    kind = _kind(wi)
    m = _visible_normal(kind, _sym(kind, S), kind.vector_entries(wi), u1, u2)
    return kind.maximum(_dot(kind.vector_entries(wo), m), 0.0) * INV_PI


def diffuse_sample(S, wi, u1, u2, u3, u4):
    """wo drawn from the diffuse flakes' phase function by four uniforms: a normal m from D_wi
    (``u1``, ``u2``), then wo cosine-distributed about m (``u3``, ``u4``). The weight is 1."""
    kind = _kind(wi)
    m = _visible_normal(kind, _sym(kind, S), kind.vector_entries(wi), u1, u2)
    t, b = _tangents(kind, m)
    return kind.vector(*_normalize(kind, _combine((t, b, m), _cosine_local(kind, u3, u4))))
