"""The weave regions of a draft: blocks of ends × picks whose interlacing repeats with a smaller period.

Samplers, block weaves and bordered cloths hold several weaves in one repeat: a twill block beside a tabby block, a
plain border round a satin field. A BSSTDF is a local property of the cloth, so such a draft is simulated region by
region, each on its own small repeat, not as one repeat of hundreds of threads.

Method (the draft's own repeat, :func:`weave.analysis.interlacement_repeat`, as a window onto the periodic cloth):

1. The ends are cut into *bands*: maximal runs over which the columns (each end's whole column of the repeat)
   repeat with some period shown at least twice, taken greedily from the first end, the longest run first and the
   smaller period on a tie (:func:`periodic_runs`); the picks likewise, by rows. A run too short to show any period
   twice ends where the next periodic run starts.
2. Neighbouring bands are merged while that does not lengthen the description: a band costs its period plus
   :data:`BAND_COST` threads (:func:`bands`). A 2/2 basket's ends (AABB) stay one band of period 4 rather than two
   "floats" of period 1; a twill block of 200 ends beside a tabby block of 164 stays two bands (4 + 2 + 2 × 4
   against 364 + 4).
3. Each band × band cell is cut out and its own minimal repeat found (the rule of :mod:`weave.analysis`). Every
   cell must be a periodic weave: its repeat smaller than the cell along both ends and picks (or the cell as wide
   as the draft's repeat that way, which the cloth repeats), each of its ends and
   picks interlacing within it. Where one is not (a float pattern such as an overshot block, the motifs of a
   shadow weave), the cells are not separable weaves and the draft is one region.
4. Cells whose repeats are the same up to a shift (the same weave, started elsewhere) are one region, named
   ``A``, ``B``, ... by the share of the cloth they cover, with its weave class and where it lies.

A draft of one weave gives one region (the whole cloth); a draft with no smaller period gives one region whose
repeat is the whole draft. Frame and indices as in :mod:`weave.analysis` (``interlacement[pick, end]``).
"""

from __future__ import annotations

import string
from dataclasses import dataclass, replace

import numpy as np

from weave.analysis import _row_ids, interlacement_repeat, string_period, weave_class
from weave.draft import Draft


@dataclass(frozen=True)
class Region:
    """One weave region.

    Attributes
    ----------
    name : str
        ``"A"``, ``"B"``, ... by the share of the cloth, largest first.
    weave : str
        Its weave class (:func:`weave.analysis.weave_class` of its repeat).
    repeat : (picks, ends) bool array
        Its own minimal repeat, shifted to where its first cell starts.
    cells : tuple of ((end_start, end_stop), (pick_start, pick_stop))
        The blocks of the draft's repeat it covers, 0-based, stop exclusive.
    fraction : float
        The share of the repeat's crossings it covers, 0-1.
    """

    name: str
    weave: str
    repeat: np.ndarray
    cells: tuple
    fraction: float

    @property
    def size(self) -> tuple[int, int]:
        """(ends, picks) of its repeat."""
        return self.repeat.shape[1], self.repeat.shape[0]


def periodic_runs(ids) -> list[tuple[int, int, int]]:
    """Cut a sequence into maximal periodic runs: ``[(start, stop, period), ...]`` covering it in order.

    From each start, the run is the longest stretch with ``ids[k] == ids[k - p]`` for some period ``p`` shown at
    least twice (length ≥ 2p); the smaller period wins a tie. Where no period is shown twice, the run goes on up to
    the next start from which one is, with its own length as its period.

    >>> periodic_runs([1, 2, 1, 2, 1, 2, 3, 3, 3, 3])
    [(0, 6, 2), (6, 10, 1)]
    """
    a = np.asarray(ids)
    n = a.size
    runs = []
    start = 0
    loose = None  # start of a stretch that showed no period twice
    while start < n:
        best_stop, best_period = start, 0
        for period in range(1, (n - start) // 2 + 1):
            same = a[start + period:] == a[start:n - period]
            stop = start + period + (int(np.argmin(same)) if not same.all() else same.size)
            if stop - start >= 2 * period and stop > best_stop:
                best_stop, best_period = stop, period
        if best_period == 0:
            loose = start if loose is None else loose
            start += 1
            continue
        if loose is not None:
            runs.append((loose, start, start - loose))
            loose = None
        runs.append((start, best_stop, best_period))
        start = best_stop
    if loose is not None:
        runs.append((loose, n, n - loose))
    return runs


#: Largest repeat (crossings) whose cyclic shifts are compared when merging blocks into regions; a larger one
#: (a repeat with no smaller period: the whole block) is keyed as it stands.
SHIFTS_COMPARED_MAX = 4096


#: What a band boundary costs in the description of a draft, in threads (step 2 of the module docstring).
BAND_COST = 4


def bands(ids) -> list[tuple[int, int, int]]:
    """:func:`periodic_runs` with neighbours merged while the merge does not lengthen the description
    (Σ period + :data:`BAND_COST` per band), best merge first."""
    ids = list(ids)
    runs = periodic_runs(ids)
    while len(runs) > 1:
        merged = [(a[0], b[1], string_period(ids[a[0]:b[1]])) for a, b in zip(runs, runs[1:])]
        gains = [a[2] + b[2] + BAND_COST - m[2] for a, b, m in zip(runs, runs[1:], merged)]
        k = int(np.argmax(gains))
        if gains[k] < 0:
            break
        runs[k:k + 2] = [merged[k]]
    return runs


def _periodic_weave(tile: np.ndarray, cell: tuple, repeat_shape: tuple) -> bool:
    """The cell ``((e0, e1), (p0, p1))`` repeats ``tile`` more than once both ways (or spans the whole repeat that
    way, which the cloth repeats), and every end and every pick of the tile goes over and under at least once."""
    (e0, e1), (p0, p1) = cell
    smaller = ((tile.shape[0] < p1 - p0 or p1 - p0 == repeat_shape[0])
               and (tile.shape[1] < e1 - e0 or e1 - e0 == repeat_shape[1]))
    return bool(smaller and tile.any(0).all() and (~tile).any(0).all() and tile.any(1).all() and (~tile).any(1).all())


def _canonical(tile: np.ndarray) -> tuple:
    """The same key for a tile and every cyclic shift of it (its shape and the smallest of their byte strings)."""
    picks, ends = tile.shape
    if tile.size > SHIFTS_COMPARED_MAX:
        return tile.shape, tile.tobytes()
    return tile.shape, min(np.roll(tile, (dp, de), axis=(0, 1)).tobytes() for dp in range(picks) for de in range(ends))


def weave_regions(interlacement: np.ndarray) -> list[Region]:
    """The weave regions of an interlacement (the module docstring's method), largest share first."""
    repeat = interlacement_repeat(interlacement)
    cells = [((e0, e1), (p0, p1)) for p0, p1, _ in bands(_row_ids(repeat)) for e0, e1, _ in bands(_row_ids(repeat.T))]
    tiles = [interlacement_repeat(repeat[p0:p1, e0:e1]) for (e0, e1), (p0, p1) in cells]
    if len(cells) > 1 and not all(_periodic_weave(t, c, repeat.shape) for t, c in zip(tiles, cells)):
        cells, tiles = [((0, repeat.shape[1]), (0, repeat.shape[0]))], [repeat]
    total = repeat.size
    found: dict = {}
    for ((e0, e1), (p0, p1)), tile in zip(cells, tiles):
        entry = found.setdefault(_canonical(tile), {"repeat": tile, "cells": [], "crossings": 0})
        entry["cells"].append(((e0, e1), (p0, p1)))
        entry["crossings"] += (p1 - p0) * (e1 - e0)
    ordered = sorted(found.values(), key=lambda f: -f["crossings"])
    names = string.ascii_uppercase
    return [Region(name=names[k] if k < len(names) else f"R{k + 1}", weave=weave_class(f["repeat"]),
                   repeat=f["repeat"], cells=tuple(f["cells"]), fraction=f["crossings"] / total)
            for k, f in enumerate(ordered)]


def region_draft(draft: Draft, region: Region) -> Draft:
    """A draft of the region's repeat alone: its ends and picks (spacing, thickness, colours) taken from the
    region's first block of ``draft``, one shaft per end and a liftplan that gives the region's interlacing."""
    (e0, _), (p0, _) = region.cells[0]
    picks, ends = region.repeat.shape
    end_index = np.arange(e0, e0 + ends) % draft.ends
    pick_index = np.arange(p0, p0 + picks) % draft.picks
    liftplan = [tuple(int(i) + 1 for i in np.flatnonzero(row)) for row in region.repeat]
    return replace(draft, ends=ends, picks=picks, shafts=ends, treadles=0, rising_shed=True,
                   threading=[(i + 1,) for i in range(ends)], tieup=None, treadling=None, liftplan=liftplan,
                   warp_colors=draft.warp_colors[end_index], weft_colors=draft.weft_colors[pick_index],
                   warp_spacing_mm=draft.warp_spacing_mm[end_index], weft_spacing_mm=draft.weft_spacing_mm[pick_index],
                   warp_thickness_mm=draft.warp_thickness_mm[end_index],
                   weft_thickness_mm=draft.weft_thickness_mm[pick_index],
                   title=f"{draft.title or draft.source}: region {region.name} ({region.weave})",
                   source=f"{draft.source} [region {region.name}]")


def choices_line(regions) -> str:
    """The regions as a message offers them: ``2 weave regions: A plain 2 × 2, B twill 2/2 Z 4 × 4: --region
    A|B|all``."""
    listed = ", ".join(f"{r.name} {r.weave} {r.size[0]} × {r.size[1]}" for r in regions)
    return f"{len(regions)} weave region{'s' if len(regions) != 1 else ''}: {listed}: --region " \
           f"{'|'.join(r.name for r in regions)}|all"


def select_regions(draft: Draft, name: str) -> list[Region]:
    """The regions ``--region NAME`` picks: the one named ``name``, or every one for ``"all"``.

    Raises
    ------
    InputError
        An unknown name (one line listing the regions).
    """
    from weave.errors import InputError

    regions = weave_regions(draft.interlacement())
    if name == "all":
        return regions
    chosen = [r for r in regions if r.name == name]
    if not chosen:
        raise InputError(f"no weave region {name!r}; the draft has {choices_line(regions)}", file=draft.source,
                         section="--region")
    return chosen
