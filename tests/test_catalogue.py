"""The curtain catalogue: Dask LocalCluster, content-addressed stages, the static site.

One LocalCluster of 2 worker processes serves the module. A 3-fabric catalogue with one of them
listed twice and a malformed draft among them is built undisturbed (site A) and again with a worker killed while it runs a
sweep (site B): B completes, byte for byte A (but for the run times in the JSON records); a rerun of A computes nothing; the malformed draft
is reported and the others complete. The site is then opened in headless Chromium. Small
settings (sweep error 0.25, the two-lobe model instead of the auto choice, 64 × 48 renders at 2 spp,
2 frames) keep it to a few minutes:
what is tested is the engine and the pages, not the numbers (tested elsewhere). These are the
validate tier (make validate); the fast tier runs the command on a malformed draft (planned,
reported and paged without a cluster), the draft, tile and render stages in-process, and checks
the options and slugs.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from weave_sim.catalogue import Settings, build_catalogue
from weave_sim.catalogue.engine import slugs
from weave_sim.catalogue.site import card_data
from weave_sim.cli.main import main

REPO = Path(__file__).resolve().parents[1]
SAMPLES = [REPO / "wif_samples" / n for n in ("plain.wif", "twill_2x2.wif", "basket_2x2.wif")]
MALFORMED = REPO.parent / "shared" / "data" / "wif" / "malformed_missing_treadling.wif"
SETTINGS = Settings(rel_error=0.25, model="two-lobe", resolution=(64, 48), spp=2, frames=2, fps=4.0)


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.CRITICAL) as local, Client(local) as client:
        yield local, client


@pytest.fixture(scope="module")
def fabrics(tmp_path_factory):
    """The three samples, the first again from another folder, and a malformed draft (copied, so
    that their paths are the test's own)."""
    folder = tmp_path_factory.mktemp("drafts")
    (folder / "again").mkdir()
    paths = []
    for source, target in [*((s, folder / s.name) for s in SAMPLES), (SAMPLES[0], folder / "again" / SAMPLES[0].name),
                           *([(MALFORMED, folder / MALFORMED.name)] if MALFORMED.exists() else [])]:
        target.write_bytes(source.read_bytes())
        paths.append(target)
    return paths


@pytest.fixture(scope="module")
def site_a(cluster, fabrics, tmp_path_factory):
    site = tmp_path_factory.mktemp("site_a")
    result = build_catalogue(fabrics, site, settings=SETTINGS, scheduler=cluster[0].scheduler_address,
                             progress=False)
    return site, result


#: What a rerun may change: how long things took (the sweep sidecar's ``timings``, the fit's ``fit.seconds``).
TIMING_KEYS = {"timings", "seconds"}


def _without_timings(doc):
    if isinstance(doc, dict):
        return {k: _without_timings(v) for k, v in doc.items() if k not in TIMING_KEYS}
    return [_without_timings(v) for v in doc] if isinstance(doc, list) else doc


def site_digest(site: Path) -> dict:
    """sha256 of every file of the site but the build log and the store; JSON files without their timings."""
    digest = {}
    for p in sorted(site.rglob("*")):
        if p.is_file() and ".store" not in p.parts and p.name != "build.json":
            data = p.read_bytes()
            if p.suffix == ".json":
                data = json.dumps(_without_timings(json.loads(data)), sort_keys=True).encode()
            digest[str(p.relative_to(site))] = hashlib.sha256(data).hexdigest()
    return digest


@pytest.mark.validate
def test_three_fabrics_complete_and_the_malformed_one_is_reported(site_a, fabrics):
    site, result = site_a
    complete = [f for f in result.fabrics if f.failure is None]
    assert [f.path.name for f in complete] == [p.name for p in SAMPLES] + [SAMPLES[0].name]
    assert complete[-1].slug == "plain-2" and complete[-1].addresses == complete[0].addresses
    assert len([p for p in (site / ".store").iterdir() if p.name != ".tmp"]) == 3 * 6  # the duplicate's ran once
    for entry in complete:
        folder = site / "fabrics" / entry.slug
        for name in ("info.json", "drawdown.png", "tile.png", "sweep.csv", "sweep.png", "params.json", "fit.png",
                     "params.md", "klems.xml", "bsdf.xml", "curtain.png", "curtain.mp4", "curtain.webp",
                     "curtain.exr", "curtain.noisy.exr", "params.R.json", "fit.R.png", "hemispherical.png",
                     "evening.png", "evening.exr"):
            assert (folder / name).stat().st_size > 0, (entry.slug, name)
        page = (folder / "index.html").read_text()
        for shown in ('src="curtain.png"', 'src="evening.png"', 'src="curtain.mp4"', 'src="drawdown.png"',
                      'src="hemispherical.png"', 'href="klems.xml"', 'href="params.json"', 'href="params.R.json"',
                      'href="bsdf.xml"'):
            assert shown in page, (entry.slug, shown)
        card = card_data(entry)
        assert 0 < card["t_normal"] < 1 and 0 < card["cover"] <= 1 and card["model"], card
        assert '<string name="transmission" value="params.json"/>' in (folder / "bsdf.xml").read_text()
    if MALFORMED.exists():
        (bad,) = result.failed
        assert bad.path.name == MALFORMED.name and bad.failure["stage"] == "draft" and bad.failure["input_error"]
        assert result.exit_status() == 2
        index = (site / "index.html").read_text()
        assert 'class="card failed"' in index and "[TREADLING] or [LIFTPLAN]" in index
    assert not list((site / ".store").glob(".tmp/*")), "scratch folders left behind"


@pytest.mark.validate
def test_rerun_computes_nothing_and_changes_nothing(site_a, fabrics):
    site, first = site_a
    before = site_digest(site)
    again = build_catalogue(fabrics, site, settings=SETTINGS, progress=False)  # no cluster given: none needed
    assert again.computed == [] and len(again.cached) == len(first.computed) + len(first.cached)
    assert site_digest(site) == before
    log = json.loads((site / "build.json").read_text())
    assert log["computed"] == [] and len(log["cached"]) == len(again.cached)


@pytest.mark.validate
def test_a_killed_worker_changes_nothing(cluster, fabrics, site_a, tmp_path):
    """Kill the worker running the first sweep; the scheduler reruns it elsewhere, the site equals A's."""
    local, client = cluster
    site_b = tmp_path / "site_b"
    killed, outcome = {}, {}

    def build():
        outcome["result"] = build_catalogue(fabrics, site_b, settings=SETTINGS,
                                            scheduler=local.scheduler_address, progress=False)

    thread = threading.Thread(target=build)
    thread.start()
    deadline = time.monotonic() + 300
    while not killed and thread.is_alive() and time.monotonic() < deadline:
        for worker, keys in client.processing().items():
            if any(str(k).startswith("sweep-") for k in keys):
                pids = client.run(os.getpid, workers=[worker])
                os.kill(pids[worker], signal.SIGKILL)
                killed[worker] = keys
                break
        time.sleep(0.1)
    thread.join(timeout=600)
    assert killed, "no sweep was seen running: nothing was killed"
    result = outcome["result"]
    assert [f.path.name for f in result.failed] == ([MALFORMED.name] if MALFORMED.exists() else [])
    assert site_digest(site_b) == site_digest(site_a[0])
    stages = [p.name for p in (site_b / ".store").iterdir() if p.name != ".tmp"]
    assert len(stages) == len({a for f in result.fabrics for a in f.addresses.values()}) == 3 * 6
    assert not list((site_b / ".store").glob(".tmp/*"))


@pytest.mark.validate
def test_site_opens_in_chromium_sorts_and_filters(site_a):
    from browser import broken_media, browser_page

    site, result = site_a
    complete = [e for e in result.fabrics if e.failure is None]
    with browser_page() as page:
        page.goto((site / "index.html").as_uri())
        page.wait_for_load_state("load")
        assert broken_media(page) == []
        cards = page.locator("#cards .card")
        assert cards.count() == len(result.fabrics)

        def order(attribute="data-name"):
            return [cards.nth(i).get_attribute(attribute) for i in range(cards.count()) if cards.nth(i).is_visible()]

        page.select_option("#sort", "-t")
        t = order("data-t")
        assert all(v == "" for v in t[len(complete):])  # the failed card last
        assert [float(v) for v in t[:len(complete)]] == sorted((card_data(e)["t_normal"] for e in complete),
                                                              reverse=True)
        page.select_option("#sort", "cover")
        assert [float(v) for v in order("data-cover")[:len(complete)]] == sorted(card_data(e)["cover"]
                                                                                for e in complete)
        weave = card_data(complete[0])["weave"]
        page.select_option("#weave", weave)
        assert set(order()) == {card_data(e)["name"] for e in complete if card_data(e)["weave"] == weave}
        page.select_option("#weave", "")
        page.fill("#find", "twill")
        assert order() == [card_data(e)["name"] for e in complete if "twill" in card_data(e)["name"].lower()]
        page.fill("#find", "")
        assert len(order()) == len(result.fabrics)
        thumb = page.locator("img.thumb").first
        thumb.hover()
        assert thumb.get_attribute("src").endswith("curtain.webp")  # the animation plays on hover
        assert page.problems == []
        for entry in complete:
            page.goto((site / "fabrics" / entry.slug / "index.html").as_uri())
            page.wait_for_load_state("load")
            assert broken_media(page) == [], entry.slug
            assert page.locator("table.params").count() == 1
            for link in page.locator("a[download]").all():
                assert (site / "fabrics" / entry.slug / link.get_attribute("href")).is_file()
        assert page.problems == []


def test_the_draft_tile_and_render_stages_run_as_a_worker_runs_them(mi, tmp_path):
    """:func:`weave_sim.catalogue.stages.run_stage` in this process, as a worker calls it: the draft's
    info and drawdown, the tile's picture, and the curtain of a fit folder (a known two-lobe fit,
    tests/render_models.py) at 16 × 12, 1 spp, one frame: every file the summary names, written and
    lit (the sweep, fit and Klems stages are the pipeline's, tests/test_pipeline.py)."""
    import shutil

    import numpy as np
    from PIL import Image

    from render_models import write_params
    from sim.variant import set_variant
    from weave_sim.catalogue.stages import run_stage

    settings = Settings(resolution=(16, 12), spp=1, frames=1).resolved()
    draft = run_stage("draft", SAMPLES[0], tmp_path / "draft", {}, settings)
    assert draft["weave"] == "plain" and {p.name for p in (tmp_path / "draft").iterdir()} == {"info.json",
                                                                                            "drawdown.png"}
    tile = run_stage("tile", SAMPLES[0], tmp_path / "tile", {}, settings)
    assert tile["triangles"] > 0 and (tmp_path / "tile" / "tile.png").stat().st_size > 0
    fit = tmp_path / "fit"
    fit.mkdir()
    shutil.move(write_params(fit, "two-lobe"), fit / "params.json")
    previous = mi.variant()
    try:
        render = run_stage("render", SAMPLES[0], tmp_path / "render", {"fit": fit}, settings)
    finally:
        set_variant(previous)  # the render ran in the RGB variant
    assert render["files"] == sorted(p.name for p in (tmp_path / "render").iterdir())
    curtain = np.asarray(Image.open(tmp_path / "render" / "curtain.png"))
    assert curtain.shape == (12, 16, 3) and curtain.max() > 0


def test_slugs_are_unique_file_names():

    assert slugs(["a/Plain Weave.wif", "b/plain weave.wif", "c/twill.wif"]) == ["plain-weave", "plain-weave-2",
                                                                                 "twill"]


def test_cli_a_malformed_draft_is_a_failed_card_without_a_cluster(shared_data, tmp_path, capsys):
    """``weave-sim catalogue`` of a draft that cannot be read: exit 2, one line naming the file and its
    section; a site whose index shows the failed card and build log the failure, and nothing traced
    (no stage to run: no cluster is started)."""
    site = tmp_path / "site"
    assert main(["catalogue", str(MALFORMED), "-o", str(site), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and MALFORMED.name in err[0] and "[TREADLING] or [LIFTPLAN]" in err[0], err
    index = (site / "index.html").read_text()
    assert index.count('class="card failed"') == 1 and "[TREADLING] or [LIFTPLAN]" in index
    log = json.loads((site / "build.json").read_text())
    assert log["computed"] == log["cached"] == [] and [f["stage"] for f in log["failed"]] == ["draft"]
    assert (site / "fabrics" / slugs([MALFORMED.name])[0] / "index.html").is_file()
    assert not [p for p in (site / ".store").iterdir() if p.name != ".tmp"]


def test_cli_bad_options_one_line(tmp_path, capsys):
    assert main(["catalogue", "-o", str(tmp_path / "s")]) == 2
    assert "no drafts given" in capsys.readouterr().err
    assert main(["catalogue", str(SAMPLES[0]), "-o", str(tmp_path / "s"), "--frames", "0"]) == 2
    assert main(["catalogue", "--from", str(tmp_path / "missing.txt"), "-o", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "--frames 0" in err[0] and "missing.txt" in err[1]
    assert not (tmp_path / "s").exists()
