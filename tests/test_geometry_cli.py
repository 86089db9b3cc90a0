"""``weave-sim geometry`` and ``tile_from_draft`` on the samples and on real drafts."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from helpers import SAMPLES
from weave.geometry import build_tile_report, draft_tile_inputs, tile_from_draft
from weave.regions import region_draft, weave_regions
from weave.wif import read_wif
from weave_sim.cli.main import main



def test01_cli_writes_the_tile_and_its_picture(tmp_path, capsys):
    ply, png = tmp_path / "tile.ply", tmp_path / "tile.png"
    assert main(["geometry", str(SAMPLES / "plain.wif"), "-o", str(ply), "--preview", str(png)]) == 0
    out = capsys.readouterr().out
    assert "triangles:" in out and "tolerance:" in out and "period" in out and "thickness" in out
    mesh = trimesh.load(ply, process=False)
    assert len(mesh.faces) > 1000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The PLY says which yarn every face belongs to.
    attributes = mesh.metadata["_ply_raw"]["face"]["data"]
    assert set(np.unique(attributes["system"])) == {0, 1}
    assert len(np.unique(attributes["yarn"])) == 4


@pytest.mark.parametrize("argv, message", [
    (["--tolerance", "-1"], "--tolerance must be a positive"),
    (["--warp-cv", "2"], "CV"),
])
def test02_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    ply = tmp_path / "tile.ply"
    assert main(["geometry", str(SAMPLES / "plain.wif"), "-o", str(ply), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not ply.exists()


def test03_uneven_sample_takes_its_private_settings_and_overrides_win():
    draft = read_wif(SAMPLES / "plain_uneven.wif")
    _, options = draft_tile_inputs(draft)
    assert (np.max(options.weft_cv), np.max(options.warp_cv)) == (0.15, 0.0)  # the file's Weft Thickness CV
    even = tile_from_draft(draft, weft_cv=0.0, warp_cv=0.0)
    uneven = tile_from_draft(draft)
    ratio = np.array([u.mesh.volume / e.mesh.volume for u, e in zip(uneven.yarns, even.yarns) if u.system == "weft"])
    # Each pick's own random radius changes its volume by its own factor (mean r^2 over the yarn).
    assert ratio.std() > 0.01


def test04_no_crimp_no_flatten_gives_few_triangles(tmp_path):
    draft = read_wif(SAMPLES / "twill_2x2.wif")
    tile = tile_from_draft(draft, crimp=False, flatten=False)
    assert tile.triangle_count < 2000


def test05_every_sample_builds_a_small_tile():
    """Every sample, a sampler region by region (each region's repeat alone, as it is simulated)."""
    for path in sorted(SAMPLES.glob("*.wif")):
        draft = read_wif(path)
        regions = weave_regions(draft.interlacement())
        for one in [draft] if len(regions) == 1 else [region_draft(draft, r) for r in regions]:
            repeat, options = draft_tile_inputs(one)
            tile, report = build_tile_report(*repeat, options)
            assert report.tolerance_reached_mm <= report.tolerance_mm, one.source
            assert tile.triangle_count <= 100_000, one.source


def test06_weaveit_641_end_draft_geometry_is_its_32_x_32_repeat(shared_data):
    """The 641-end draft builds the tile of its repeat (its time: bench/bench_parse_geometry.py)."""
    draft = read_wif(shared_data / "wif" / "weaveit_multibyte_multitreadled_crlf.wif")
    repeat, options = draft_tile_inputs(draft)
    assert np.shape(repeat.interlacement) == (32, 32)  # not the 641 ends of the whole draft
    tile, report = build_tile_report(*repeat, options)
    assert report.tolerance_reached_mm <= report.tolerance_mm
    assert tile.triangle_count < 2_000_000
