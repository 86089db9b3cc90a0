"""Write a :class:`weave.draft.Draft` as WIF 1.1 text that :func:`weave.wif.parse_wif` reads back equal.

What is written
    ``[WIF]`` naming weave-sim as the source program, ``[CONTENTS]``, ``[TEXT]``
    (every entry read, ``Title`` from ``Draft.title``), ``[WEAVING]``, ``[WARP]``/``[WEFT]``
    (the most common colour, spacing and thickness as defaults), the colour palette
    and table, ``[THREADING]``, ``[TIEUP]`` + ``[TREADLING]`` and/or ``[LIFTPLAN]`` as the
    draft holds them, per-thread colour, spacing and thickness sections for the
    threads that differ from the defaults, ``[PRIVATE WEAVE-SIM]`` and every other
    section kept from the source, verbatim.
Exactness
    Colours are written in the palette range the draft was read with when that
    represents them exactly (else 0-65535). Lengths are written in the units the
    draft was read in (else centimeters), each as the shortest decimal whose value
    times the unit gives the stored millimetres back exactly where one exists
    (else to within one unit in the last place).
"""

from __future__ import annotations

import importlib.metadata
from collections import Counter
from pathlib import Path

import numpy as np

from weave.atomic import write_text
from weave.draft import Draft
from weave.wif_format import PRIVATE_SECTION, UNITS_MM

_FINE_RANGE = (0, 65535)


def save_wif(draft: Draft, path) -> None:
    """Write ``draft`` to ``path`` as UTF-8 WIF, whole or not at all."""
    write_text(Path(path), write_wif(draft))


def write_wif(draft: Draft) -> str:
    """WIF 1.1 text of ``draft`` (lines end in CRLF, as WIF programs expect).

    Raises
    ------
    ValueError
        When the draft's per-thread lists and arrays do not match ``ends``/``picks``.
    """
    _check_shapes(draft)
    sections: list[tuple[str, list]] = []
    sections.append(("WIF", [("Version", "1.1"), ("Date", "April 20, 1997"), ("Developers", "wif@mhsoft.com"),
                             ("Source Program", "weave-sim"), ("Source Version", _version())]))
    text = [("Title", draft.title)] if draft.title else []
    text += [(k, v) for k, v in draft.meta.get("text", {}).items() if k.lower() != "title"]
    if text:
        sections.append(("TEXT", text))
    sections.append(("WEAVING", [("Shafts", str(draft.shafts)), ("Treadles", str(draft.treadles)),
                                 ("Rising Shed", "true" if draft.rising_shed else "false")]))
    palette, color_lines = _palette(draft)
    for system, n in (("warp", draft.ends), ("weft", draft.picks)):
        header = [("Threads", str(n))] + color_lines[system][0] + _length_header(draft, system)
        sections.append((system.upper(), header))
    sections.append(("COLOR PALETTE", [("Entries", str(len(palette[1]))), ("Form", "RGB"),
                                       ("Range", f"{palette[0][0]},{palette[0][1]}")]))
    sections.append(("COLOR TABLE", palette[1]))
    sections.append(("THREADING", _thread_lists(draft.threading)))
    if draft.tieup is not None and draft.treadling is not None:
        sections.append(("TIEUP", _thread_lists(draft.tieup)))
        sections.append(("TREADLING", _thread_lists(draft.treadling)))
    if draft.liftplan is not None:
        sections.append(("LIFTPLAN", _thread_lists(draft.liftplan)))
    for system in ("warp", "weft"):
        sections.append((f"{system.upper()} COLORS", color_lines[system][1]))
    for what in ("spacing", "thickness"):
        for system in ("warp", "weft"):
            sections.append((f"{system.upper()} {what.upper()}", _length_lines(draft, system, what)))
    if draft.private:
        from weave.private_settings import display_key

        sections.append((PRIVATE_SECTION, [(display_key(k), v) for k, (v, _line) in draft.private.items()]))
    sections.extend(draft.extra_sections.items())

    # a name that starts like a header or a comment cannot be a key (the reader ignores CONTENTS anyway)
    contents = [(name, "true") for name, _ in sections if name != "WIF" and name[:1] not in ("[", ";", "")]
    sections.insert(1, ("CONTENTS", contents))
    out = []
    for name, entries in sections:
        out.append(f"[{name}]")
        out.extend(f"{key}={value}" for key, value in entries)
        out.append("")
    return "\r\n".join(out)


def _version() -> str:
    try:
        return importlib.metadata.version("weave-sim")
    except importlib.metadata.PackageNotFoundError:
        return "0"


def _check_shapes(draft: Draft) -> None:
    for name, n in (("threading", draft.ends), ("warp_colors", draft.ends), ("warp_spacing_mm", draft.ends),
                    ("warp_thickness_mm", draft.ends), ("weft_colors", draft.picks),
                    ("weft_spacing_mm", draft.picks), ("weft_thickness_mm", draft.picks)):
        if len(getattr(draft, name)) != n:
            raise ValueError(f"draft.{name} has {len(getattr(draft, name))} entries, expected {n}")
    for name in ("treadling", "liftplan"):
        value = getattr(draft, name)
        if value is not None and len(value) != draft.picks:
            raise ValueError(f"draft.{name} has {len(value)} entries, expected {draft.picks}")


def _thread_lists(lists) -> list:
    """``n=a,b`` lines for the non-empty entries (an absent entry reads back as empty)."""
    return [(str(i), ",".join(map(str, entry))) for i, entry in enumerate(lists, start=1) if entry]


# ---- colours ---------------------------------------------------------------------------------

def _palette(draft: Draft):
    """((range, table lines), {system: (header lines, per-thread lines)})."""
    colors = np.concatenate([draft.warp_colors, draft.weft_colors]).astype(float)
    lo, hi = draft.meta.get("color_range", _FINE_RANGE)
    levels = np.round(colors * (hi - lo) + lo)
    if not np.array_equal(np.clip((levels - lo) / (hi - lo), 0.0, 1.0), colors):
        lo, hi = _FINE_RANGE
        levels = np.round(np.clip(colors, 0.0, 1.0) * (hi - lo) + lo)
    table, index = np.unique(levels.astype(np.int64), axis=0, return_inverse=True)
    index = index.reshape(-1) + 1
    table_lines = [(str(i), ",".join(map(str, rgb))) for i, rgb in enumerate(table.tolist(), start=1)]
    per_system = {}
    for system, ids in (("warp", index[:draft.ends]), ("weft", index[draft.ends:])):
        default = Counter(ids.tolist()).most_common(1)[0][0] if ids.size else 1
        per_system[system] = ([("Color", str(default))],
                              [(str(i + 1), str(c)) for i, c in enumerate(ids.tolist()) if c != default])
    return ((lo, hi), table_lines), per_system


# ---- lengths ---------------------------------------------------------------------------------

def _unit(draft: Draft, system: str) -> tuple[str, float]:
    name = draft.meta.get("units", {}).get(system, "centimeters")
    return (name, UNITS_MM[name]) if name in UNITS_MM else ("centimeters", UNITS_MM["centimeters"])


def _encode(mm: float, unit_mm: float) -> str:
    """Shortest decimal ``s`` with ``float(s) * unit_mm == mm`` among the floats nearest ``mm / unit_mm``."""
    value = mm / unit_mm
    candidates = [value]
    up = down = value
    for _ in range(4):
        up, down = np.nextafter(up, np.inf), np.nextafter(down, -np.inf)
        candidates += [float(up), float(down)]
    exact = [repr(float(c)) for c in candidates if float(repr(float(c))) * unit_mm == mm]
    return min(exact, key=len) if exact else repr(float(value))


def _lengths(draft: Draft, system: str, what: str) -> np.ndarray:
    return np.asarray(getattr(draft, f"{system}_{what}_mm"), dtype=float)


def _default(values: np.ndarray) -> float:
    return Counter(values.tolist()).most_common(1)[0][0] if values.size else 1.0


def _length_header(draft: Draft, system: str) -> list:
    name, unit = _unit(draft, system)
    return [("Units", name)] + [(what.capitalize(), _encode(_default(_lengths(draft, system, what)), unit))
                                for what in ("spacing", "thickness")]


def _length_lines(draft: Draft, system: str, what: str) -> list:
    _, unit = _unit(draft, system)
    values = _lengths(draft, system, what)
    default = _default(values)
    codes: dict = {}
    return [(str(i + 1), codes.setdefault(v, _encode(v, unit))) for i, v in enumerate(values.tolist()) if v != default]
