"""Drafts of several weaves: refused at once where their tile cannot fit, or simulated region by region.

The sampler (wif_samples/sampler_twill_plain.wif, 364 × 171: a plain and a 2/2 twill region) is over the
default 4 GB budget as one repeat; ``--region NAME|all`` simulates each region on its own small repeat.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import SAMPLES
from sim.budget import ESTIMATE_MARGIN, check_draft
from weave.errors import InputError
from weave.geometry import draft_tile_inputs, predict_tile_triangles
from weave.regions import region_draft, select_regions, weave_regions
from weave.wif import read_wif
from weave.wif_writer import write_wif
from weave_sim.cli.main import main

SAMPLER = SAMPLES / "sampler_twill_plain.wif"
OFFERED = "2 weave regions: A plain 2 × 2, B twill 2/2 Z 4 × 4: --region A|B|all"


@pytest.fixture()
def no_tile(monkeypatch):
    """Building a tile or a scene fails the test: a refusal must come before either."""
    import sim.scene
    import weave.geometry
    import weave_sim.cli.cmd_geometry

    def fail(*args, **kwargs):
        raise AssertionError("a tile was built before the memory budget was checked")

    for module, name in ((weave.geometry, "build_tile_report"), (weave.geometry, "build_tile"),
                         (weave_sim.cli.cmd_geometry, "build_tile_report"), (sim.scene, "build_scene")):
        monkeypatch.setattr(module, name, fail)


@pytest.mark.parametrize("command, output", [
    (["run"], "out"), (["simulate"], "sweep.csv"), (["geometry"], "tile.ply"),
])
def test_over_the_budget_is_refused_before_any_output(tmp_path, capsys, no_tile, command, output):
    target = tmp_path / output
    assert main([*command, str(SAMPLER), "-o", str(target)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "364 × 171" in err and "M triangles" in err and "--max-memory-gb" in err and OFFERED in err
    assert not target.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.validate
def test_the_estimate_is_the_repeat_s_own_prediction_within_its_margin():
    """The region-by-region estimate against the prediction of the whole 364 × 171 repeat (no mesh either way)."""
    draft = read_wif(SAMPLER)
    estimate = check_draft(draft, 64)
    repeat, options = draft_tile_inputs(draft)
    whole = predict_tile_triangles(*repeat, options)
    assert whole / ESTIMATE_MARGIN < estimate < whole * ESTIMATE_MARGIN


def test_a_draft_of_one_weave_is_estimated_as_it_stands():
    draft = read_wif(SAMPLES / "twill_2x2.wif")
    assert len(weave_regions(draft.interlacement())) == 1
    repeat, options = draft_tile_inputs(draft)
    assert check_draft(draft) == predict_tile_triangles(*repeat, options)


@pytest.mark.parametrize("command, output", [(["run"], "out"), (["simulate"], "sweep.csv")])
def test_an_unknown_region_is_one_line_listing_the_regions(tmp_path, capsys, no_tile, command, output):
    target = tmp_path / output
    assert main([*command, str(SAMPLER), "-o", str(target), "--region", "C"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no weave region 'C'" in err and OFFERED in err
    assert list(tmp_path.iterdir()) == []


def test_select_regions():
    draft = read_wif(SAMPLER)
    assert [r.name for r in select_regions(draft, "all")] == ["A", "B"]
    assert [r.weave for r in select_regions(draft, "B")] == ["twill 2/2 Z"]
    with pytest.raises(InputError, match="--region A\\|B\\|all"):
        select_regions(draft, "a")


def test_each_region_s_sweep_is_that_of_its_repeat_alone(tmp_path, capsys, mi):
    """simulate --region all against the region's repeat saved as a WIF and simulated with the same seed:
    the same bytes (CSV and EXR)."""
    common = ["--photons", "1024", "--seed", "5", "--no-progress"]
    assert main(["simulate", str(SAMPLER), "-o", str(tmp_path / "sweep.csv"), "--region", "all", *common]) == 0
    out = capsys.readouterr().out
    draft = read_wif(SAMPLER)
    for region in weave_regions(draft.interlacement()):
        assert f"region {region.name}: {region.weave} {region.size[0]} × {region.size[1]}, " \
               f"{region.fraction:.1%} of the cloth" in out
        alone = tmp_path / f"alone_{region.name}.wif"
        alone.write_text(write_wif(region_draft(draft, region)))
        csv = tmp_path / f"alone_{region.name}.csv"
        assert main(["simulate", str(alone), "-o", str(csv), *common]) == 0
        for suffix in (".csv", ".exr"):
            got = (tmp_path / f"sweep.{region.name}{suffix}").read_bytes()
            assert got == csv.with_suffix(suffix).read_bytes(), (region.name, suffix)


def test_run_region_all_runs_each_region_s_repeat_in_its_folder(tmp_path, monkeypatch, capsys):
    """The run's plumbing (each region's own run stood in for: the pipeline on a draft is tested elsewhere):
    region.wif is the region's repeat, every region its folder, regions.json their shares."""
    import weave_sim.pipeline.runner as runner

    runs = []

    def stand_in(fabric, out_dir, *, settings, before=None, after=None, region_start=None):
        runs.append((fabric, out_dir, settings))
        return runner.PipelineResult(out_dir, {})

    outer = runner.run_pipeline
    monkeypatch.setattr(runner, "run_pipeline", stand_in)  # the regions' own runs, called by the outer one
    out = tmp_path / "out"
    from weave_sim.pipeline import PipelineSettings

    done = outer(SAMPLER, out, settings=PipelineSettings(region="all", rel_error=0.1))
    draft = read_wif(SAMPLER)
    regions = weave_regions(draft.interlacement())
    assert [name for name in done.regions] == [r.name for r in regions]
    summary = json.loads((out / "regions.json").read_text())
    assert [r["name"] for r in summary["regions"]] == ["A", "B"]
    assert sum(r["fraction"] for r in summary["regions"]) == pytest.approx(1.0, abs=1e-12)
    for region, (fabric, folder, settings) in zip(regions, runs):
        assert folder == out / "regions" / region.name and fabric == folder / "region.wif"
        assert settings.region is None and settings.rel_error == 0.1
        alone = read_wif(fabric)
        np.testing.assert_array_equal(alone.interlacement(), region.repeat)


def test_the_catalogue_s_region_entries(tmp_path):
    """Settings(region=...): each draft's regions as WIFs of their repeats alone, the same bytes every time; a
    draft without the region named is refused before anything is written."""
    from weave_sim.catalogue.engine import region_fabrics

    plain = SAMPLES / "plain.wif"
    paths = region_fabrics([SAMPLER, plain], "all", tmp_path / "r")
    assert [p.name for p in paths] == ["sampler_twill_plain.A.wif", "sampler_twill_plain.B.wif", "plain.A.wif"]
    first = [p.read_bytes() for p in paths]
    assert [p.read_bytes() for p in region_fabrics([SAMPLER, plain], "all", tmp_path / "r")] == first
    for path, region in zip(paths, weave_regions(read_wif(SAMPLER).interlacement())):
        np.testing.assert_array_equal(read_wif(path).interlacement(), region.repeat)
    with pytest.raises(InputError, match="no weave region 'B'"):
        region_fabrics([SAMPLER, plain], "B", tmp_path / "r2")
    assert not (tmp_path / "r2").exists()


def test_run_s_stages_check_a_draft_once(monkeypatch):
    """Inside weave.last_build.reusing (run's stages) the check of the same draft is predicted once."""
    import weave.geometry
    from weave.last_build import reusing

    draft = read_wif(SAMPLES / "twill_2x2.wif")
    calls = []
    predict = weave.geometry.predict_tile_triangles
    monkeypatch.setattr(weave.geometry, "predict_tile_triangles", lambda *a: calls.append(1) or predict(*a))
    with reusing():
        first = check_draft(draft)
        assert check_draft(draft) == first and len(calls) == 1
    check_draft(draft)
    assert len(calls) == 2  # outside the block nothing is kept


def test_catalogue_an_unknown_region_is_refused_before_the_site(tmp_path, capsys):
    site = tmp_path / "site"
    assert main(["catalogue", str(SAMPLER), "-o", str(site), "--region", "C", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no weave region 'C'" in err and OFFERED in err
    assert not site.exists()
