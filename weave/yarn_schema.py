"""The quantities a draft's ``[PRIVATE WEAVE-SIM]`` section gives its yarns, fibre fuzz, coating and surface: one table.

:data:`QUANTITIES` holds, for each, its group (``yarn``: each of warp and weft; ``fuzz``;
``coating``; ``surface``), field name (the attribute of :class:`weave.private_settings.YarnSettings` and
:class:`sim.optics.YarnOptics` alike), WIF key, unit, range (lower and upper bound, each open or
closed), default and meaning. The draft reader (:mod:`weave.private_settings`), the tracer's media
(:mod:`sim.optics`) and the calibration's parameter boxes (:mod:`weave_sim.twin.parameters`) read
it, and :func:`check_fields` is their one validation: a value out of range is one line naming the
file, the section and line, the key, the value and the allowed range. ``docs/formats.md`` lists
the same keys for users (a test holds it to this table).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from weave.errors import InputError
from weave.section import FILL, FLATTENING, MAX_SECTION_EXPONENT, SECTION_EXPONENT

#: How a group's keys begin: the yarn system's name for the yarns ("Warp Sigma_t"), else the group's.
PREFIX = {"fuzz": "Fuzz", "coating": "Coating", "surface": "Surface"}
#: The yarns' prefix where no system is meant (the tracer's media, :class:`sim.optics.YarnOptics`).
YARN_PREFIX = "Yarn"


@dataclass(frozen=True)
class Quantity:
    """One settable quantity.

    Attributes
    ----------
    group : {"yarn", "fuzz", "coating", "surface"}
    field : str
        Attribute name in the settings and optics classes.
    key : str
        WIF key after the group's prefix, as written (``"Sigma_t"``: ``Warp Sigma_t``, ``Fuzz Sigma_t``).
    unit : str
        ``"1/mm"``, ``"mm"`` or ``""``.
    lower, upper : float
        The range's bounds (``math.inf`` for none).
    lower_open, upper_open : bool
        Whether a bound itself is excluded.
    default : float
    meaning : str
    note : str
        What a special value means, said with the range (``"0 = no fuzz"``).
    choices : tuple of str
        For a quantity that is a word, not a number (``Fibre Model``): the words allowed (the bounds
        are then unused, NaN, and ``default`` is one of the words); empty for a number.
    """

    group: str
    field: str
    key: str
    unit: str
    lower: float
    upper: float
    lower_open: bool
    upper_open: bool
    default: float
    meaning: str
    note: str = ""
    choices: tuple = ()

    def contains(self, value) -> bool:
        """Whether ``value`` lies in the range (NaN never does), or is one of the :attr:`choices`."""
        if self.choices:
            return value in self.choices
        above = value > self.lower if self.lower_open else value >= self.lower
        below = value < self.upper if self.upper_open else value <= self.upper
        return bool(above and below)

    def range_text(self) -> str:
        """The range as written in messages and docs: ``"[0, 1]"``, ``"(-1, 1)"``, ``">= 0"``, ``"> 0"``;
        the words of a word quantity, ``"hg, sggx"``."""
        if self.choices:
            return ", ".join(self.choices)
        if self.upper == math.inf:
            return f"{'>' if self.lower_open else '>='} {self.lower:g}"
        return f"{'(' if self.lower_open else '['}{self.lower:g}, {self.upper:g}{')' if self.upper_open else ']'}"

    def allowed(self) -> str:
        """What an error says is allowed: the range with its unit and note (``">= 0 (1/mm; 0 = no fuzz)"``)."""
        text = self.range_text()
        if self.choices:
            text = f"one of {text}"
        else:
            text = text if self.upper == math.inf else f"in {text}"
        extra = "; ".join(part for part in (self.unit, self.note) if part)
        return f"{text} ({extra})" if extra else text

    def wif_key(self, system: str | None = None) -> str:
        """The key as written: ``"Warp Sigma_t"`` (``system`` for the yarns), ``"Fuzz Height"``; a yarn
        quantity without a system is ``"Yarn ..."``."""
        prefix = PREFIX.get(self.group) or (system.capitalize() if system else YARN_PREFIX)
        return f"{prefix} {self.key}"


def _q(group, field, key, unit, lower, upper, brackets, default, meaning, note=""):
    """A :class:`Quantity` with its range written as ``brackets``: ``"[]"``, ``"()"``, ``"[)"`` or ``"(]"``."""
    return Quantity(group, field, key, unit, float(lower), float(upper), brackets[0] == "(", brackets[1] == ")",
                    float(default), meaning, note)


def _choice(group, field, key, choices, default, meaning, note=""):
    """A word :class:`Quantity`: one of ``choices`` (no unit, no bounds)."""
    return Quantity(group, field, key, "", math.nan, math.nan, False, False, default, meaning, note, tuple(choices))


INF = math.inf
#: The yarn media's scattering models (``Fibre Model``): Henyey–Greenstein, SGGX fibres (:mod:`sim.sggx`).
FIBRE_MODELS = ("hg", "sggx")
#: Whether an SGGX yarn's fibre axis follows its centreline's crimp (``Fibre Crimp``).
FIBRE_CRIMPS = ("off", "on")
#: Whether an SGGX yarn's fibres wind on helices about its centreline (``Fibre Helix``).
FIBRE_HELICES = ("off", "on")
#: Every quantity, in the order the settings classes declare their fields.
QUANTITIES = (
    _q("yarn", "sigma_t_per_mm", "Sigma_t", "1/mm", 0, INF, "[)", 4.0, "yarn extinction coefficient σ_t",
       "0 = transparent"),
    _q("yarn", "albedo", "Albedo", "", 0, 1, "[]", 0.9, "single-scattering albedo"),
    _q("yarn", "g", "G", "", -1, 1, "()", 0.7, "Henyey–Greenstein asymmetry g"),
    _q("yarn", "thickness_cv", "Thickness CV", "", 0, 1, "[)", 0.0,
       "coefficient of variation of the yarn radius along each yarn (0 = uniform)"),
    _q("yarn", "correlation_length_mm", "Correlation Length", "mm", 0, INF, "()", 1.0,
       "correlation length of that variation"),
    _q("yarn", "fill", "Fill", "", 0, 1, "()", FILL,
       "fraction of the room between neighbouring yarn centres a flattened yarn may fill: the gaps of a dense cloth"),
    _q("yarn", "flattening", "Flattening", "", 1, 20, "[]", FLATTENING,
       "width-to-height ratio of a yarn's free span (1 = round, a spun yarn; a flat filament or tape yarn is "
       "several times wider than high)", "width / height"),
    _q("yarn", "section_exponent", "Section Exponent", "", 2, MAX_SECTION_EXPONENT, "[]", SECTION_EXPONENT,
       "power-ellipse exponent n of the yarn's section (2 = ellipse; larger squares its shoulders, as on coated, "
       "heat-set screen yarns)", "2 = ellipse"),
    _choice("yarn", "fibre_model", "Fibre Model", FIBRE_MODELS, "hg",
            "the yarn medium's scattering: hg (isotropic extinction, Henyey–Greenstein phase) or sggx (fibres: "
            "extinction and specular microflake phase along the fibre axis; sim.sggx)"),
    _q("yarn", "fibre_roughness", "Fibre Roughness", "", 0, 1, "(]", 1.0,
       "with sggx: the fibres' projected area along their axis over that across it (small: well aligned)",
       "1 = isotropic"),
    _q("yarn", "twist_deg", "Twist", "deg", -90, 90, "[]", 0.0,
       "with sggx: the fibre axis turned from the yarn's direction about the cloth normal, counter-clockwise "
       "seen from the front", "0 = fibres along the yarn"),
    _choice("yarn", "fibre_crimp", "Fibre Crimp", FIBRE_CRIMPS, "off",
            "with sggx: on, the fibre axis follows the crimp of the yarn's centreline (its slope along the yarn, "
            "then the twist); off, it lies in the cloth plane"),
    _choice("yarn", "fibre_helix", "Fibre Helix", FIBRE_HELICES, "off",
            "with sggx: on, the fibres wind on helices about the yarn's centreline (the axis at a point is the "
            "yarn's tangent turned about the section's outward normal there, by an angle growing from 0 on the "
            "centreline to the twist at the surface); off, one twist about the cloth normal for the whole yarn"),
    _q("yarn", "fibre_diffuse", "Fibre Diffuse", "", 0, 1, "[]", 0.0,
       "with sggx only: the fraction of the microflakes that are diffuse (Lambertian) rather than specular "
       "(mirrors); the phase function is that mixture of SGGX's two", "0 = specular flakes only"),
    _q("fuzz", "sigma_t_per_mm", "Sigma_t", "1/mm", 0, INF, "[)", 0.0,
       "extinction coefficient of the cloth's fibre fuzz (hairiness: loose fibres between the yarns and over "
       "both faces)", "0 = no fuzz"),
    _q("fuzz", "height_mm", "Height", "mm", 0, INF, "[)", 0.0,
       "how far the fuzz layer reaches beyond the yarns on each face"),
    _q("fuzz", "albedo", "Albedo", "", 0, 1, "[]", 0.9, "the fuzz's single-scattering albedo"),
    _q("fuzz", "g", "G", "", -1, 1, "()", 0.0, "the fuzz's Henyey–Greenstein asymmetry"),
    _q("coating", "index", "Index", "", 1, 3, "[]", 1.0,
       "refractive index of a thin clear film over the yarns (a PVC-coated screen's): it reflects light off "
       "the yarn surfaces", "1 = no coating"),
    _q("coating", "gloss", "Gloss", "", 0, 0.999, "[]", 0.9,
       "asymmetry of the film's reflection lobe about the mirror direction", "towards 1 a mirror"),
    _q("surface", "index", "Index", "", 1, 3, "[]", 1.0,
       "refractive index of the yarns against the air: a rough dielectric boundary that reflects and refracts "
       "(Fresnel) the light crossing a yarn surface", "1 = no surface"),
    _q("surface", "roughness", "Roughness", "", 0.05, 1, "[]", 0.1,
       "GGX roughness alpha of the yarn surface's microfacets; the rougher, the more light their masking "
       "turns away (single scattering: about 13 % of a white plain weave's light at 0.1, 41 % at 0.3)",
       "towards 0.05 nearly smooth"),
)
GROUPS = ("yarn", "fuzz", "coating", "surface")


def quantities(group: str) -> dict:
    """``{field: Quantity}`` of one group, in declaration order."""
    return {q.field: q for q in QUANTITIES if q.group == group}


def quantity(group: str, field: str) -> Quantity:
    """The quantity ``field`` of ``group`` (KeyError for an unknown one)."""
    return quantities(group)[field]


#: The yarn fields of the fibre model: they change nothing where the model is ``hg``.
FIBRE_FIELDS = ("fibre_model", "fibre_roughness", "twist_deg", "fibre_crimp", "fibre_helix", "fibre_diffuse")
#: The fibre fields left out of records where they have their default (``off``, 0: :func:`yarn_record`).
_OFF_FIELDS = ("fibre_crimp", "fibre_helix", "fibre_diffuse")
#: The fibre fields refused away from their default (``on``, > 0) unless the yarn's fibre model is
#: ``sggx`` (:func:`check_fields`).
_SGGX_ONLY = ("fibre_crimp", "fibre_helix", "fibre_diffuse")


def yarn_record(fields: dict) -> dict:
    """A yarn's fields (a settings' or optics' ``dataclasses.asdict``) for records and digests: without
    :data:`FIBRE_FIELDS` where its fibre model is ``hg`` (so that HG yarns keep the fingerprints and
    sidecars they had before the fibre model existed), and without ``fibre_crimp``, ``fibre_helix`` and
    ``fibre_diffuse`` where they are off and 0 (so do SGGX yarns whose axis follows neither the crimp nor
    a helix and whose flakes are all specular)."""
    if fields.get("fibre_model", "hg") != "hg":
        return {k: v for k, v in fields.items() if k not in _OFF_FIELDS or v != quantity("yarn", k).default}
    return {k: v for k, v in fields.items() if k not in FIBRE_FIELDS}


def check_fields(value, group: str, *, system: str | None = None, file: str | None = None,
                 section: str | None = None, lines: dict | None = None) -> None:
    """Raise :class:`weave.errors.InputError` for the first field of ``value`` (an object with the
    group's fields) out of its range: ``"Warp Albedo=2.0 must be in [0, 1]"``, naming ``file``, and
    ``section`` and line where known.

    Parameters
    ----------
    value : object
        Has an attribute per quantity of ``group`` (:func:`quantities`); those it lacks are skipped.
    system : str, optional
        ``"warp"`` or ``"weft"`` for the yarns' keys (else ``Yarn ...``).
    lines : dict, optional
        Lower-cased key -> the line it was read from. Where given, a key not in it (a value set
        elsewhere, on the command line) names no section and no line; without it every message
        names ``section``.
    """
    for q in quantities(group).values():
        if not hasattr(value, q.field):
            continue
        number = getattr(value, q.field)
        if q.contains(number):
            continue
        key = q.wif_key(system)
        raise InputError(f"{key}={number!r} must be {q.allowed()}", file=file, **_where(key, section, lines))
    if group != "yarn" or getattr(value, "fibre_model", "hg") == "sggx":
        return
    for field in _SGGX_ONLY:  # they change fibres: an HG yarn has none, and would silently ignore them
        default = quantity("yarn", field).default
        if getattr(value, field, default) != default:
            key, model = (quantity("yarn", f).wif_key(system) for f in (field, "fibre_model"))
            raise InputError(f"{key}={getattr(value, field)} needs {model} = sggx, not {value.fibre_model!r}",
                             file=file, **_where(key, section, lines))


def _where(key: str, section: str | None, lines: dict | None) -> dict:
    """Where :func:`check_fields` says ``key`` was read: ``section`` and the line where ``lines`` knows
    the key; none where ``lines`` is given without it (a value set on the command line)."""
    if lines is None:
        return {"section": section}
    return {"section": section if key.lower() in lines else None, "line": lines.get(key.lower())}
