"""The region map (:mod:`weave.region_map`): the region at each block's centre, and each region's share of the
image's area against its threads × spacing, on the FiberWorks sampler and on a two-block draft of unequal
spacings written here."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from helpers import SAMPLES
from test_regions import PLAIN, TWILL, TWILL_CLASS, _draft, _tiled
from weave.region_map import region_map
from weave.regions import weave_regions
from weave.wif import read_wif

#: Twill block: 16 ends at 0.4 mm; plain block: 12 ends at 1.0 mm; 16 picks at 0.5 mm.
TWILL_ENDS, PLAIN_ENDS, PICKS = 16, 12, 16
TWILL_MM, PLAIN_MM, PICK_MM = 0.4, 1.0, 0.5


def _two_blocks():
    cloth = np.hstack([_tiled(TWILL, TWILL_ENDS, PICKS), _tiled(PLAIN, PLAIN_ENDS, PICKS)])
    draft = _draft(cloth)
    spacing = np.r_[np.full(TWILL_ENDS, TWILL_MM), np.full(PLAIN_ENDS, PLAIN_MM)]
    return replace(draft, warp_spacing_mm=spacing, weft_spacing_mm=np.full(PICKS, PICK_MM))


def _centre(draft, cell):
    """(x, y) mm of the centre of the block ((e0, e1), (p0, p1))."""
    (e0, e1), (p0, p1) = cell
    return (float(np.sum(draft.warp_spacing_mm[:e0]) + np.sum(draft.warp_spacing_mm[e0:e1]) / 2),
            float(np.sum(draft.weft_spacing_mm[:p0]) + np.sum(draft.weft_spacing_mm[p0:p1]) / 2))


def _check_image_fractions(rmap, mm_per_pixel, expected):
    """The image's share of each region's pixels against ``expected``, within what a pixel's quantisation allows:
    each boundary crossed by a row or column of pixel centres moves at most one pixel of that row (column)."""
    image = rmap.image(mm_per_pixel)
    rows, cols = image.pixels.shape
    changes_x = int((image.pixels != np.roll(image.pixels, 1, axis=1)).sum(axis=1).max())
    changes_y = int((image.pixels != np.roll(image.pixels, 1, axis=0)).sum(axis=0).max())
    bound = changes_x / cols + changes_y / rows
    shares = np.bincount(image.pixels.ravel(), minlength=len(expected)) / image.pixels.size
    assert np.abs(shares - expected).max() <= bound, (shares, expected, bound)
    return image


def test01_two_blocks_of_unequal_spacing():
    """The twill block's centre is twill, the plain block's plain; the twill covers 16 × 0.4 mm of the 16 × 0.4 +
    12 × 1.0 mm width (0.348), not its 16 of 28 crossings (0.571)."""
    draft = _two_blocks()
    regions = weave_regions(draft.interlacement())
    assert [(r.weave, r.size) for r in regions] == [(TWILL_CLASS, (4, 4)), ("plain", (2, 2))]
    rmap = region_map(draft, regions)
    width = TWILL_ENDS * TWILL_MM + PLAIN_ENDS * PLAIN_MM
    assert rmap.size_mm == pytest.approx((width, PICKS * PICK_MM))
    for k, region in enumerate(regions):
        for cell in region.cells:
            assert rmap.at(*_centre(draft, cell)) == k
    expected = np.array([TWILL_ENDS * TWILL_MM, PLAIN_ENDS * PLAIN_MM]) / width
    assert rmap.area_fractions() == pytest.approx(expected, abs=1e-12)
    assert abs(expected[0] - regions[0].fraction) > 0.2  # the test tells area from crossings
    image = _check_image_fractions(rmap, 0.13, expected)
    assert image.size_mm == pytest.approx(rmap.size_mm)
    assert np.array(image.mm_per_pixel) * image.pixels.shape[::-1] == pytest.approx(rmap.size_mm)
    # periodic: a repeat further on, the same region
    x, y = _centre(draft, regions[1].cells[0])
    assert rmap.at(x + 3 * width, y - 2 * rmap.size_mm[1]) == 1


def test02_the_sampler():
    """``sampler_twill_plain.wif`` (364 × 171 at 0.5 mm): each block's centre in its region; the twill block's
    200 ends × 100 picks and the plain's rest as area shares of the map and of its image."""
    draft = read_wif(SAMPLES / "sampler_twill_plain.wif")
    regions = weave_regions(draft.interlacement())
    rmap = region_map(draft, regions)
    for k, region in enumerate(regions):
        for cell in region.cells:
            assert rmap.at(*_centre(draft, cell)) == k, (region.name, cell)
    twill = [k for k, r in enumerate(regions) if r.weave.startswith("twill")]
    assert len(twill) == 1
    weft, warp = np.asarray(draft.weft_spacing_mm), np.asarray(draft.warp_spacing_mm)
    expected = np.zeros(len(regions))
    expected[twill[0]] = warp[:200].sum() * weft[:100].sum() / (warp.sum() * weft.sum())
    expected[1 - twill[0]] = 1 - expected[twill[0]]
    assert rmap.area_fractions() == pytest.approx(expected, abs=1e-12)
    _check_image_fractions(rmap, 0.7, expected)


def test03_regions_of_another_draft_are_refused():
    """Regions that leave part of the repeat uncovered (one of the two), and a pixel size of 0."""
    draft = _two_blocks()
    with pytest.raises(ValueError, match="do not cover"):
        region_map(draft, weave_regions(draft.interlacement())[1:])
    with pytest.raises(ValueError, match="positive"):
        region_map(draft, weave_regions(draft.interlacement())).image(0.0)
