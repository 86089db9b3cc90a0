"""Split WIF text into sections of ``key=value`` entries, keeping line numbers.

WIF is an INI-like format. This module knows nothing about what the sections
mean; :mod:`weave.wif` interprets them. What real files do, and how it is read:

* bytes are decoded as UTF-8 (a BOM is dropped) and, failing that, as Latin-1
  (which accepts any byte, so old Windows files never fail to decode);
* CRLF, LF and lone CR line ends all end a line (line numbers count them all);
* lines are stripped; blank lines and lines starting with ``;`` are skipped;
* ``[NAME]`` starts a section (a ``;`` comment may follow); names are case-insensitive and compared
  upper-cased with runs of blanks collapsed (``[Warp  colors]`` = ``[WARP COLORS]``);
  a section that appears twice is merged, with a warning;
* text before the first section is ignored, with a warning;
* ``key=value`` splits at the first ``=``; keys are compared lower-cased with
  blanks collapsed; a line without ``=`` or with an empty key is skipped with a
  warning; a repeated key keeps the later value, with a warning;
* inline ``;`` comments are *not* removed here: whether ``;`` starts a comment
  depends on the section (see :func:`strip_comment`).
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field

from weave.errors import InputError

_LINE_END = re.compile(r"\r\n|\r|\n")
_BLANKS = re.compile(r"\s+")


class WIFWarning(UserWarning):
    """A recoverable oddity in a WIF file (the draft is still read)."""


@dataclass
class Entry:
    """One ``key=value`` line: ``key`` as written, ``name`` normalised, 1-based ``line``."""

    key: str
    name: str
    value: str
    line: int


@dataclass
class Section:
    """A ``[NAME]`` section: its normalised name, header line and entries in file order."""

    name: str
    line: int
    entries: list = field(default_factory=list)

    def get(self, name: str) -> Entry | None:
        """The entry whose normalised key is ``name`` (the last one if repeated), or None."""
        found = None
        for entry in self.entries:
            if entry.name == name:
                found = entry
        return found


def normalise(name: str) -> str:
    """Collapse runs of blanks to one space and strip: the form keys and sections are compared in."""
    return _BLANKS.sub(" ", name).strip()


def strip_comment(value: str) -> str:
    """``value`` without an inline ``;`` comment, stripped (``"2   ;light" -> "2"``)."""
    return value.split(";", 1)[0].strip()


def decode(data: bytes | str) -> tuple[str, str]:
    """Text of a WIF file and the encoding it was read in (``"utf-8"`` or ``"latin-1"``)."""
    if isinstance(data, str):
        return data.removeprefix("\ufeff"), "text"
    try:
        return data.decode("utf-8-sig"), "utf-8"
    except UnicodeDecodeError:
        return data.decode("latin-1"), "latin-1"


def warn(message: str, source: str, line: int | None = None, section: str | None = None) -> None:
    """Issue a :class:`WIFWarning` located like an :class:`InputError` message."""
    where = str(InputError(message, file=source, line=line, section=section))
    warnings.warn(where, WIFWarning, stacklevel=3)


def lex(text: str, source: str) -> dict:
    """Split WIF text into sections.

    Parameters
    ----------
    text : str
        The decoded file.
    source : str
        File name for messages.

    Returns
    -------
    dict of str -> Section
        Upper-cased, blank-collapsed section name -> section, in file order.

    Raises
    ------
    InputError
        On a section header that is not closed (``[WARP`` without ``]``), or a file
        with no section at all.
    """
    sections: dict = {}
    current: Section | None = None
    seen_keys: dict = {}
    ignored_preamble = None
    for number, raw in enumerate(_LINE_END.split(text), start=1):
        line = raw.strip()
        if not line or line.startswith(";"):
            continue
        if line.startswith("["):
            line = strip_comment(line)  # "[WARP] ; comment"
            if not line.endswith("]"):
                raise InputError(f"section header {line!r} is not closed with ']'", file=source, line=number)
            name = normalise(line[1:-1]).upper()
            if name in sections:
                warn(f"section [{name}] appears again (first at line {sections[name].line}); merged",
                     source, number)
                current = sections[name]
            else:
                current = sections[name] = Section(name, number)
                seen_keys[name] = {}
            continue
        if current is None:
            ignored_preamble = ignored_preamble or number
            continue
        key, eq, value = line.partition("=")
        key = key.strip()
        if not eq or not key:
            what = "has no '='" if not eq else "has an empty key"
            warn(f"line {line!r} {what}; ignored", source, number, current.name)
            continue
        name = normalise(key).lower()
        keys = seen_keys[current.name]
        if name in keys:
            warn(f"key {key!r} repeats line {keys[name]}; the later value is used", source, number, current.name)
        keys[name] = number
        current.entries.append(Entry(key, name, value.strip(), number))
    if ignored_preamble is not None:
        warn("text before the first section is ignored", source, ignored_preamble)
    if not sections:
        raise InputError("no WIF sections found (not a WIF file?)", file=source)
    return sections
