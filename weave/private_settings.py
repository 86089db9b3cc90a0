"""The ``[PRIVATE WEAVE-SIM]`` WIF section: what a sample needs that WIF cannot say.

Other weaving programs ignore PRIVATE sections, so a draft stays a valid WIF file.
Keys are case-insensitive, ``;`` starts a comment, every key is optional. The keys of the yarns
(``Warp ...`` and ``Weft ...``: Sigma_t, Albedo, G, Thickness CV, Correlation Length, Fill, Flattening,
Section Exponent), of the fibre fuzz (``Fuzz Sigma_t``, ``Fuzz Height``, ``Fuzz Albedo``, ``Fuzz G``) and
of the coating (``Coating Index``, ``Coating Gloss``) and of the yarns' dielectric surface (``Surface Index``,
``Surface Roughness``; not with a coating), with their meaning, unit, range and default, are
the table :data:`weave.yarn_schema.QUANTITIES` (and docs/formats.md); ``Seed``, the seed of the
unevenness model, is an integer in [0, 2³²) (default 0).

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
import re
import warnings
from dataclasses import dataclass

from weave.draft import Draft
from weave.errors import InputError
from weave.wif_format import NUMBER, PRIVATE_SECTION
from weave.yarn_schema import check_fields, quantities

_YARN, _FUZZ, _COATING, _SURFACE = (quantities(group) for group in ("yarn", "fuzz", "coating", "surface"))


@dataclass(frozen=True)
class YarnSettings:
    """Optical, unevenness and section settings of one yarn system: the ``yarn`` quantities of
    :data:`weave.yarn_schema.QUANTITIES` (meaning, unit, range and default there).

    Attributes
    ----------
    sigma_t_per_mm, albedo, g : float
        The yarn material's medium (1/mm; :class:`sim.optics.YarnOptics`).
    thickness_cv, correlation_length_mm : float
        The radius variation along each yarn (0 = uniform) and its correlation length (mm).
    fill, flattening, section_exponent : float
        The section (:mod:`weave.section`): how much of the room between yarn centres a flattened
        yarn may fill, its width-to-height ratio, its power-ellipse exponent.
    fibre_model : str
        ``"hg"`` or ``"sggx"`` (fibres; :class:`sim.optics.YarnOptics`).
    fibre_roughness, twist_deg : float
        With ``"sggx"``: the fibres' roughness r and the twist of their axis (degrees).
    fibre_crimp : str
        With ``"sggx"`` only: ``"on"``, the fibre axis follows the centreline's crimp; ``"off"`` (default), not.
    fibre_helix : str
        With ``"sggx"`` only: ``"on"``, the fibres wind on helices about the centreline; ``"off"`` (default), not.
    fibre_diffuse : float
        With ``"sggx"`` only: the fraction of the microflakes that are diffuse (0, the default: all specular).
    """

    sigma_t_per_mm: float = _YARN["sigma_t_per_mm"].default
    albedo: float = _YARN["albedo"].default
    g: float = _YARN["g"].default
    thickness_cv: float = _YARN["thickness_cv"].default
    correlation_length_mm: float = _YARN["correlation_length_mm"].default
    fill: float = _YARN["fill"].default
    flattening: float = _YARN["flattening"].default
    section_exponent: float = _YARN["section_exponent"].default
    fibre_model: str = _YARN["fibre_model"].default
    fibre_roughness: float = _YARN["fibre_roughness"].default
    twist_deg: float = _YARN["twist_deg"].default
    fibre_crimp: str = _YARN["fibre_crimp"].default
    fibre_helix: str = _YARN["fibre_helix"].default
    fibre_diffuse: float = _YARN["fibre_diffuse"].default


@dataclass(frozen=True)
class FuzzSettings:
    """The cloth's fibre fuzz (hairiness): a dilute medium of loose fibres that fills the space
    between the yarns and reaches ``height_mm`` beyond the yarns' envelope on each face
    (:class:`sim.optics.Fuzz`); the ``fuzz`` quantities of :data:`weave.yarn_schema.QUANTITIES`.

    Attributes
    ----------
    sigma_t_per_mm, height_mm, albedo, g : float
        Extinction coefficient (1/mm; 0, the default: no fuzz), the layer's height (mm), albedo, g.
    """

    sigma_t_per_mm: float = _FUZZ["sigma_t_per_mm"].default
    height_mm: float = _FUZZ["height_mm"].default
    albedo: float = _FUZZ["albedo"].default
    g: float = _FUZZ["g"].default


@dataclass(frozen=True)
class CoatingSettings:
    """A thin clear film over every yarn (the coating of a PVC-coated screen yarn), which reflects
    part of the light reaching a yarn surface (:class:`sim.optics.Coating`); the ``coating``
    quantities of :data:`weave.yarn_schema.QUANTITIES`.

    Attributes
    ----------
    index, gloss : float
        The film's refractive index (1, the default: no coating) and its reflection lobe's asymmetry.
    """

    index: float = _COATING["index"].default
    gloss: float = _COATING["gloss"].default


@dataclass(frozen=True)
class SurfaceSettings:
    """The yarns' rough dielectric surface between the air and the yarn, which reflects and refracts the
    light crossing it (:class:`sim.optics.Surface`); the ``surface`` quantities of
    :data:`weave.yarn_schema.QUANTITIES`. Not with a coating (:func:`validated` refuses both).

    Attributes
    ----------
    index, roughness : float
        The yarns' refractive index (1, the default: no surface) and the GGX roughness α.
    """

    index: float = _SURFACE["index"].default
    roughness: float = _SURFACE["roughness"].default


@dataclass(frozen=True)
class WeaveSimSettings:
    """Everything ``[PRIVATE WEAVE-SIM]`` holds: per-system :class:`YarnSettings`, the fuzz, the coating,
    the surface and the seed."""

    warp: YarnSettings = YarnSettings()
    weft: YarnSettings = YarnSettings()
    seed: int = 0
    fuzz: FuzzSettings = FuzzSettings()
    coating: CoatingSettings = CoatingSettings()
    surface: SurfaceSettings = SurfaceSettings()


#: The settings' groups of fields: attribute of WeaveSimSettings -> (schema group, system or None).
_GROUPS = {"warp": ("yarn", "warp"), "weft": ("yarn", "weft"), "fuzz": ("fuzz", None), "coating": ("coating", None),
           "surface": ("surface", None)}
_SEED_MAX = 2 ** 32

#: lower-cased key -> (attribute of WeaveSimSettings or None, field) for every key the section knows.
_KEYS = {quantity.wif_key(system).lower(): (part, quantity.field)
         for part, (group, system) in _GROUPS.items() for quantity in quantities(group).values()}
_KEYS["seed"] = (None, "seed")
#: lower-cased key -> the key as written.
_DISPLAY = {quantity.wif_key(system).lower(): quantity.wif_key(system)
            for group, system in _GROUPS.values() for quantity in quantities(group).values()}
_DISPLAY["seed"] = "Seed"


#: attribute of WeaveSimSettings -> {field: Quantity} of its schema group.
_GROUPS_QUANTITIES = {part: quantities(group) for part, (group, _) in _GROUPS.items()}


def display_key(key: str) -> str:
    """How the writer spells a known lower-cased key (``"warp g" -> "Warp G"``); others as given."""
    return _DISPLAY.get(key, key)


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
        elif _GROUPS_QUANTITIES[group][name].choices:
            values[group][name] = text.strip().lower()  # a word: check_fields names the ones allowed
        else:
            values[group][name] = _number(text, display_key(key), where)
    result = WeaveSimSettings(warp=YarnSettings(**values["warp"]), weft=YarnSettings(**values["weft"]), seed=seed,
                              fuzz=FuzzSettings(**values["fuzz"]), coating=CoatingSettings(**values["coating"]),
                              surface=SurfaceSettings(**values["surface"]))
    return validated(result, file=draft.source, lines={k: v[1] for k, v in draft.private.items()})


def validated(value: WeaveSimSettings, file: str | None = None, lines: dict | None = None) -> WeaveSimSettings:
    """``value`` if every field is in range, else :class:`InputError` (use after CLI overrides).

    ``lines`` maps lower-cased keys to the line they came from, for the message.
    """
    lines = lines or {}
    for part, (group, system) in _GROUPS.items():
        check_fields(getattr(value, part), group, system=system, file=file, section=PRIVATE_SECTION, lines=lines)
    if value.coating.index > 1 and value.surface.index > 1:
        raise InputError(f"Surface Index={value.surface.index!r} and Coating Index={value.coating.index!r}: a yarn "
                         "has a thin coating or a refracting surface, not both (set one of them to 1)", file=file,
                         section=PRIVATE_SECTION if "surface index" in lines else None, line=lines.get("surface index"))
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
