"""The curtain textured by region from a ``run --region all`` folder: ``render DIR/regions.json``, ``run``'s render
of it, and a folder that does not match its draft (one line, exit 2).

The folder is written here as that run writes it (regions.json, each region's region.wif and params.json), with
fits of the render tests' models in place of the regions' sweeps, whose runs are tested in test_region_runs.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from render_models import write_params
from test_render_regions import DARK, LIGHT, _big_blocks
from weave.regions import region_draft, weave_regions
from weave.wif import read_wif
from weave.wif_writer import write_wif
from weave_sim.cli.main import main


def _run_folder(tmp_path, reflection=False):
    """A ``run --region all`` folder of the two-block draft (a dark twill and a light plain region); its
    regions.json."""
    draft = _big_blocks()
    wif = tmp_path / "blocks.wif"
    wif.write_text(write_wif(draft))
    draft = read_wif(wif)
    out = tmp_path / "out"
    summary = []
    for region, values in zip(weave_regions(draft.interlacement()), (DARK, LIGHT)):
        folder = out / "regions" / region.name
        folder.mkdir(parents=True)
        (folder / "region.wif").write_text(write_wif(region_draft(draft, region)))
        os.replace(write_params(folder, "two-lobe", values, name="fit"), folder / "params.json")
        if reflection:
            os.replace(write_params(folder, "reflect-lobe", name="fit"), folder / "params.R.json")
        summary.append({"name": region.name, "weave": region.weave, "repeat": list(region.size),
                        "fraction": region.fraction, "cells": [list(map(list, c)) for c in region.cells],
                        "folder": f"regions/{region.name}"})
    regions = out / "regions.json"
    regions.write_text(json.dumps({"fabric": wif.name, "file": "../blocks.wif", "regions": summary}))
    return regions


def test01_render_regions_json(tmp_path, capsys):
    """``render DIR/regions.json`` draws each region's fit: its PNG and EXR written, and brighter than the curtain
    all of the dark region's fit with the same seed (test_render_regions checks each region's pixels)."""
    regions = _run_folder(tmp_path)
    out = tmp_path / "c.png"
    common = ["--resolution", "24x16", "--spp", "2", "--no-denoise", "--no-progress"]
    assert main(["render", str(regions), "-o", str(out), *common]) == 0
    assert "textured by region: A" in capsys.readouterr().out
    assert out.is_file() and out.with_suffix(".exr").is_file()
    dark = tmp_path / "dark.png"
    assert main(["render", str(regions.parent / "regions" / "A" / "params.json"), "-o", str(dark), *common,
                 "--ballistic", "none"]) == 0
    from PIL import Image

    assert np.asarray(Image.open(out), dtype=float).mean() > np.asarray(Image.open(dark), dtype=float).mean()


def test02_a_folder_not_of_its_draft_is_one_line(tmp_path, capsys):
    """regions.json naming a draft of other regions, a region without its fit, and the evening without
    reflection fits: exit 2, one line naming the file, no image."""
    regions = _run_folder(tmp_path)
    out = tmp_path / "c.png"
    common = ["-o", str(out), "--resolution", "16x12", "--spp", "1", "--no-denoise"]
    assert main(["render", str(regions), "--lighting", "evening", *common]) == 2
    assert "reflection" in capsys.readouterr().err
    plain = tmp_path / "plain.wif"
    from helpers import SAMPLES

    plain.write_bytes((SAMPLES / "plain.wif").read_bytes())
    assert main(["render", str(regions), "--fabric", str(plain), *common]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "regions.json" in err[0] and "not those listed" in err[0]
    (regions.parent / "regions" / "B" / "params.json").unlink()
    assert main(["render", str(regions), *common]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "region B has no transmission fit" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("region, renders", [("all", True), ("A", False)])
def test03_run_region_all_ends_with_the_curtain_textured_by_region(tmp_path, monkeypatch, capsys, region, renders):
    """``run --region all`` renders ``DIR/curtain.png`` from its regions.json (the regions' runs stood in for, and
    the render: its options checked); ``--region A`` does not."""
    import weave_sim.pipeline.runner as runner
    import weave_sim.render.stage as stage

    def stand_in(fabric, out_dir, *, settings, before=None, after=None, region_start=None):
        return runner.PipelineResult(out_dir, {})

    calls = []

    def render_stand_in(regions_json, folder, options, fabric=None):
        calls.append((regions_json, folder, options))
        return stage.StageResult({}, {"files": ["curtain.png"]}, None)

    monkeypatch.setattr(runner, "run_pipeline", stand_in)  # the regions' own runs, called by the outer one
    monkeypatch.setattr(stage, "regions_render_stage", render_stand_in)
    from helpers import SAMPLES

    out = tmp_path / "out"
    assert main(["run", str(SAMPLES / "sampler_twill_plain.wif"), "-o", str(out), "--region", region,
                 "--seed", "3", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    if not renders:
        assert calls == [] and "[render]" not in printed
        return
    (regions_json, folder, options), = calls
    assert regions_json == out / "regions.json" and folder == out
    assert options.seed == 3 and options.frames == 1 and "textured by region" in printed
    doc = json.loads(regions_json.read_text())
    assert (out / doc["file"]).resolve() == (SAMPLES / "sampler_twill_plain.wif").resolve()
    assert np.isclose(sum(r["fraction"] for r in doc["regions"]), 1.0)


def test04_the_catalogue_s_cloth_textured_by_region(tmp_path, monkeypatch):
    """A ``region="all"`` catalogue: the draft of two regions gets its curtain textured by region from its region
    entries' fits (in the store, addressed by them: a second build renders nothing), and each region's page shows
    it as cloth.png; a region whose fit failed leaves it out, saying so."""
    import weave_sim.render.stage as stage
    from weave_sim.catalogue.engine import CatalogueResult, FabricEntry, region_curtains, region_fabrics, region_groups
    from weave_sim.catalogue.site import _publish_fabric, _region_cloths
    from weave_sim.catalogue.stages import Settings
    from weave_sim.catalogue.store import Store

    wif = tmp_path / "blocks.wif"
    wif.write_text(write_wif(_big_blocks()))
    store = Store(tmp_path / "site" / ".store")
    groups = region_groups([wif, tmp_path / "missing.wif"], store.root / "regions")
    assert len(groups) == 1 and region_fabrics([wif], "all", store.root / "regions") == groups[0].wifs
    entries = []
    for k, (path, values) in enumerate(zip(groups[0].wifs, (DARK, LIGHT))):
        address = f"{k:064x}"
        store.folder(address).mkdir(parents=True)
        os.replace(write_params(store.folder(address), "two-lobe", values, name="fit"),
                   store.folder(address) / "params.json")
        entries.append(FabricEntry(path, f"r{k}", results={"fit": {"ok": True, "address": address, "summary": {}}}))
    settings = Settings(resolution=(16, 12), spp=1, side="T").resolved()
    (group,) = region_curtains(groups, entries, store, settings)
    assert group.result["ok"] and "curtain.png" in group.result["files"]
    assert (store.folder(group.result["address"]) / "curtain.png").is_file()
    monkeypatch.setattr(stage, "regions_render_stage", lambda *a, **k: pytest.fail("rendered again"))
    assert region_curtains(groups, entries, store, settings)[0].result == group.result
    result = CatalogueResult(site=tmp_path / "site", fabrics=entries, computed=[], cached=[], seconds=0.0,
                             region_curtains=groups)
    (tmp_path / "site" / "fabrics").mkdir()
    cloths = _region_cloths(result, store)
    assert set(cloths) == set(groups[0].wifs)
    folder = _publish_fabric(tmp_path / "site" / "fabrics", entries[1], store, cloths[groups[0].wifs[1]])
    assert (folder / "cloth.png").read_bytes() == (store.folder(group.result["address"]) / "curtain.png").read_bytes()
    from weave_sim.catalogue.site import card_data, fabric_page

    assert "textured by region" in fabric_page(entries[1], card_data(entries[1]), folder, settings)
    entries[0].results["fit"] = {"ok": False, "stage": "fit", "error": "boom"}
    assert region_curtains(groups, entries, store, settings)[0].result == {"ok": False,
                                                                           "error": "a region's fit did not finish"}


def test05_the_render_line_run_prints_does_the_same(tmp_path):
    """``render DIR/regions.json`` (day, and ``--lighting evening``) writes the bytes of run's render stage
    (:func:`weave_sim.render.stage.regions_render_stage`: the day through the transmission fits, the evening with
    the reflection fits too)."""
    from weave_sim.render.render_scene import RenderOptions
    from weave_sim.render.stage import regions_render_stage

    regions = _run_folder(tmp_path, reflection=True)
    staged = tmp_path / "stage"
    done = regions_render_stage(regions, staged, RenderOptions(resolution=(24, 16), spp=2, denoise=False))
    assert done.summary["files"] == ["curtain.exr", "curtain.png", "evening.exr", "evening.png"]
    common = ["--resolution", "24x16", "--spp", "2", "--no-denoise", "--no-progress"]
    for name, lighting in (("curtain.png", "day"), ("evening.png", "evening")):
        out = tmp_path / name
        assert main(["render", str(regions), "-o", str(out), "--lighting", lighting, *common]) == 0
        assert out.read_bytes() == (staged / name).read_bytes(), name
