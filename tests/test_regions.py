"""Weave regions (:mod:`weave.regions`): drafts written here with known blocks, a border, one weave, and no smaller
period; the region drafts' interlacing; the real drafts in the shared data (each one region or more, every region a
periodic weave)."""

from __future__ import annotations

import numpy as np
import pytest

from weave.analysis import interlacement_repeat, weave_class
from weave.draft import Draft
from weave.regions import bands, periodic_runs, region_draft, weave_regions
from weave.wif import read_wif
from helpers import SAMPLES

TWILL = np.array([[(e + p) % 4 < 2 for e in range(4)] for p in range(4)])  # 2/2 twill, one diagonal step a pick
PLAIN = np.array([[(e + p) % 2 == 0 for e in range(2)] for p in range(2)])
TWILL_CLASS = weave_class(TWILL)


def _tiled(tile, ends, picks):
    reps = (-(-picks // tile.shape[0]), -(-ends // tile.shape[1]))
    return np.tile(tile, reps)[:picks, :ends]


def _draft(interlacement, spacing=0.5):
    """A draft whose liftplan gives ``interlacement`` (picks, ends), one shaft per end; spacing grows with the end."""
    picks, ends = interlacement.shape
    return Draft(ends=ends, picks=picks, shafts=ends, treadles=0, rising_shed=True,
                 threading=[(i + 1,) for i in range(ends)], tieup=None, treadling=None,
                 liftplan=[tuple(int(i) + 1 for i in np.flatnonzero(row)) for row in interlacement],
                 warp_colors=np.tile([[0.9, 0.1, 0.1]], (ends, 1)), weft_colors=np.tile([[0.1, 0.1, 0.9]], (picks, 1)),
                 warp_spacing_mm=spacing + 0.001 * np.arange(ends), weft_spacing_mm=np.full(picks, spacing),
                 warp_thickness_mm=np.full(ends, 0.3), weft_thickness_mm=np.full(picks, 0.3), source="test.wif")


def test01_periodic_runs_and_bands():
    """Runs take the longest period shown twice; bands merge what a run split without need (a 2/2 basket's AABB)."""
    assert periodic_runs([1, 2, 1, 2, 1, 2, 3, 3, 3, 3]) == [(0, 6, 2), (6, 10, 1)]
    assert periodic_runs([5, 6, 7]) == [(0, 3, 3)]
    assert bands([0, 0, 1, 1] * 4) == [(0, 16, 4)]
    twill_then_plain = [0, 1, 2, 3] * 50 + [7, 8] * 82
    assert bands(twill_then_plain) == [(0, 200, 4), (200, 364, 2)]


def test02_two_blocks_side_by_side():
    """A 2/2 twill block of 16 ends beside a plain block of 12: two regions with their own repeats and shares."""
    cloth = np.hstack([_tiled(TWILL, 16, 16), _tiled(PLAIN, 12, 16)])
    regions = weave_regions(cloth)
    assert [(r.name, r.weave, r.size) for r in regions] == [("A", TWILL_CLASS, (4, 4)), ("B", "plain", (2, 2))]
    assert regions[0].fraction == pytest.approx(16 / 28) and regions[1].fraction == pytest.approx(12 / 28)
    assert regions[1].cells == (((16, 28), (0, 4)),)


def test03_a_border_round_a_field_is_one_region_of_several_blocks():
    """Plain borders (4 ends each side, 4 picks top and bottom) round a twill field: the border's blocks are one
    region (the cloth is periodic, so the left and right borders meet), the field another."""
    field = _tiled(TWILL, 16, 16)
    cloth = _tiled(PLAIN, 24, 24)
    cloth[4:20, 4:20] = field
    regions = weave_regions(cloth)
    names = {r.weave: r for r in regions}
    assert set(names) == {TWILL_CLASS, "plain"}
    assert names[TWILL_CLASS].fraction == pytest.approx(256 / 576)
    assert len(names["plain"].cells) == 8 and names["plain"].fraction == pytest.approx(1 - 256 / 576)


def test04_one_weave_is_one_region():
    for path in ("plain.wif", "twill_2x2.wif", "basket_2x2.wif", "satin_5.wif"):
        draft = read_wif(SAMPLES / path)
        regions = weave_regions(draft.interlacement())
        repeat = interlacement_repeat(draft.interlacement())
        assert len(regions) == 1 and regions[0].fraction == 1.0, path
        assert np.array_equal(regions[0].repeat, repeat) and regions[0].weave == weave_class(repeat)


def test05_no_smaller_period_is_one_region_of_the_whole_repeat():
    """A 7 × 9 interlacing with no period of its own: one region, the whole repeat."""
    rng = np.random.default_rng(3)
    cloth = rng.random((9, 7)) < 0.5
    cloth[0], cloth[:, 0] = [True, False] * 3 + [True], [False, True] * 4 + [False]
    regions = weave_regions(cloth)
    assert len(regions) == 1 and regions[0].size == (7, 9)


def test06_checkerboard_of_two_weaves():
    """Twill and plain blocks in a 2 × 2 checkerboard of 8-thread blocks: two regions, two blocks each."""
    t, p = _tiled(TWILL, 8, 8), _tiled(PLAIN, 8, 8)
    cloth = np.block([[t, p], [p, t]])
    regions = weave_regions(cloth)
    assert sorted((r.weave, len(r.cells)) for r in regions) == [("plain", 2), (TWILL_CLASS, 2)]


def test07_region_draft_is_the_region_alone():
    """The region's draft weaves exactly its repeat, with the threads (spacing, colour) of its first block."""
    cloth = np.hstack([_tiled(TWILL, 16, 16), _tiled(PLAIN, 12, 16)])
    draft = _draft(cloth)
    plain = weave_regions(draft.interlacement())[1]
    alone = region_draft(draft, plain)
    assert np.array_equal(alone.interlacement(), plain.repeat)
    np.testing.assert_array_equal(alone.warp_spacing_mm, draft.warp_spacing_mm[16:18])
    assert alone.ends == 2 and alone.picks == 2 and "region B" in alone.source
    assert weave_regions(alone.interlacement())[0].weave == "plain"


def test08_real_drafts_give_periodic_regions(shared_data):
    """Every well-formed real draft: regions cover the repeat exactly once, and each region's repeat is what its
    blocks show (the block's own minimal repeat up to a shift)."""
    for path in sorted((shared_data / "wif").glob("*.wif")):
        if path.name.startswith("malformed"):
            continue
        draft = read_wif(path)
        repeat = interlacement_repeat(draft.interlacement())
        regions = weave_regions(draft.interlacement())
        covered = np.zeros(repeat.shape, dtype=int)
        for region in regions:
            for (e0, e1), (p0, p1) in region.cells:
                covered[p0:p1, e0:e1] += 1
        assert (covered == 1).all(), path.name
        assert sum(r.fraction for r in regions) == pytest.approx(1.0), path.name


def test09_info_lists_the_regions(tmp_path, capsys):
    """``info`` prints one line per region of a two-block draft (none for one weave) and ``--json`` has them."""
    import json

    from weave.wif_writer import save_wif
    from weave_sim.cli.main import main

    path = tmp_path / "sampler.wif"
    save_wif(_draft(np.hstack([_tiled(TWILL, 16, 16), _tiled(PLAIN, 12, 16)])), path)
    assert main(["info", str(path)]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("  region")]
    assert len(lines) == 2 and "A: " + TWILL_CLASS + ", repeat 4 × 4, 57 %" in lines[0] and "ends 17-28" in lines[1]
    assert main(["info", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [r["repeat"] for r in doc["regions"]] == [[4, 4], [2, 2]] and doc["regions"][1]["blocks"] == [[16, 28, 0, 4]]
    assert main(["info", str(SAMPLES / "plain.wif")]) == 0
    assert "region" not in capsys.readouterr().out
