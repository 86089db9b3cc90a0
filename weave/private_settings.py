"""The ``[PRIVATE WEAVE-SIM]`` WIF section: what a sample needs that WIF cannot say.

Other weaving programs ignore PRIVATE sections, so a draft stays a valid WIF file.
Keys are case-insensitive, ``;`` starts a comment, every key is optional:

============================  =====================================================  =======
key                           meaning                                                default
============================  =====================================================  =======
``Warp Sigma_t``              yarn extinction coefficient σ_t, 1/mm (> 0)            4.0
``Warp Albedo``               single-scattering albedo, [0, 1]                       0.9
``Warp G``                    Henyey–Greenstein asymmetry g, (-1, 1)                 0.7
``Warp Thickness CV``         coefficient of variation of the yarn radius along      0
                              each yarn, [0, 1) (0 = uniform)
``Warp Correlation Length``   correlation length of that variation, mm (> 0)         1.0
``Warp Fill``                 fraction of the room between neighbouring yarn         0.85
                              centres a flattened yarn may fill, (0, 1): what
                              leaves the openness of a dense cloth
``Warp Flattening``           width-to-height ratio of a yarn's free span, [1, 20]:  1
                              1 = round (spun yarn); a flat filament or tape yarn
                              is several times wider than high
``Warp Section Exponent``     power-ellipse exponent n of the yarn's section,        2
                              [2, 20]: 2 = ellipse; larger squares its shoulders
                              (coated, heat-set screen yarns)
``Weft ...``                  the same eight for the weft
``Fuzz Sigma_t``              extinction coefficient of the cloth's fibre fuzz       0
                              (hairiness: loose fibres between the yarns and over
                              both faces), 1/mm (>= 0; 0 = no fuzz)
``Fuzz Height``               how far the fuzz layer reaches beyond the yarns on     0
                              each face, mm (>= 0)
``Fuzz Albedo``               the fuzz's single-scattering albedo, [0, 1]            0.9
``Fuzz G``                    the fuzz's Henyey–Greenstein asymmetry, (-1, 1)        0
``Coating Index``             refractive index of a thin clear film over the         1
                              yarns (a PVC-coated screen's), [1, 3]: it reflects
                              light off the yarn surfaces (1 = no coating)
``Coating Gloss``             asymmetry of its gloss lobe about the mirror           0.9
                              direction, [0, 0.999] (towards 1 a mirror)
``Seed``                      seed of the unevenness model, integer in [0, 2³²)      0
============================  =====================================================  =======

Example::

    [PRIVATE WEAVE-SIM]
    Weft Thickness CV=0.15      ; material B: uneven weft
    Weft Correlation Length=2.0
    Seed=7

:func:`settings` turns ``Draft.private`` into typed, validated :class:`WeaveSimSettings`;
command-line overrides go through :func:`override` (or :func:`dataclasses.replace` + :func:`validated`).
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from dataclasses import dataclass

from weave.draft import Draft
from weave.errors import InputError
from weave.section import FILL, FLATTENING, MAX_SECTION_EXPONENT, SECTION_EXPONENT
from weave.wif_format import NUMBER, PRIVATE_SECTION



@dataclass(frozen=True)
class YarnSettings:
    """Optical and unevenness settings of one yarn system.

    Attributes
    ----------
    sigma_t_per_mm : float
        Extinction coefficient σ_t of the yarn material, 1/mm, > 0.
    albedo : float
        Single-scattering albedo, in [0, 1].
    g : float
        Henyey–Greenstein asymmetry parameter, in (-1, 1).
    thickness_cv : float
        Coefficient of variation of the yarn radius along each yarn, in [0, 1); 0 = uniform.
    correlation_length_mm : float
        Correlation length of the radius variation along the yarn, mm, > 0.
    fill : float
        Fraction of the room between neighbouring yarn centres that a flattened yarn may
        fill, in (0, 1) (:data:`weave.section.FILL` by default): the gaps of a cloth whose
        yarns are as thick as their spacing or thicker.
    flattening : float
        Width-to-height ratio of a flattened yarn's free span, in [1, 20] (:data:`weave.section.FLATTENING`).
    section_exponent : float
        Power-ellipse exponent of the yarn's section, in [2, 20] (:data:`weave.section.SECTION_EXPONENT`:
        2 = ellipse; larger = squarer).
    """

    sigma_t_per_mm: float = 4.0
    albedo: float = 0.9
    g: float = 0.7
    thickness_cv: float = 0.0
    correlation_length_mm: float = 1.0
    fill: float = FILL
    flattening: float = FLATTENING
    section_exponent: float = SECTION_EXPONENT


@dataclass(frozen=True)
class FuzzSettings:
    """The cloth's fibre fuzz (hairiness): a dilute medium of loose fibres that fills the space
    between the yarns and reaches ``height_mm`` beyond the yarns' envelope on each face
    (:class:`sim.optics.Fuzz`).

    Attributes
    ----------
    sigma_t_per_mm : float
        Extinction coefficient, 1/mm, >= 0 (0, the default: no fuzz, the gaps are empty).
    height_mm : float
        Height of the layer over each face beyond the yarns, mm, >= 0.
    albedo : float
        Single-scattering albedo, in [0, 1].
    g : float
        Henyey–Greenstein asymmetry, in (-1, 1).
    """

    sigma_t_per_mm: float = 0.0
    height_mm: float = 0.0
    albedo: float = 0.9
    g: float = 0.0


@dataclass(frozen=True)
class CoatingSettings:
    """A thin clear film over every yarn (the coating of a PVC-coated screen yarn), which reflects
    part of the light reaching a yarn surface (:class:`sim.optics.Coating`).

    Attributes
    ----------
    index : float
        The film's refractive index, in [1, 3] (1, the default: no coating, index-matched yarns).
    gloss : float
        Asymmetry of the reflection's lobe about the mirror direction, in [0, 0.999].
    """

    index: float = 1.0
    gloss: float = 0.9


@dataclass(frozen=True)
class WeaveSimSettings:
    """Everything ``[PRIVATE WEAVE-SIM]`` holds: per-system :class:`YarnSettings`, the fuzz, the coating
    and the seed."""

    warp: YarnSettings = YarnSettings()
    weft: YarnSettings = YarnSettings()
    seed: int = 0
    fuzz: FuzzSettings = FuzzSettings()
    coating: CoatingSettings = CoatingSettings()


#: YarnSettings field -> (key suffix as written, test, allowed range in words).
_YARN_FIELDS = {
    "sigma_t_per_mm": ("Sigma_t", lambda v: 0 < v < math.inf, "> 0 (1/mm)"),
    "albedo": ("Albedo", lambda v: 0 <= v <= 1, "in [0, 1]"),
    "g": ("G", lambda v: -1 < v < 1, "in (-1, 1)"),
    "thickness_cv": ("Thickness CV", lambda v: 0 <= v < 1, "in [0, 1)"),
    "correlation_length_mm": ("Correlation Length", lambda v: 0 < v < math.inf, "> 0 (mm)"),
    "fill": ("Fill", lambda v: 0 < v < 1, "in (0, 1)"),
    "flattening": ("Flattening", lambda v: 1 <= v <= 20, "in [1, 20] (width / height)"),
    "section_exponent": ("Section Exponent", lambda v: 2 <= v <= MAX_SECTION_EXPONENT,
                         f"in [2, {MAX_SECTION_EXPONENT:g}] (2 = ellipse)"),
}
#: FuzzSettings field -> (key suffix as written, test, allowed range in words).
_FUZZ_FIELDS = {
    "sigma_t_per_mm": ("Sigma_t", lambda v: 0 <= v < math.inf, ">= 0 (1/mm; 0 = no fuzz)"),
    "height_mm": ("Height", lambda v: 0 <= v < math.inf, ">= 0 (mm)"),
    "albedo": ("Albedo", lambda v: 0 <= v <= 1, "in [0, 1]"),
    "g": ("G", lambda v: -1 < v < 1, "in (-1, 1)"),
}
#: CoatingSettings field -> (key suffix as written, test, allowed range in words).
_COATING_FIELDS = {"index": ("Index", lambda v: 1 <= v <= 3, "in [1, 3] (1 = no coating)"),
                   "gloss": ("Gloss", lambda v: 0 <= v <= 0.999, "in [0, 0.999] (towards 1 a mirror)")}
#: The sections' groups of keys: group -> its fields (the seed stands alone).
_GROUPS = {"warp": _YARN_FIELDS, "weft": _YARN_FIELDS, "fuzz": _FUZZ_FIELDS, "coating": _COATING_FIELDS}
_SEED_MAX = 2 ** 32

#: lower-cased key -> (group or None, field) for every key the section knows.
_KEYS = {f"{group} {suffix.lower()}": (group, name)
         for group, fields in _GROUPS.items() for name, (suffix, _, _) in fields.items()}
_KEYS["seed"] = (None, "seed")


def display_key(key: str) -> str:
    """How the writer spells a known lower-cased key (``"warp g" -> "Warp G"``); others as given."""
    if key == "seed":
        return "Seed"
    if key in _KEYS:
        group, name = _KEYS[key]
        return f"{group.capitalize()} {_GROUPS[group][name][0]}"
    return key


def settings(draft: Draft) -> WeaveSimSettings:
    """Typed, validated settings from ``draft.private`` (defaults for absent keys).

    Raises
    ------
    InputError
        Naming the file, the section ``PRIVATE WEAVE-SIM``, the line and the allowed range.
        Unknown keys only warn (a newer weave-sim may know them).
    """
    values: dict = {group: {} for group in _GROUPS}
    seed = 0
    for key, (text, line) in draft.private.items():
        if key not in _KEYS:
            warnings.warn(str(InputError(f"unknown key {key!r} ignored (known: {', '.join(map(display_key, _KEYS))})",
                                         file=draft.source, section=PRIVATE_SECTION, line=line)), stacklevel=2)
            continue
        group, name = _KEYS[key]
        where = {"file": draft.source, "section": PRIVATE_SECTION, "line": line}
        if group is None:
            seed = _seed(text, display_key(key), where)
        else:
            values[group][name] = _number(text, display_key(key), where)
    result = WeaveSimSettings(warp=YarnSettings(**values["warp"]), weft=YarnSettings(**values["weft"]), seed=seed,
                              fuzz=FuzzSettings(**values["fuzz"]), coating=CoatingSettings(**values["coating"]))
    return validated(result, file=draft.source, lines={k: v[1] for k, v in draft.private.items()})


def validated(value: WeaveSimSettings, file: str | None = None, lines: dict | None = None) -> WeaveSimSettings:
    """``value`` if every field is in range, else :class:`InputError` (use after CLI overrides).

    ``lines`` maps lower-cased keys to the line they came from, for the message.
    """
    lines = lines or {}
    for group, fields in _GROUPS.items():
        part = getattr(value, group)
        for name, (suffix, ok, allowed) in fields.items():
            number = getattr(part, name)
            if not ok(number):
                key = f"{group} {suffix.lower()}"
                raise InputError(f"{display_key(key)}={number!r} must be {allowed}", file=file,
                                 section=PRIVATE_SECTION if key in lines else None, line=lines.get(key))
    if not (isinstance(value.seed, int) and 0 <= value.seed < _SEED_MAX):
        raise InputError(f"Seed={value.seed!r} must be an integer in [0, {_SEED_MAX})", file=file,
                         section=PRIVATE_SECTION if "seed" in lines else None, line=lines.get("seed"))
    return value


def override(value: WeaveSimSettings, system: str, **fields) -> WeaveSimSettings:
    """``value`` with some fields of one system (``"warp"``, ``"weft"``), of the ``"fuzz"`` or of the
    ``"coating"`` replaced (None = keep), validated.

    Examples
    --------
    >>> override(WeaveSimSettings(), "weft", thickness_cv=0.2).weft.thickness_cv
    0.2
    """
    changes = {k: v for k, v in fields.items() if v is not None}
    yarn = dataclasses.replace(getattr(value, system), **changes)
    return validated(dataclasses.replace(value, **{system: yarn}))


def _number(text: str, key: str, where: dict) -> float:
    if not NUMBER.fullmatch(text):
        raise InputError(f"{key}={text!r} is not a number", **where)
    return float(text)


def _seed(text: str, key: str, where: dict) -> int:
    if not re.fullmatch(r"\d+", text) or int(text) >= _SEED_MAX:
        raise InputError(f"{key}={text!r} must be an integer in [0, {_SEED_MAX})", **where)
    return int(text)
