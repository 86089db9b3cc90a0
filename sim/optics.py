"""Optical properties of a yarn: a homogeneous participating medium.

Each yarn is a homogeneous medium with extinction coefficient σ_t (1/mm),
single-scattering albedo (scattering / extinction) and a Henyey–Greenstein phase
function of asymmetry g. Yarn boundaries are *index-matched*: the refractive index
inside equals the surrounding air (n = 1), so a ray crosses a yarn surface without
refraction or Fresnel reflection; only the medium it travels through changes.
Gaps between yarns are empty (σ_t = 0) unless the cloth has *fuzz* (:class:`Fuzz`): loose
fibres (hairiness) that fill the space between the yarns with a dilute medium and reach a given
height beyond the yarns' envelope on each face. A *coating* (:class:`Coating`) puts a thin clear
film over every yarn: the ray still crosses unbent, but part of the light reaching a yarn surface
is reflected off it (:func:`film_reflectance`), into a gloss lobe about the mirror direction. A
*surface* (:class:`Surface`) instead gives the yarns a refractive index: a rough dielectric boundary
that reflects and refracts the light crossing it (:mod:`sim.dielectric`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from weave.yarn_schema import check_fields, quantities

_FUZZ, _COATING, _SURFACE = quantities("fuzz"), quantities("coating"), quantities("surface")
#: Largest gloss-lobe asymmetry of a coating (HG's float32 sampling stays exact below it).
MAX_GLOSS = _COATING["gloss"].upper


@dataclass(frozen=True)
class YarnOptics:
    """The medium inside one yarn: the ``yarn`` quantities ``sigma_t_per_mm``, ``albedo`` and ``g`` of
    :data:`weave.yarn_schema.QUANTITIES`, checked against their ranges there.

    Parameters
    ----------
    sigma_t_per_mm : float
        Extinction coefficient σ_t, 1/mm (0 = transparent yarn).
    albedo : float
        Single-scattering albedo.
    g : float
        Henyey–Greenstein asymmetry; 0 is isotropic, g > 0 scatters forwards (``"hg"`` only).
    fibre_model : {"hg", "sggx"}
        ``"hg"`` (default): extinction σ_t in every direction, the HG phase function. ``"sggx"``:
        fibres (:mod:`sim.sggx`): σ_t(ω) = σ_t · σ(ω) along ω, largest (σ_t) across the fibres, and
        the specular microflake phase function; ``g`` is not used.
    fibre_roughness : float
        With ``"sggx"``: r in (0, 1], the fibres' projected area along their axis over across it
        (1: isotropic).
    twist_deg : float
        With ``"sggx"``: the fibre axis turned from the yarn's direction about the cloth normal
        (:func:`fibre_axis`), degrees; with ``fibre_helix="on"`` the helix angle at the yarn's surface
        (:func:`helix_axis`).
    fibre_crimp : {"off", "on"}
        With ``"sggx"`` only (refused otherwise): ``"on"``, the fibre axis at a point follows the slope of the yarn's centreline
        there (:func:`crimped_axis`: the tracer then samples flights by delta tracking); ``"off"``
        (default), one axis per yarn in the cloth plane.
    fibre_helix : {"off", "on"}
        With ``"sggx"`` only (refused otherwise): ``"on"``, the fibres wind on helices about the yarn's
        centreline (:func:`helix_axis`; the tracer then samples flights by delta tracking, as with the
        crimp, whose tangent the helix turns where both are on); ``"off"`` (default), the twist turns one
        axis per yarn about the cloth normal.
    fibre_diffuse : float
        With ``"sggx"`` only (refused otherwise): q in [0, 1], the fraction of the flakes that are
        diffuse: the phase function is (1 − q) × the specular flakes' + q × the diffuse flakes'
        (:mod:`sim.sggx`; the tracer, :mod:`sim.tracer`). 0 (default): specular flakes only.

    Raises
    ------
    weave.errors.InputError
        A value out of its range (``[optics]: Yarn Albedo=1.5 must be in [0, 1]``).
    """

    sigma_t_per_mm: float
    albedo: float
    g: float
    fibre_model: str = "hg"
    fibre_roughness: float = 1.0
    twist_deg: float = 0.0
    fibre_crimp: str = "off"
    fibre_helix: str = "off"
    fibre_diffuse: float = 0.0

    def __post_init__(self):
        check_fields(self, "yarn", section="optics")

    @property
    def fibres(self) -> bool:
        """Whether the medium is one of SGGX fibres."""
        return self.fibre_model == "sggx"

    @property
    def crimped(self) -> bool:
        """Whether the medium is one of SGGX fibres whose axis follows the centreline's crimp."""
        return self.fibres and self.fibre_crimp == "on"

    @property
    def helical(self) -> bool:
        """Whether the medium is one of SGGX fibres that wind on helices about the yarn's centreline."""
        return self.fibres and self.fibre_helix == "on"


def fibre_axis(system: str, twist_deg: float) -> np.ndarray:
    """The fibre axis (3,) of a yarn of ``system``: the system's direction in the sample frame
    (docs/formats.md: warp along y, weft along x) turned by ``twist_deg`` about the cloth normal z,
    counter-clockwise seen from the front. One axis per yarn, in the cloth plane; with ``fibre_crimp="on"``
    it is tilted by the centreline's slope at each point (:func:`crimped_axis`). A twisted yarn's
    helix is followed with ``fibre_helix="on"`` (:func:`helix_axis`), whose axis on the top of a
    straight yarn is this one."""
    t = np.radians(float(twist_deg))
    along = np.array([0.0, 1.0]) if system == "warp" else np.array([1.0, 0.0])
    c, s = np.cos(t), np.sin(t)
    return np.array([c * along[0] - s * along[1], s * along[0] + c * along[1], 0.0])


def crimped_axis(axis, slope):
    """The fibre axis where a yarn's centreline climbs with ``slope`` dz/ds along the yarn: the
    normalised ``axis + slope · z`` (``axis``: :func:`fibre_axis`, in the cloth plane). That is the
    centreline's tangent ``along + slope · z`` turned by the twist about the cloth normal, which
    leaves z alone. numpy (axis (..., 3), slope (...)) or Dr.Jit (Vector3f, Float) arrays."""
    if isinstance(axis, np.ndarray):
        v = np.asarray(axis, dtype=float) + np.asarray(slope, dtype=float)[..., None] * np.array([0.0, 0.0, 1.0])
        return v / np.linalg.norm(v, axis=-1, keepdims=True)
    import drjit as dr
    import mitsuba as mi

    return dr.normalize(mi.Vector3f(axis.x, axis.y, axis.z + slope))


def helix_axis(tangent, lateral, u, v, half_width, half_height, exponent, cos_twist, sin_twist):
    """The fibre axis of a twisted yarn at a point of its section: the fibres wind on helices about
    the centreline (the classical geometry of yarn twist).

    The point lies at ``(u, v)`` in its yarn's vertical section (:mod:`weave.yarn_model`): its lateral
    and vertical offsets from the centreline over the semi-axes ``half_width`` and ``half_height``, so
    the section's boundary is ``|u|ⁿ + |v|ⁿ = 1`` (n = ``exponent``) and ρ/R = (|u|ⁿ + |v|ⁿ)^(1/n) is
    the point's normalised radius (taken as 1 where a mesh reaches past the ideal surface). With t the
    centreline's unit tangent (``tangent``: the yarn's direction, or with the crimp its tilted one) and
    n_r the outward normal of the section's contour through the point (the radial direction of a round
    section; of a flattened or squarer one the normal of the shape the fibres wind on there), made
    perpendicular to t, the axis is

        a = cos α t + sin α (n_r × t),    tan α = (ρ/R) tan α_s,

    α_s the twist (``cos_twist``, ``sin_twist`` its cosine and sine, |α_s| ≤ 90°): t on the centreline,
    the twist at the surface. On the top of a straight yarn (n_r = +z) that is t turned by α_s about
    the cloth normal, counter-clockwise seen from the front: :func:`fibre_axis`; on its bottom the mirror
    turn, on its sides the fibres climb or fall through the cloth. Positive α_s winds left-handed
    helices (S twist), negative right-handed (Z). With the crimp the top axis keeps the angle α_s to
    the tilted tangent (:func:`crimped_axis` turns before it tilts: the two agree where the slope is 0).

    Parameters
    ----------
    tangent, lateral : (..., 3) float or Dr.Jit Vector3f
        The unit tangent t and the unit direction of the lateral offset (x for warp, y for weft).
    u, v, half_width, half_height, exponent : (...) float or Dr.Jit Float
        The offsets over the semi-axes, the semi-axes (mm) and the power-ellipse exponent n (>= 2).
    cos_twist, sin_twist : float or Dr.Jit Float
    """
    if isinstance(u, np.ndarray) or np.isscalar(u):
        n = np.asarray(exponent, dtype=float)
        au, av = np.abs(u), np.abs(v)
        q = np.minimum((au ** n + av ** n) ** (1.0 / n), 1.0)
        # the contour's normal: the gradient of |u|ⁿ + |v|ⁿ in mm (up to a factor)
        g = ((np.sign(u) * au ** (n - 1.0) / half_width)[..., None] * lateral
             + (np.sign(v) * av ** (n - 1.0) / half_height)[..., None] * np.array([0.0, 0.0, 1.0]))
        g = g - np.sum(g * tangent, axis=-1, keepdims=True) * tangent
        length = np.linalg.norm(g, axis=-1, keepdims=True)
        radial = np.where(length > 0, g / np.where(length > 0, length, 1.0), 0.0)
        w = cos_twist * tangent + (q * sin_twist)[..., None] * np.cross(radial, tangent)
        norm = np.linalg.norm(w, axis=-1, keepdims=True)
        return np.where(norm > 0, w / np.where(norm > 0, norm, 1.0), tangent)
    import drjit as dr
    import mitsuba as mi

    au, av = dr.abs(u), dr.abs(v)
    q = dr.minimum(dr.power(dr.power(au, exponent) + dr.power(av, exponent), dr.rcp(exponent)), 1.0)
    gu = dr.select(u < 0, -1.0, 1.0) * dr.power(au, exponent - 1.0) / half_width
    gv = dr.select(v < 0, -1.0, 1.0) * dr.power(av, exponent - 1.0) / half_height
    g = lateral * gu + mi.Vector3f(0.0, 0.0, 1.0) * gv
    g = g - tangent * dr.dot(g, tangent)
    length = dr.norm(g)
    radial = dr.select(length > 0, g * dr.rcp(dr.maximum(length, 1e-30)), 0.0)  # no normal on the centreline
    w = tangent * cos_twist + dr.cross(radial, tangent) * (q * sin_twist)
    norm = dr.norm(w)
    return dr.select(norm > 0, w * dr.rcp(dr.maximum(norm, 1e-30)), tangent)


@dataclass(frozen=True)
class Fuzz:
    """The cloth's fibre fuzz: one homogeneous medium in the space between the yarns and in a
    layer of ``height_mm`` over each face (the tracer scene's z range grows by it on both sides).

    Real yarns shed loose and protruding fibres; seen from a distance they are a haze around the
    yarns. It scatters light that would pass a gap straight (so it lowers the openness), and it
    lifts the light that leaves at grazing angles, where a layer's optical depth along the path
    is ``tau / cos``. Fibre fuzz of this kind is what cloth-appearance models add around their
    yarn cores (the "fly-away" fibres of fibre-level cloth models). The tracer (:mod:`sim.tracer`)
    and what it feeds (sweeps, Klems exports, calibrations) see it; the Mitsuba yarn-level renders of
    :mod:`weave_sim.render.yarn_level` draw the bare yarns.

    Parameters
    ----------
    sigma_t_per_mm : float
        Extinction coefficient, 1/mm (0: no fuzz; the height is then ignored).
    height_mm : float
        Height of the layer beyond the yarns on each face, mm.
    albedo : float
        Single-scattering albedo.
    g : float
        Henyey–Greenstein asymmetry.

    The ``fuzz`` quantities of :data:`weave.yarn_schema.QUANTITIES` (ranges and defaults there);
    a value out of range is an :class:`weave.errors.InputError`.
    """

    sigma_t_per_mm: float = _FUZZ["sigma_t_per_mm"].default
    height_mm: float = _FUZZ["height_mm"].default
    albedo: float = _FUZZ["albedo"].default
    g: float = _FUZZ["g"].default

    def __post_init__(self):
        check_fields(self, "fuzz", section="optics")

    @property
    def present(self) -> bool:
        """Whether there is any fuzz (σ_t > 0)."""
        return self.sigma_t_per_mm > 0.0


@dataclass(frozen=True)
class Coating:
    """A thin clear film of refractive index ``index`` over every yarn surface (the PVC of a coated
    screen yarn), its surface as glossy as ``gloss``.

    The film is thin against the yarn and thick against the wavelength (no interference). A ray
    reaching a yarn surface, from outside or inside, is reflected with the film's reflectance
    :func:`film_reflectance` at its angle, into the gloss lobe about the mirror direction on the
    side it came from (:mod:`sim.phase`: HG of asymmetry ``gloss`` about the mirror direction,
    folded off the surface); otherwise it crosses unbent (the film's two parallel faces undo each
    other's refraction). The film absorbs nothing. Reflection is what makes a coated screen's gaps
    pass light at oblique incidence that bare yarns would take in: at grazing angles on the gap
    walls the reflectance approaches 1, and the light goes on near the straight-through direction.
    The tracer (:mod:`sim.tracer`) and what it feeds see it; the Mitsuba yarn-level renders of
    :mod:`weave_sim.render.yarn_level` draw uncoated yarns.

    Parameters
    ----------
    index : float
        Refractive index of the film (1: no coating; PVC about 1.54).
    gloss : float
        Asymmetry of the gloss lobe, up to :data:`MAX_GLOSS`: 0 spreads the reflected light over
        the hemisphere (as HG(0) folded: uniformly), towards 1 a mirror.

    The ``coating`` quantities of :data:`weave.yarn_schema.QUANTITIES` (ranges and defaults
    there); a value out of range is an :class:`weave.errors.InputError`.
    """

    index: float = _COATING["index"].default
    gloss: float = _COATING["gloss"].default

    def __post_init__(self):
        check_fields(self, "coating", section="optics")

    @property
    def present(self) -> bool:
        """Whether there is a coating (index > 1)."""
        return self.index > 1.0


@dataclass(frozen=True)
class Surface:
    """The yarns' rough dielectric surface: the boundary between the air (or the fibre fuzz), index 1,
    and every yarn, of refractive index ``index`` and GGX roughness ``roughness``.

    A ray reaching a yarn surface, from outside or inside, is reflected or refracted there by the
    microfacet BSDF of :mod:`sim.dielectric` (Fresnel, total internal reflection from inside); the
    surface absorbs nothing. Unlike a :class:`Coating` the ray is bent where it crosses. A perfectly
    smooth surface is outside the range: next-event estimates need a lobe of finite density. The
    tracer (:mod:`sim.tracer`) and what it feeds see it, and the close-up renders of
    :mod:`weave_sim.render.yarn_level` draw it (Mitsuba's ``roughdielectric``).

    Parameters
    ----------
    index : float
        Refractive index of the yarns relative to the air (1: no surface).
    roughness : float
        GGX α of the microfacets.

    The ``surface`` quantities of :data:`weave.yarn_schema.QUANTITIES` (ranges and defaults there);
    a value out of range is an :class:`weave.errors.InputError`.
    """

    index: float = _SURFACE["index"].default
    roughness: float = _SURFACE["roughness"].default

    def __post_init__(self):
        check_fields(self, "surface", section="optics")

    @property
    def present(self) -> bool:
        """Whether there is a surface (index > 1)."""
        return self.index > 1.0


def film_reflectance(cos_i, index, sqrt=np.sqrt):
    """Reflectance of a thin non-absorbing film of refractive index ``index`` in air, at incidence
    cosine ``cos_i`` in [0, 1]: numpy arrays, or Dr.Jit arrays with ``sqrt=dr.sqrt`` (inside a
    kernel Dr.Jit's power operator would evaluate).

    Unpolarised Fresnel reflectance F of one face, and the incoherent sum over the film's internal
    reflections, R = 2F / (1 + F) (Mitsuba's ``thindielectric``): 2(n−1)²/(n²+1) at normal
    incidence, 1 at grazing. Its transmission 1 − R goes straight on. For index > 1 (at 1 and grazing
    incidence it is 0/0; an uncoated scene never calls it).
    """
    c = abs(cos_i)
    ct = sqrt(1.0 - (1.0 - c * c) / (index * index))  # cosine inside the film (Snell); > 0 for n > 1
    rs = (c - index * ct) / (c + index * ct)
    rp = (index * c - ct) / (index * c + ct)
    f = 0.5 * (rs * rs + rp * rp)
    return 2.0 * f / (1.0 + f)


def coating_from_settings(config) -> Coating | None:
    """The :class:`Coating` of :class:`weave.private_settings.WeaveSimSettings`, or None where it has none."""
    coating = Coating(config.coating.index, config.coating.gloss)
    return coating if coating.present else None


def surface_from_settings(config) -> Surface | None:
    """The :class:`Surface` of :class:`weave.private_settings.WeaveSimSettings`, or None where it has none."""
    surface = Surface(config.surface.index, config.surface.roughness)
    return surface if surface.present else None


def fuzz_from_settings(config) -> Fuzz | None:
    """The :class:`Fuzz` of :class:`weave.private_settings.WeaveSimSettings`, or None where it has none."""
    fuzz = Fuzz(**dataclasses.asdict(config.fuzz))
    return fuzz if fuzz.present else None


def optics_from_settings(config) -> dict:
    """``{"warp": YarnOptics, "weft": YarnOptics}`` from :class:`weave.private_settings.WeaveSimSettings`."""
    return {system: YarnOptics(getattr(config, system).sigma_t_per_mm, getattr(config, system).albedo,
                               getattr(config, system).g, getattr(config, system).fibre_model,
                               getattr(config, system).fibre_roughness, getattr(config, system).twist_deg,
                               getattr(config, system).fibre_crimp, getattr(config, system).fibre_helix,
                               getattr(config, system).fibre_diffuse)
            for system in ("warp", "weft")}
