"""Vocabulary of WIF 1.1 shared by the reader and the writer: units, booleans, sections, limits."""

from __future__ import annotations

import re

#: Millimetres per WIF length unit. A decipoint is a tenth of a printer's point (1/72 in).
UNITS_MM = {"decipoints": 25.4 / 720.0, "inches": 25.4, "centimeters": 10.0}

#: Spellings WIF programs use for booleans (compared lower-cased).
BOOLEANS = {"true": True, "yes": True, "on": True, "1": True,
            "false": False, "no": False, "off": False, "0": False}

#: Sections the reader interprets; every other section is kept verbatim in ``Draft.extra_sections``.
INTERPRETED = frozenset({
    "WIF", "CONTENTS", "TEXT", "WEAVING", "WARP", "WEFT", "COLOR PALETTE", "COLOR TABLE",
    "THREADING", "TIEUP", "TREADLING", "LIFTPLAN", "WARP COLORS", "WEFT COLORS",
    "WARP SPACING", "WEFT SPACING", "WARP THICKNESS", "WEFT THICKNESS", "PRIVATE WEAVE-SIM",
})

#: The project's own section (see :mod:`weave.private_settings`).
PRIVATE_SECTION = "PRIVATE WEAVE-SIM"

NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
"""A decimal number as WIF values write it (no ``inf``/``nan``, no hex, no ``_`` separators)."""

#: Largest ends, picks, shafts or treadles accepted: beyond it a count is taken as corrupt
#: (a 10 000 × 10 000 interlacement is 100 MB).
MAX_COUNT = 10_000

#: Thread spacing assumed when a file gives none at all: 12 threads per inch, mm.
DEFAULT_SPACING_MM = 25.4 / 12.0

#: Colours assumed when a file names none: the drafting convention of dark warp, light weft (RGB 0-1).
DEFAULT_COLORS = {"warp": (0.0, 0.0, 0.0), "weft": (1.0, 1.0, 1.0)}

#: Colour used for an index past the colour table when the system's default is unknown too.
UNKNOWN_COLOR = (128 / 255,) * 3  # mid grey, exact in 8- and 16-bit ranges
