"""The calibrated parameters: their boxes, the free set by default, the draft's own values, the draft
with calibrated values, and the optimiser's unit box.

:data:`PARAMETERS` (each a :class:`fit.parameters.Parameter`, its box the range of its quantity in
:data:`weave.yarn_schema.QUANTITIES`, narrowed where :data:`NARROWED` says why), :data:`DEFAULT_FREE`, the
groups of names the stages treat apart (:data:`FUZZ`, :data:`SURFACE`, :data:`GEOMETRY`; :data:`FIBRES`, the SGGX
yarns' fibre roughness and twist, are optics, free only on SGGX drafts: :func:`check_fibres`, reported only there:
:func:`reported_parameters`; ``g``, unused where every yarn is SGGX, is left out of the free set there:
:func:`unused_free`; :data:`DIELECTRIC`, the yarns' dielectric surface, never with a coating: :func:`check_surface`),
:func:`draft_values`
and :func:`calibrated_draft` (the values written into the draft and its ``[PRIVATE WEAVE-SIM]`` section),
:func:`mean_thickness` and :class:`Coordinates` (σ_t through the optical depth, :data:`OPTICAL_DEPTH_BOX`).
The calibration that fits them: :mod:`weave_sim.twin.calibrate`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from fit.parameters import Parameter
from weave.draft import Draft
from weave.errors import InputError
from weave.private_settings import settings as draft_settings
from weave.yarn_schema import quantity


#: Calibrated parameter -> the schema quantity it sets (:data:`weave.yarn_schema.QUANTITIES`: its unit and
#: range), the yarns' shared by warp and weft.
SCHEMA = {"sigma_t": ("yarn", "sigma_t_per_mm"), "albedo": ("yarn", "albedo"), "albedo_weft": ("yarn", "albedo"),
          "g": ("yarn", "g"),
          "fill": ("yarn", "fill"), "flattening": ("yarn", "flattening"),
          "section_exponent": ("yarn", "section_exponent"), "fuzz_g": ("fuzz", "g"),
          "coating_index": ("coating", "index"), "coating_gloss": ("coating", "gloss"),
          "surface_index": ("surface", "index"), "surface_roughness": ("surface", "roughness"),
          "fibre_roughness": ("yarn", "fibre_roughness"), "twist": ("yarn", "twist_deg")}
#: Where the search's box is narrower than the schema's range: parameter -> (lower, upper, why).
NARROWED = {
    "sigma_t": (0.05, 400.0, "a log box needs a lower bound above 0; the upper is the opaque yarn of the geometry "
                "stage (σ_t moves as the optical depth, OPTICAL_DEPTH_BOX, and is clipped into this box)"),
    "albedo": (0.02, 0.995, "fibres that absorb all or nothing are left out"),
    "albedo_weft": (0.02, 0.995, "as albedo"),
    "g": (-0.5, 0.95, "fibre media scatter forwards: strong back-scattering and near-delta lobes are left out"),
    "fuzz_g": (-0.5, 0.95, "as g"),
    "fill": (0.6, 0.985, "a loose cloth's gaps are the covers' to open, not the fill's; above it the gaps close"),
    "coating_index": (1.0, 2.0, "clear polymer films (PVC about 1.54) lie well inside it"),
    "coating_gloss": (0.0, 0.99, "a sharper lobe is narrower than a measured patch: a mirror to the loss"),
    "surface_index": (1.2, 2.0, "fibre polymers lie at 1.3-1.7; towards 1 the rough boundary's refracted lobe "
                      "narrows to a spike (its width about alpha (n - 1)) that next-event estimates through a "
                      "patch resolve only with many more walks"),
    "fibre_roughness": (0.02, 1.0, "a log box needs a lower bound above 0; at 0.02 the fibres' specular cone (about "
                        "2r rad wide) is already far narrower than a Klems patch (about 0.2 rad)"),
}
#: The fuzz in lengths of the mean yarn thickness (so that it scales with the cloth): parameter -> (the schema
#: quantity it is made from, the upper bound; the lower is the quantity's, 0: none).
RELATIVE = {"fuzz_depth": (("fuzz", "sigma_t_per_mm"), 2.0), "fuzz_height": (("fuzz", "height_mm"), 1.0)}


def _parameter(name: str, transform: str, description: str) -> Parameter:
    """The calibrated parameter ``name`` with its box: the schema's range of its quantity, or that range
    narrowed (:data:`NARROWED`); a fuzz length's from :data:`RELATIVE`."""
    if name in RELATIVE:
        (group, field), upper = RELATIVE[name]
        return Parameter(name, quantity(group, field).lower, upper, transform, description=description)
    q = quantity(*SCHEMA[name])
    lower, upper = NARROWED.get(name, (q.lower, q.upper))[:2]
    if not (q.contains(lower) and q.contains(upper)):
        raise ValueError(f"the box of {name} [{lower}, {upper}] lies outside {q.wif_key()}'s range {q.range_text()}")
    return Parameter(name, lower, upper, transform, unit=q.unit, description=description)


PARAMETERS = {p.name: p for p in (
    # above 1 the yarns, held within their fill of the cell, flatten and grow taller (the area is kept);
    # the thickness is no [PRIVATE WEAVE-SIM] quantity: this box is the calibration's own
    Parameter("cover_warp", 0.3, 1.6, "linear", description="warp thickness / warp spacing"),
    Parameter("cover_weft", 0.3, 1.6, "linear", description="weft thickness / weft spacing"),
    _parameter("sigma_t", "log", "yarn extinction coefficient (both systems)"),
    _parameter("albedo", "linear", "single-scattering albedo (both systems; the warp's alone where albedo_weft is "
               "free)"),
    # one structure, two faces: a weave whose faces show different systems (a 3/1 twill: warp in front, weft
    # behind) differs face to face where the systems' optics do
    _parameter("albedo_weft", "linear", "single-scattering albedo of the weft alone (free: its own; else the weft "
               "shares albedo, and the report gives no value of its own)"),
    _parameter("g", "linear", "Henyey-Greenstein asymmetry (both systems)"),
    _parameter("fill", "linear", "fraction of the room between yarn centres a flattened yarn may fill (both "
               "systems): the gaps of a dense cloth"),
    _parameter("flattening", "log", "width-to-height ratio of a yarn's free span (both systems): how deep the gaps "
               "are for their width, so how the openness falls with incidence"),
    # an elliptical edge blocks a tilted sight-line by a width growing as θ² at first, a square one as tan θ
    _parameter("section_exponent", "log", "power-ellipse exponent of the yarn sections (both systems; 2 = "
               "ellipse): how square the gaps' edges are, so how soon the openness falls with incidence"),
    # the fuzz (sim.optics.Fuzz)
    _parameter("fuzz_depth", "linear", "optical depth of the fibre fuzz across a mean yarn thickness (fuzz sigma_t x "
               "mean yarn thickness; 0 = none): light it scatters out of the gaps' straight path and into grazing "
               "exits"),
    _parameter("fuzz_height", "linear", "height of the fuzz layer beyond the yarns on each face, in mean yarn "
               "thicknesses"),
    _parameter("fuzz_g", "linear", "Henyey-Greenstein asymmetry of the fuzz (its albedo is the yarns')"),
    # the coating (sim.optics.Coating): a thin film that reflects light off the yarn surfaces
    _parameter("coating_index", "linear", "refractive index of a thin clear film over the yarns (1 = none): it "
               "reflects light off the gap walls, so that the gaps pass more at oblique incidence, around the "
               "straight-through direction"),
    _parameter("coating_gloss", "linear", "asymmetry of the coating's reflection lobe about the mirror direction "
               "(towards 1 a mirror)"),
    # the yarns' rough dielectric surface (sim.optics.Surface): free, the surface is on at every point of the
    # box (index > 1), from the draft's own where it has one, else from the box's lower end (check_surface)
    _parameter("surface_index", "linear", "refractive index of the yarns against the air (both systems): a rough "
               "dielectric boundary that reflects (Fresnel, more at grazing angles) and refracts the light "
               "crossing a yarn surface"),
    _parameter("surface_roughness", "log", "GGX roughness alpha of the yarn surface (how wide its reflected and "
               "refracted lobes are)"),
    # the fibres of SGGX yarns (Fibre Model = sggx, sim.sggx): free only where both systems have them
    # (check_fibres); log: r spans decades from a sharp fibre lobe (r -> 0) to the isotropic medium (1)
    _parameter("fibre_roughness", "log", "SGGX fibre roughness r (both systems): the fibres' projected area along "
               "their axis over that across it (small: well-aligned fibres, light scattered on a narrow cone about "
               "the axis; 1: isotropic)"),
    # one value for both systems, each axis turned from its own yarn's direction by the same angle
    # counter-clockwise seen from the front (sim.optics.fibre_axis): yarns of one twist direction in both
    # systems, as most cloths have; the weft does not mirror the warp. The fibres on a Z-twisted yarn's front
    # surface lean clockwise from the yarn (negative), an S yarn's counter-clockwise (positive); the back half
    # of the helix, leaning the other way, is not modelled (one axis per yarn). A plain weave mirrored in y
    # is itself, with the twist negated: only light off the mirror planes (Klems patches at all azimuths)
    # tells the sign
    _parameter("twist", "linear", "SGGX fibre twist (both systems, the same angle): the fibre axis turned from "
               "the yarn's direction about the cloth normal, counter-clockwise seen from the front (Z-twisted yarns' "
               "front fibres negative, S positive)"),
)}
#: Free unless told otherwise, the free set the benchmark reports (``bench/bench_calibrate.py`` takes it from
#: here): the bare yarns (covers, σ_t, albedo, g), the fill (cloths denser than the default 85 % fill) and the
#: flattening (flat yarns, whose openness holds at oblique incidence), and the fibre fuzz's depth and height
#: (hairy cloths, whose scattered light holds out to grazing exits; isotropic: its g, free on Mecho 6216, was
#: not determined). ``section_exponent`` (square-shouldered, coated yarns, whose openness falls from the first
#: degrees of tilt), ``fuzz_g``, ``albedo_weft`` (a weft of its own albedo: faces that show different systems)
#: and ``coating_index`` (coated screen yarns, whose gaps pass light off their walls at oblique incidence) join
#: with ``--free``; ``bench/bench_calibrate.py --cross-validate`` compares the candidate sets on the held-out
#: incidences.
DEFAULT_FREE = ("cover_warp", "cover_weft", "sigma_t", "albedo", "g", "fill", "flattening", "fuzz_depth",
                "fuzz_height")
#: The fibre parameters of SGGX yarns: written per system (``Warp Fibre Roughness``, ``Warp Twist``, ...)
#: where that system's ``Fibre Model`` is ``sggx`` (an HG draft is written as before), and free only where both
#: systems' are (:func:`check_fibres`). Optics, not gaps: the stages fit them with σ_t, albedo and g.
FIBRES = ("fibre_roughness", "twist")
#: Optics, fill, flattening and section exponent written per yarn system into ``[PRIVATE WEAVE-SIM]``
#: (calibrated value -> lower-cased key after the system's name).
#: ``albedo`` is written for both systems, then ``albedo_weft`` over the weft's where it is given
#: (:func:`calibrated_draft`).
PRIVATE_KEYS = {name: quantity(group, field).key.lower() for name, (group, field) in SCHEMA.items()
                if group == "yarn" and name != "albedo_weft" and name not in FIBRES}
#: The fuzz parameters (written as ``Fuzz Sigma_t``, ``Fuzz Height``, ``Fuzz Albedo`` and ``Fuzz G``).
FUZZ = ("fuzz_depth", "fuzz_height", "fuzz_g")
#: The yarns' dielectric surface (written as ``Surface Index`` and ``Surface Roughness``), never with a
#: coating (:func:`check_surface`).
DIELECTRIC = ("surface_index", "surface_roughness")
#: What extends the bare-yarn model, fitted after it in the surface stage: the fuzz, the coating
#: (written as ``Coating Index`` and ``Coating Gloss``) and the dielectric surface.
SURFACE = FUZZ + ("coating_index", "coating_gloss") + DIELECTRIC
#: The optimiser moves σ_t as the optical depth across a mean yarn, σ_t × (mean thickness), in this
#: box (log): thinner yarns of a denser material transmit alike, so σ_t itself would trade with the
#: covers along a long curved valley.
OPTICAL_DEPTH_BOX = (0.05, 40.0)
#: What the gaps depend on: the parameters of the geometry stage (those of them that are free), which
#: fits the openness with opaque yarns (σ_t at its upper bound); the optics then say what the yarns add.
GEOMETRY = ("cover_warp", "cover_weft", "fill", "flattening", "section_exponent")


def mean_thickness(values: dict, spacing: tuple) -> float:
    """The mean yarn thickness of warp and weft, mm, with the covers of ``values`` and the mean
    ``spacing`` (warp, weft) in mm: the length that σ_t's optical depth and the fuzz are measured in."""
    return 0.5 * (values["cover_warp"] * spacing[0] + values["cover_weft"] * spacing[1])


def _mean_spacing(draft: Draft) -> tuple:
    return float(np.mean(draft.warp_spacing_mm)), float(np.mean(draft.weft_spacing_mm))


def draft_values(draft: Draft) -> dict:
    """The draft's own values of every calibrated parameter (means over threads and systems; ``albedo`` the warp's
    and ``albedo_weft`` the weft's; an HG system's fibre roughness and twist are the schema's defaults, 1 and 0)."""
    config = draft_settings(draft)
    covers = {"cover_warp": float(np.mean(draft.warp_thickness_mm) / np.mean(draft.warp_spacing_mm)),
              "cover_weft": float(np.mean(draft.weft_thickness_mm) / np.mean(draft.weft_spacing_mm))}
    thickness = mean_thickness(covers, _mean_spacing(draft))
    return {**covers,
            "sigma_t": float(np.mean([config.warp.sigma_t_per_mm, config.weft.sigma_t_per_mm])),
            "albedo": float(config.warp.albedo), "albedo_weft": float(config.weft.albedo),
            "g": float(np.mean([config.warp.g, config.weft.g])),
            "fill": float(np.mean([config.warp.fill, config.weft.fill])),
            "flattening": float(np.mean([config.warp.flattening, config.weft.flattening])),
            "section_exponent": float(np.mean([config.warp.section_exponent, config.weft.section_exponent])),
            "fuzz_depth": config.fuzz.sigma_t_per_mm * thickness, "fuzz_height": config.fuzz.height_mm / thickness,
            "fuzz_g": config.fuzz.g, "coating_index": config.coating.index, "coating_gloss": config.coating.gloss,
            "surface_index": config.surface.index, "surface_roughness": config.surface.roughness,
            "fibre_roughness": float(np.mean([config.warp.fibre_roughness, config.weft.fibre_roughness])),
            "twist": float(np.mean([config.warp.twist_deg, config.weft.twist_deg]))}


def calibrated_draft(draft: Draft, values: dict) -> Draft:
    """The draft with the values: thickness = cover × spacing per thread, the optics, the fill, the
    flattening and the section exponent in ``[PRIVATE WEAVE-SIM]``, and the fuzz, the coating and the surface where
    it has them (the fuzz's albedo the warp's, ``albedo``; a parameter ``values`` leaves out keeps the draft's
    value), and :data:`FIBRES` for each system whose fibre model is ``sggx`` (none for an HG system, whose draft
    is written as before). The weft's albedo is ``values["albedo_weft"]`` where given (not None), else
    ``values["albedo"]`` where given (the weft shares it, as both systems did before the weft had its own), else the
    draft's weft's."""
    given, values = values, {**draft_values(draft), **values}
    weft_albedo = given.get("albedo_weft")
    if weft_albedo is None:
        weft_albedo = values["albedo"] if "albedo" in given else values["albedo_weft"]
    private = dict(draft.private)
    for system in ("warp", "weft"):
        for name, key in PRIVATE_KEYS.items():
            private[f"{system} {key}"] = (f"{values[name]:.6g}", 0)
    private[f"weft {PRIVATE_KEYS['albedo']}"] = (f"{weft_albedo:.6g}", 0)
    for system in _fibre_systems(draft_settings(draft)):
        for name in FIBRES:
            private[f"{system} {quantity(*SCHEMA[name]).key.lower()}"] = (f"{values[name]:.6g}", 0)
    thickness = mean_thickness(values, _mean_spacing(draft))
    # the fuzz, the coating and the surface where there are any; none: no keys (such a draft is written as before)
    _write_or_drop(private, values["fuzz_depth"] > 0,
                   {_key("fuzz", "sigma_t_per_mm"): values["fuzz_depth"] / thickness,
                    _key("fuzz", "height_mm"): values["fuzz_height"] * thickness,
                    _key("fuzz", "albedo"): values["albedo"], _key("fuzz", "g"): values["fuzz_g"]})
    _write_or_drop(private, values["coating_index"] > 1,
                   {_key("coating", "index"): values["coating_index"],
                    _key("coating", "gloss"): values["coating_gloss"]})
    _write_or_drop(private, values["surface_index"] > 1,
                   {_key("surface", "index"): values["surface_index"],
                    _key("surface", "roughness"): values["surface_roughness"]})
    defaults = {k: v for k, v in draft.meta.get("defaults", {}).items() if "thickness" not in k}
    return dataclasses.replace(draft, warp_thickness_mm=values["cover_warp"] * np.asarray(draft.warp_spacing_mm),
                               weft_thickness_mm=values["cover_weft"] * np.asarray(draft.weft_spacing_mm),
                               private=private, meta={**draft.meta, "defaults": defaults})


def _fibre_systems(config) -> list:
    """The yarn systems (``"warp"``, ``"weft"``) of the settings ``config`` whose fibre model is ``sggx``."""
    return [system for system in ("warp", "weft") if getattr(config, system).fibre_model == "sggx"]


def reported_parameters(draft: Draft) -> list:
    """The names of :data:`PARAMETERS` a calibration report lists for ``draft``: all but the fibre parameters
    (:data:`FIBRES`) where no yarn system of it is SGGX (HG yarns have no fibres)."""
    fibres = bool(_fibre_systems(draft_settings(draft)))
    return [name for name in PARAMETERS if fibres or name not in FIBRES]


#: What the report says where ``g`` was asked free on a draft whose yarns are all SGGX (:func:`unused_free`).
G_UNUSED_NOTE = ("g left out of the free parameters: every yarn is SGGX fibres, whose phase function is the "
                 "flakes' (g unused: docs/formats.md)")


def unused_free(free, draft: Draft) -> tuple[tuple, list]:
    """``free`` less the parameters that change nothing on ``draft``, and the report's notes that say so:
    ``g`` where both yarn systems are SGGX fibres (their phase function is the flakes', g unused; where only
    one is, g stays: the other system's HG). Refuses (:class:`InputError`) a free set left empty."""
    free = tuple(free)
    if "g" not in free or len(_fibre_systems(draft_settings(draft))) < 2:
        return free, []
    if free == ("g",):
        raise InputError("g is the only free parameter but every yarn is sggx, where g is unused",
                         file=draft.source or None, section="--free")
    return tuple(n for n in free if n != "g"), [G_UNUSED_NOTE]


def check_fibres(free, draft: Draft) -> None:
    """Refuse (:class:`weave.errors.InputError`, one line naming the draft's file) freeing a fibre parameter
    (:data:`FIBRES`) on a draft one of whose yarn systems is not ``sggx``: HG yarns have no fibres, and the
    calibration does not change the draft's model unasked."""
    wanted = [name for name in FIBRES if name in free]
    hg = [s for s in ("warp", "weft") if s not in _fibre_systems(draft_settings(draft))]
    if wanted and hg:
        keys = " and ".join(f"{quantity('yarn', 'fibre_model').wif_key(s)} = sggx" for s in hg)
        whose = "" if len(hg) == 2 else f"{hg[0]} "
        raise InputError(f"{wanted[0]} is free but the draft's {whose}yarns are hg; set {keys}",
                         file=draft.source or None, section="--free")


def check_surface(free, draft: Draft) -> None:
    """Refuse (:class:`weave.errors.InputError`, one line naming the draft's file) what cannot be calibrated of
    the yarns' dielectric surface (:data:`DIELECTRIC`): ``surface_roughness`` free on a draft without a surface
    with ``surface_index`` held (the roughness of no surface changes nothing), or the surface beside a coating
    (a yarn has one or the other: a coating on the draft, or ``coating_index`` free)."""
    config = draft_settings(draft)
    where = dict(file=draft.source or None, section="--free")
    surface = "surface_index" in free or config.surface.index > 1
    if "surface_roughness" in free and not surface:
        raise InputError("surface_roughness is free but the draft has no surface (Surface Index 1); free "
                         "surface_index too, or give the draft a Surface Index above 1", **where)
    coating = "coating_index" in free or config.coating.index > 1
    if surface and coating:  # a draft with both is refused as it is read: one of them is free
        raise InputError("a surface and a coating would be calibrated together (a yarn has a thin coating or a "
                         "refracting surface, not both); free the one or the other, and give the draft only its "
                         "keys", **where)


def _key(group: str, field: str) -> str:
    """The lower-cased ``[PRIVATE WEAVE-SIM]`` key of a fuzz, coating or surface quantity (``"fuzz sigma_t"``)."""
    return quantity(group, field).wif_key().lower()


def _write_or_drop(private: dict, present: bool, keys: dict) -> None:
    """Set the ``[PRIVATE WEAVE-SIM]`` ``keys`` (lower-cased key -> value) in ``private`` where the part
    they describe is ``present``, else remove them all."""
    for key, value in keys.items():
        if present:
            private[key] = (f"{value:.6g}", 0)
        else:
            private.pop(key, None)


class Coordinates:
    """The optimiser's unit box [0, 1]^k <-> parameter values (σ_t through the optical depth; ``albedo_weft`` None
    unless free: the weft shares ``albedo``, :func:`calibrated_draft`). A fibre parameter free on a draft with HG
    yarns is refused here (:func:`check_fibres`), and so is a surface that cannot be calibrated (:func:`check_surface`)."""

    def __init__(self, params: list, base: dict, draft: Draft):
        check_fibres([p.name for p in params], draft)
        check_surface([p.name for p in params], draft)
        if "albedo_weft" not in {p.name for p in params}:
            base = {**base, "albedo_weft": None}
        self.params, self.base = params, base
        self.spacing = _mean_spacing(draft)
        self.depth = Parameter("optical_depth", *OPTICAL_DEPTH_BOX, "log", description="σ_t × mean yarn thickness")

    def thickness(self, values: dict) -> float:
        return mean_thickness(values, self.spacing)

    def values(self, x) -> dict:
        out = dict(self.base)
        for p, u in zip(self.params, x):
            if p.name != "sigma_t":
                out[p.name] = p.from_unit(u)
        for p, u in zip(self.params, x):
            if p.name == "sigma_t":
                sigma = self.depth.from_unit(u) / self.thickness(out)
                out["sigma_t"] = min(max(sigma, p.lower), p.upper)
        return out

    def unit(self, values: dict) -> np.ndarray:
        return np.array([self.depth.to_unit(values["sigma_t"] * self.thickness(values)) if p.name == "sigma_t"
                         else p.to_unit(values[p.name]) for p in self.params])
