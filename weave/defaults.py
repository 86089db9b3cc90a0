"""What a draft leaves unsaid, what weave-sim assumes instead, and where that drives the answer.

A weaving program writes what a weaver needs: threading, lifts, colours and usually the
sett (spacing). Of the 16 well-formed real files in the project's public test data, 10 give
no yarn thickness, 5 write it equal to the spacing (the drafting program's own default, so
the same picture), one gives a thickness thinner than some of its spacings; none gives
optics (a ``[PRIVATE WEAVE-SIM]`` section). weave-sim then assumes:

==================  ==========================================  ==========================================
what                default                                     why, and what it implies
==================  ==========================================  ==========================================
spacing             12 threads per inch (2.117 mm), with a      a middle handweaving sett; sets every
                    warning from the reader                     length of the tile (and with σ_t the
                                                                optical depth)
thickness           the thread's spacing                        a drafting program's picture: each thread
                                                                fills its cell. Cover 1.0 per system
                                                                (``info``: total 1.000, open 0 %): the
                                                                yarns touch. The geometry still keeps each
                                                                yarn within ``FILL`` = 85 % of its cell
                                                                (:mod:`weave.section`, growing it in
                                                                height to keep its area), so the tile is
                                                                open by a few per cent at normal
                                                                incidence (3.4 % for a 4-shaft FiberWorks
                                                                draft at 12/inch): the ballistic
                                                                transmittance and the straight-through
                                                                peak then come from that margin, not from
                                                                the file
σ_t                 4 /mm                                       about 8.5 optical depths across a yarn of
                                                                the default 2.117 mm (σ_t × thickness):
                                                                optically thick yarns that still pass
                                                                light; 4.2 at 24 threads per inch
albedo, g           0.9, 0.7                                    a light, forward-scattering fibre
thickness CV, seed  0 (uniform yarns), 0                        even yarns, reproducible unevenness
==================  ==========================================  ==========================================

Every value of a sweep depends on the optics and on the thickness: where they are
defaults the result describes *a* cloth with this weave, not the one in the file. A
thickness written equal to the spacing is treated like the default (it is the drafting
programs' default): the warning says the yarns touch either way.
:func:`describe_defaults` lists what was assumed and what it implies (``weave-sim info``
and ``weave-sim run`` print it); :func:`default_warnings` gives the one-line warnings
for the places where a default drives the answer (:func:`warn_defaults` issues them;
the simulation pipeline does, before it traces).

Give the real values in the file (``[WARP] Thickness=``, ``[WARP THICKNESS]``,
``[PRIVATE WEAVE-SIM] Warp Sigma_t=`` ...) or on the command line (``--sigma-t``,
``--albedo``, ``--g``).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from weave.analysis import cover_factor, describe, minimal_repeat
from weave.draft import Draft
from weave.errors import InputError
from weave.private_settings import WeaveSimSettings, YarnSettings, settings
from weave.regions import weave_regions
from weave.section import FILL
from weave.wif_format import DEFAULT_SPACING_MM
from weave.yarn_schema import quantity

SYSTEMS = ("warp", "weft")
#: The optics fields of :class:`weave.private_settings.YarnSettings` and their ``[PRIVATE WEAVE-SIM]`` keys
#: (after the system's name; :data:`weave.yarn_schema.QUANTITIES`).
OPTICS_KEYS = {field: quantity("yarn", field).key for field in ("sigma_t_per_mm", "albedo", "g")}
#: How the messages name the optics fields.
LABELS = {"sigma_t_per_mm": "σ_t", "albedo": "albedo", "g": "g"}
#: A system's cover (:func:`weave.analysis.cover_factor`) at or above which its yarns touch.
TOUCHING_COVER = 0.999


class DefaultWarning(UserWarning):
    """A default value, not the file, drives part of the result."""


def optics_defaulted(draft: Draft, overridden=None) -> dict:
    """Per system, the optics fields neither the draft's ``[PRIVATE WEAVE-SIM]`` nor ``overridden`` set.

    Parameters
    ----------
    draft : Draft
    overridden : mapping of system -> iterable of field names, optional
        Fields given elsewhere (command-line options, the API's ``optics`` overrides).

    Returns
    -------
    dict ``{"warp": [field, ...], "weft": [...]}`` in :data:`OPTICS_KEYS` order.
    """
    overridden = overridden or {}
    out = {}
    for system in SYSTEMS:
        given = set(overridden.get(system, ()))
        out[system] = [f for f, key in OPTICS_KEYS.items()
                       if f"{system} {key.lower()}" not in draft.private and f not in given]
    return out


def describe_defaults(draft: Draft, config: WeaveSimSettings | None = None, overridden=None) -> dict:
    """What was assumed for ``draft`` and what it implies (the ``defaults`` of ``weave-sim info --json``).

    Parameters
    ----------
    draft : Draft
    config : WeaveSimSettings, optional
        The settings used (default: :func:`weave.private_settings.settings` of the draft).
    overridden : mapping, optional
        As in :func:`optics_defaulted`.

    Returns
    -------
    dict
        ``lengths``: ``{"warp spacing": {"threads", "of", "value"}, "warp thickness": ...}`` for
        what the file did not give (``value``: ``"12 per inch (2.117 mm)"`` or ``"= spacing"``);
        ``optics``: ``{"warp": {field: value}, ...}`` for the defaulted optics fields;
        ``cover``: the draft's cover factor (total, :func:`weave.analysis.cover_factor`);
        ``optical_depth``: ``{"warp": σ_t × mean thickness, "weft": ...}`` with the settings used;
        ``warnings``: :func:`default_warnings`.
    """
    config = config or settings(draft)
    counts = dict(draft.meta.get("defaults", {}))
    lengths = {}
    for key, n in counts.items():
        system, what = key.split()
        total = draft.ends if system == "warp" else draft.picks
        value = f"12 per inch ({DEFAULT_SPACING_MM:.4g} mm)" if what == "spacing" else "= spacing"
        lengths[key] = {"threads": int(n), "of": int(total), "value": value}
    optics = {system: {f: getattr(getattr(config, system), f) for f in fields}
              for system, fields in optics_defaulted(draft, overridden).items() if fields}
    return {
        "lengths": lengths,
        "optics": optics,
        "cover": float(cover_factor(draft)["total"]),
        "optical_depth": _optical_depth(draft, config),
        "warnings": default_warnings(draft, config, overridden),
    }


def _optical_depth(draft: Draft, config: WeaveSimSettings) -> dict:
    ends, picks = minimal_repeat(draft)
    thickness = {"warp": float(np.mean(draft.warp_thickness_mm[:ends])),
                 "weft": float(np.mean(draft.weft_thickness_mm[:picks]))}
    return {s: getattr(config, s).sigma_t_per_mm * thickness[s] for s in SYSTEMS}


def default_warnings(draft: Draft, config: WeaveSimSettings | None = None, overridden=None) -> list:
    """One-line messages for the defaults that drive a simulation's answer (module docstring).

    * a system whose thickness is at least its spacing (cover 1.0: defaulted or written so by
      the drafting program): the yarns touch, and the open area and ballistic
      transmittance come from the geometry's 85 % margin;
    * optics not given (σ_t, albedo, g): the numbers describe the default material.

    Spacing alone is not listed: the reader warns about it, and by the scale invariance
    (docs/formats.md) it changes nothing once thickness and σ_t × thickness are given.
    """
    config = config or settings(draft)
    counts = draft.meta.get("defaults", {})
    where = f"{draft.source}: " if draft.source else ""
    out = []
    cover = cover_factor(draft)
    touching = [s for s in SYSTEMS if cover[s] >= TOUCHING_COVER]
    if touching:
        names = " and ".join(touching)
        missing = [s for s in touching if counts.get(f"{s} thickness", 0)]
        why = (f"no {' and '.join(missing)} thickness in the file, so the yarns are taken as thick as their spacing"
               if missing else f"the file gives the {names} yarns a thickness equal to their spacing (a drafting "
               "program's default)")
        out.append(f"{where}{why}: cover {cover['total']:.3f}, yarns touching; the open area and the ballistic "
                   f"(straight-through) transmittance then come from the geometry's margin (each yarn kept within "
                   f"{FILL:.0%} of its cell), not from the cloth; give [WARP]/[WEFT] Thickness= (the yarn "
                   "diameter, mm in Units) for real numbers")
    defaulted = optics_defaulted(draft, overridden)
    if any(defaulted.values()):
        depth = _optical_depth(draft, config)
        values = {system: ", ".join(f"{LABELS[f]} {getattr(getattr(config, system), f):g}"
                                    f"{'/mm' if f == 'sigma_t_per_mm' else ''}" for f in defaulted[system])
                  for system in SYSTEMS if defaulted[system]}
        if len(values) == 2 and values["warp"] == values["weft"]:
            used = f"{values['warp']} for both systems"
        else:
            used = "; ".join(f"{system} {v}" for system, v in values.items())
        across = (f"{depth['warp']:.3g} across a yarn" if f"{depth['warp']:.3g}" == f"{depth['weft']:.3g}"
                  else f"{depth['warp']:.3g} across a warp yarn, {depth['weft']:.3g} across a weft yarn")
        partly = "" if all(len(v) == len(OPTICS_KEYS) for v in defaulted.values()) else "some "
        out.append(f"{where}{partly}optics not in the file, defaults used ({used}; optical depth σ_t × thickness "
                   f"{across}): every value of the sweep depends on them; set [PRIVATE WEAVE-SIM] Warp/Weft "
                   "Sigma_t, Albedo, G or pass --sigma-t/--albedo/--g")
    return out


def warn_defaults(draft: Draft, config: WeaveSimSettings | None = None, overridden=None) -> list:
    """Issue :func:`default_warnings` as :class:`DefaultWarning` warnings; return them."""
    messages = default_warnings(draft, config, overridden)
    for message in messages:
        warnings.warn(message, DefaultWarning, stacklevel=2)
    return messages


#: The defaults themselves, for documentation and tests: ``YarnSettings()`` and the reader's spacing.
DEFAULTS = {"spacing_mm": DEFAULT_SPACING_MM, "thickness": "= spacing",
            **{f: v for f, v in dataclasses.asdict(YarnSettings()).items()}}


def info_document(draft: Draft) -> dict:
    """The ``info --json`` document: :func:`weave.analysis.describe` plus ``optics`` (the yarn optics
    used: ``{"warp": {"sigma_t_per_mm", "albedo", "g"}, ...}``), ``fuzz`` (the fibre fuzz's settings,
    only where it has any: :class:`weave.private_settings.FuzzSettings`), ``coating`` (``{"index", "gloss"}``,
    only where the yarns are coated: :class:`weave.private_settings.CoatingSettings`), ``surface`` (``{"index",
    "roughness"}``, only where the yarns have a refracting surface: :class:`weave.private_settings.SurfaceSettings`),
    ``regions`` (the weave
    regions, :func:`weave.regions.weave_regions`: ``name``, ``weave``, ``repeat`` [ends, picks], ``fraction`` of the
    cloth and ``blocks`` [[end start, end stop, pick start, pick stop], ...], 0-based, stop exclusive) and
    ``defaults`` (:func:`weave.defaults.describe_defaults`; with ``settings_error`` when the draft's
    ``[PRIVATE WEAVE-SIM]`` section is bad: ``simulate`` would refuse it)."""
    doc = describe(draft)
    doc["regions"] = [{"name": r.name, "weave": r.weave, "repeat": list(r.size), "fraction": r.fraction,
                       "blocks": [[e0, e1, p0, p1] for (e0, e1), (p0, p1) in r.cells]}
                      for r in weave_regions(draft.interlacement())]
    try:
        config, problem = settings(draft), None
    except InputError as exc:  # info still describes the draft; the section's fault is reported
        config, problem = WeaveSimSettings(), str(exc)
    doc["optics"] = {s: {f: getattr(getattr(config, s), f) for f in ("sigma_t_per_mm", "albedo", "g")}
                     for s in ("warp", "weft")}
    if config.fuzz.sigma_t_per_mm > 0:  # only then: fuzz-free documents stay as they were
        doc["fuzz"] = dataclasses.asdict(config.fuzz)
    if config.coating.index > 1:
        doc["coating"] = dataclasses.asdict(config.coating)
    if config.surface.index > 1:
        doc["surface"] = dataclasses.asdict(config.surface)
    doc["defaults"] = describe_defaults(draft, config)
    if problem:
        doc["defaults"]["settings_error"] = problem
    return doc
