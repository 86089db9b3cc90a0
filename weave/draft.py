"""The weaving draft: what a WIF file says, in SI-ish units (millimetres, RGB in 0-1).

Conventions
-----------
* Warp yarns (ends) run along y and lie side by side along +x: end ``i`` (0-based
  here, WIF numbers it ``i + 1``) sits at column ``i``.
  Picks (weft threads) run along x and are stacked along y; pick ``j`` sits at y index ``j``.
* Shafts and treadles are 1-based, as in WIF; an empty tuple means "none".
* :meth:`Draft.interlacement` is ``(picks, ends)`` bool, True where the warp end lies
  on the face (+z, docs/formats.md). A rising-shed draft lifts the listed shafts, so their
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
        Other header facts: ``"wif"`` (the ``[WIF]`` entries: version, source program, date...),
        ``"text"`` (the ``[TEXT]`` entries), ``"color_range"`` (the palette's (low, high)) and
        ``"units"`` (the ``Units`` each system was given in), as read, and ``"defaults"``
        (``{"warp thickness": n, ...}``: threads whose spacing or thickness the file did not
        give, so that a default stands in: :mod:`weave.defaults`).
    extra_sections : dict of str -> list of (key, value)
        Sections the reader does not interpret (``[NOTES]``, PRIVATE and program-specific
        ones, v1.2's ``[YARNS]``...), kept verbatim in file order, otherwise ignored.
    private : dict of str -> (str, int)
        The ``[PRIVATE WEAVE-SIM]`` section: lower-cased key -> (value string, 1-based line
        number). ``weave.private_settings.settings`` turns it into typed, validated settings.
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

    def lift_matrix(self) -> np.ndarray:
        """(picks, shafts + 1) bool: True where the pick lifts (rising) or lowers (sinking) the shaft.

        Column ``s`` is shaft ``s`` (1-based; column 0 is never set). The liftplan wins
        when present; otherwise each pick unites the tie-up rows of its treadles
        (treadles past the tie-up are ignored). Without either, nothing is lifted.
        """
        width = 1 + max([self.shafts] + [max(r) for r in self.threading if r]
                        + [max(r) for r in (self.liftplan or []) + (self.tieup or []) if r])
        out = np.zeros((self.picks, width), dtype=bool)
        if self.liftplan is not None:
            rows, cols = _pairs(self.liftplan)
            out[rows, cols] = True
            return out
        if self.tieup is None or self.treadling is None:
            return out
        tieup = np.zeros((len(self.tieup) + 1, width), dtype=bool)  # row 0: "no treadle"
        rows, cols = _pairs(self.tieup)
        tieup[rows + 1, cols] = True
        pressed = np.zeros((self.picks, len(self.tieup) + 1), dtype=bool)
        rows, cols = _pairs(self.treadling)
        keep = cols <= len(self.tieup)
        pressed[rows[keep], cols[keep]] = True
        return (pressed.astype(np.int32) @ tieup.astype(np.int32)) > 0

    def interlacement(self) -> np.ndarray:
        """(picks, ends) bool: True where the warp end is on the face (+z)."""
        lifted = self.lift_matrix()
        out = np.zeros((self.picks, self.ends), dtype=bool)
        rows, cols = _pairs(self.threading)  # rows: end index, cols: shaft
        if rows.size:  # an end on several shafts shows when any of them is lifted
            np.logical_or.at(out.T, rows, lifted[:, cols].T)
        if not self.rising_shed:
            out = ~out
        return out


    def face_colors(self, back: bool = False) -> np.ndarray:
        """(picks, ends, 3) float in [0, 1]: the colour of the thread on the face (``back``: on the
        back) at each crossing, the drawdown's colours (end 1 in column 0, pick 1 in row 0)."""
        on_face = self.interlacement()
        if back:
            on_face = ~on_face
        return np.where(on_face[..., None], self.warp_colors[None, :, :], self.weft_colors[:, None, :])


def _pairs(lists) -> tuple[np.ndarray, np.ndarray]:
    """(position, value) index arrays of every value in a list of tuples (None counts as empty)."""
    lengths = np.fromiter((len(x or ()) for x in lists), dtype=np.int64, count=len(lists))
    rows = np.repeat(np.arange(len(lists)), lengths)
    cols = np.fromiter((v for x in lists for v in (x or ())), dtype=np.int64, count=int(lengths.sum()))
    return rows, cols
