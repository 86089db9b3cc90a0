"""Builds done once inside :func:`weave.last_build.reusing` (``weave-sim run``'s stages), never outside.

The cache may only hand back what an identical build would give: every input that fixes a tile
(the repeat, thicknesses, spacings, tolerance after budgeting) or a scene (also the optics and
the variant) must be in its key, and nothing may be kept once the block is left (a caller may
change what it was given).
"""

from __future__ import annotations

import warnings

import numpy as np

from helpers import SAMPLES
from sim.pipeline import prepare_fabric
from weave.geometry import TileOptions, build_tile_report
from weave.last_build import reusing

PLAIN = SAMPLES / "plain.wif"
WEAVE = np.array([[True, False], [False, True]])


def _tile(thickness=0.3, tolerance=None):
    return build_tile_report(WEAVE, [thickness] * 2, [0.5] * 2, [0.3] * 2, [0.5] * 2,
                             TileOptions(tolerance_mm=tolerance))


def test01_tiles_are_built_once_inside_a_block_and_afresh_outside():
    with reusing():
        first, report = _tile()
        again, report_again = _tile()
        assert again is first and report_again.reused and not report.reused
        assert report_again.triangles == report.triangles
        other, other_report = _tile(thickness=0.31)  # another input: a new build
        assert other is not first and not other_report.reused
        finer, _ = _tile(tolerance=0.002)
        assert finer is not other and finer.triangle_count > other.triangle_count
    outside, outside_report = _tile()
    assert outside is not first and not outside_report.reused


def test02_a_fabric_reuses_its_scene_only_for_the_same_optics_and_variant(mi):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with reusing():
            a = prepare_fabric(PLAIN)
            b = prepare_fabric(PLAIN)
            c = prepare_fabric(PLAIN, optics={"warp": {"albedo": 0.5}})
            d = prepare_fabric(PLAIN, optics={"warp": {"albedo": 0.5}})
        e = prepare_fabric(PLAIN)
    assert b.reused and b.scene is a.scene and b.timings["scene"] == 0.0
    assert not c.reused and c.scene is not a.scene
    assert c.tile is a.tile  # the optics do not change the tile: its build was still shared
    assert d.reused and d.scene is c.scene
    assert not e.reused and e.scene is not a.scene
    assert float(np.asarray(c.scene.albedo)[0]) == 0.5 != float(np.asarray(a.scene.albedo)[0])
