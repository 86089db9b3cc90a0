"""The weaving draft: what a WIF file says, in SI-ish units (millimetres, RGB in 0-1).

Conventions
-----------
* Warp yarns (ends) run along y and lie side by side along +x: end ``i`` (0-based
  here, WIF numbers it ``i + 1``) sits at column ``i``.
  Picks (weft threads) run along x and are stacked along y; pick ``j`` sits at y index ``j``.
* Shafts and treadles are 1-based, as in WIF; an empty tuple means "none".
* :meth:`Draft.interlacement` is ``(picks, ends)`` bool, True where the warp end lies
  on the face (+z, SPEC.md). A rising-shed draft lifts the listed shafts, so their
  ends show on the face; a sinking-shed draft lowers them, so the *other* ends show.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Draft:
    """A complete weaving draft.

    Attributes
    ----------
    ends, picks : int
        Number of warp and weft threads.
    shafts, treadles : int
        Loom size (treadles may be 0 for a liftplan-only draft).
    rising_shed : bool
        True when listed shafts rise (WIF default).
    threading : list of tuple of int, length ``ends``
        Shafts each end is threaded on (1-based; empty = unthreaded).
    tieup : list of tuple of int or None
        For each treadle (1-based index = position + 1), the shafts it ties.
    treadling : list of tuple of int or None, length ``picks``
        Treadles pressed for each pick.
    liftplan : list of tuple of int or None, length ``picks``
        Shafts lifted for each pick. When present it wins over tie-up + treadling.
    warp_colors, weft_colors : (ends, 3), (picks, 3) float in [0, 1]
        Per-thread RGB.
    warp_spacing_mm, weft_spacing_mm : (ends,), (picks,) float, mm
        Centre-to-centre spacing of each thread.
    warp_thickness_mm, weft_thickness_mm : (ends,), (picks,) float, mm
        Thickness (diameter) of each thread.
    title : str
        From ``[TEXT] Title``.
    meta : dict
        Other header facts (source program, version, date, ...).
    extra_sections : dict of str -> list of (key, value)
        Sections that WIF 1.1 does not define (kept verbatim, otherwise ignored).
    private : dict of str -> (str, int)
        The ``[PRIVATE WEAVE-SIM]`` section: lower-cased key -> (value string, 1-based line
        number). ``weave.private.settings`` turns it into typed, validated settings.
    source : str
        Where the draft came from (file name), for messages.
    """

    ends: int
    picks: int
    shafts: int
    treadles: int
    rising_shed: bool
    threading: list
    tieup: list | None
    treadling: list | None
    liftplan: list | None
    warp_colors: np.ndarray
    weft_colors: np.ndarray
    warp_spacing_mm: np.ndarray
    weft_spacing_mm: np.ndarray
    warp_thickness_mm: np.ndarray
    weft_thickness_mm: np.ndarray
    title: str = ""
    meta: dict = field(default_factory=dict)
    extra_sections: dict = field(default_factory=dict)
    private: dict = field(default_factory=dict)
    source: str = ""

    def lifts(self) -> list:
        """Shafts raised (rising shed) or lowered (sinking) for each pick: list of sets."""
        if self.liftplan is not None:
            return [set(p) for p in self.liftplan]
        if self.tieup is None or self.treadling is None:
            return [set() for _ in range(self.picks)]
        out = []
        for treadles in self.treadling:
            s: set = set()
            for t in treadles:
                if 1 <= t <= len(self.tieup):
                    s.update(self.tieup[t - 1])
            out.append(s)
        return out

    def interlacement(self) -> np.ndarray:
        """(picks, ends) bool: True where the warp end is on the face (+z)."""
        lifts = self.lifts()
        out = np.zeros((self.picks, self.ends), dtype=bool)
        for j, lifted in enumerate(lifts):
            for i, shafts in enumerate(self.threading):
                out[j, i] = any(s in lifted for s in shafts)
        if not self.rising_shed:
            out = ~out
        return out
