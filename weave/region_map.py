"""Where each weave region lies on the cloth: the map from a point (x, y in mm) to its region, and its image.

:func:`weave.regions.weave_regions` cuts a draft's repeat into regions of ends × picks. On the cloth, end ``e``
covers ``x`` from the sum of the warp spacings before it to that sum plus its own spacing, pick ``p`` likewise
covers ``y`` by the weft spacings, and the draft repeats: the map is periodic over ``ends × spacing`` by
``picks × spacing`` mm. Frame as in docs/formats.md (the warp along y, so the ends lie side by side along x; the
weft along x, the picks side by side along y); end 1 at x = 0, pick 1 at y = 0.

A crossing belongs to the region of the block (``Region.cells``, in the draft's interlacement repeat) that holds
it, the draft's ends and picks taken modulo that repeat. A region's share of the cloth's *area*
(:meth:`RegionMap.area_fractions`) weighs each crossing by its spacings; ``Region.fraction`` counts crossings.

:meth:`RegionMap.image` samples the map at pixel centres, so that an image of one repeat tiles the cloth; the
renderer looks a region up in it (:mod:`weave_sim.render.regions`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from weave.analysis import interlacement_repeat
from weave.draft import Draft


@dataclass(frozen=True)
class RegionImage:
    """The region map sampled on a grid: ``pixels[row, col]`` the region index at the centre of the pixel
    (row along y, the picks; col along x, the ends), covering exactly one repeat of ``size_mm``
    (x, y) mm; each pixel ``mm_per_pixel`` (x, y) mm."""

    pixels: np.ndarray
    size_mm: tuple
    mm_per_pixel: tuple


@dataclass(frozen=True)
class RegionMap:
    """The regions of a draft on the cloth (module docstring).

    Attributes
    ----------
    index : (picks, ends) int array
        The region index (into ``names``) of each crossing of the draft.
    end_edges_mm, pick_edges_mm : (ends + 1,), (picks + 1,) float arrays
        Where each end's (pick's) strip starts along x (y), mm, from 0 to the repeat's width (height).
    names : tuple of str
        The regions' names, in the order of the list they were made from.
    """

    index: np.ndarray
    end_edges_mm: np.ndarray
    pick_edges_mm: np.ndarray
    names: tuple

    @property
    def size_mm(self) -> tuple[float, float]:
        """(width along x, height along y) of one repeat of the cloth, mm."""
        return float(self.end_edges_mm[-1]), float(self.pick_edges_mm[-1])

    def at(self, x_mm, y_mm) -> np.ndarray:
        """The region index at the points ``(x_mm, y_mm)`` (arrays of the same shape, any values: periodic)."""
        width, height = self.size_mm
        x = np.mod(np.asarray(x_mm, dtype=float), width)
        y = np.mod(np.asarray(y_mm, dtype=float), height)
        end = np.clip(np.searchsorted(self.end_edges_mm, x, side="right") - 1, 0, self.index.shape[1] - 1)
        pick = np.clip(np.searchsorted(self.pick_edges_mm, y, side="right") - 1, 0, self.index.shape[0] - 1)
        return self.index[pick, end]

    def area_fractions(self) -> np.ndarray:
        """Each region's share of the repeat's area (its crossings weighted by their spacings), summing to 1."""
        cell_area = np.outer(np.diff(self.pick_edges_mm), np.diff(self.end_edges_mm))
        totals = np.bincount(self.index.ravel(), weights=cell_area.ravel(), minlength=len(self.names))
        return totals / cell_area.sum()

    def image(self, mm_per_pixel: float) -> RegionImage:
        """The map at about ``mm_per_pixel`` (> 0) mm a pixel: a whole number of pixels each way spanning the repeat
        exactly (so each axis's pixel size is the repeat over that number, the nearest to ``mm_per_pixel``; at least
        one pixel), each pixel the region at its centre."""
        if not mm_per_pixel > 0:
            raise ValueError(f"mm_per_pixel must be positive, not {mm_per_pixel!r}")
        width, height = self.size_mm
        cols, rows = (max(1, int(round(extent / mm_per_pixel))) for extent in (width, height))
        x = (np.arange(cols) + 0.5) * (width / cols)
        y = (np.arange(rows) + 0.5) * (height / rows)
        pixels = self.at(x[None, :], y[:, None])
        return RegionImage(pixels=pixels, size_mm=(width, height), mm_per_pixel=(width / cols, height / rows))


def region_map(draft: Draft, regions) -> RegionMap:
    """The :class:`RegionMap` of ``regions`` (:func:`weave.regions.weave_regions` of ``draft.interlacement()``, or a
    list with the same cells) on ``draft``'s cloth, its ends and picks at their own spacings."""
    repeat_picks, repeat_ends = interlacement_repeat(draft.interlacement()).shape
    in_repeat = np.full((repeat_picks, repeat_ends), -1, dtype=np.int64)
    for k, region in enumerate(regions):
        for (e0, e1), (p0, p1) in region.cells:
            in_repeat[p0:p1, e0:e1] = k
    if (in_repeat < 0).any():
        raise ValueError("the regions do not cover the draft's repeat: not the regions of this draft")
    index = in_repeat[np.arange(draft.picks)[:, None] % repeat_picks, np.arange(draft.ends)[None, :] % repeat_ends]
    edges = [np.concatenate([[0.0], np.cumsum(np.asarray(s, dtype=float))])
             for s in (draft.warp_spacing_mm, draft.weft_spacing_mm)]
    return RegionMap(index=index, end_edges_mm=edges[0], pick_edges_mm=edges[1],
                     names=tuple(r.name for r in regions))
