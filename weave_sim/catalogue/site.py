"""The catalogue's static site: ``index.html``, one page per fabric, the files to download.

Layout of ``SITE/``::

    index.html                 a card per fabric; sorting and filtering in the page's own script
    assets/catalogue.css, .js  (copied from the package: nothing is fetched at view time)
    fabrics/<slug>/index.html  the fabric's page: figures, parameter table, downloads
    fabrics/<slug>/...         the stages' files (weave_sim.catalogue.stages); a region's entry of a draft of
                               several regions also its whole cloth textured by region, cloth.png (.exr)
    build.json                 this build: stages computed and taken from the store, seconds
    .store/                    the content-addressed stages (weave_sim.catalogue.store)

Every link is relative, so the site works from ``file://`` and from any static web server.
Each card's data (weave class, cover, hemispherical T at normal incidence, chosen model and
its log₁₀ RMS) is also in its ``data-*`` attributes, which the script sorts and filters by. A
fabric that failed has a card with the stage and the error's line. The pages are written
whole (:func:`weave.atomic.write_text`); a fabric's folder is replaced by one rename.
"""

from __future__ import annotations

import json
import os
import shutil
from html import escape
from importlib import resources
from pathlib import Path

from weave_sim.catalogue.stages import STAGES
from weave_sim.catalogue.store import SUMMARY, weave_sim_version
from weave.atomic import link_or_copy, write_text

#: Files of each stage, in the order the fabric page lists them for download.
DOWNLOADS = ("params.json", "params.R.json", "params.md", "klems.xml", "bsdf.xml", "sweep.csv", "sweep.json",
             "sweep.exr", "info.json", "curtain.exr", "evening.exr", "curtain.mp4", "curtain.webp", "cloth.exr")
#: A region entry's files of its draft's curtain textured by region: name in its folder -> the render's name.
CLOTH_FILES = {"cloth.png": "curtain.png", "cloth.exr": "curtain.exr", "cloth.evening.png": "evening.png"}
#: (file, caption) of the fabric page's figures.
FIGURES = (("drawdown.png", "Draft: threading, tie-up, treadling and the drawdown"),
           ("tile.png", "The yarn-level tile the light is traced through"),
           ("sweep.png", "The simulated OGM-3 sweep"),
           ("fit.png", "The transmission sweep against the fitted model"),
           ("fit.R.png", "The reflection sweep against the fitted model"),
           ("hemispherical.png", "Hemispherical transmittance and reflectance (scattered) by incidence, "
                                 "from the fits"))


def card_data(entry) -> dict:
    """What a fabric's card shows and sorts by (None where a stage did not finish)."""
    def summary(stage):
        result = entry.results.get(stage) or {}
        return result.get("summary") or {} if result.get("ok") else {}

    draft, fit, klems = summary("draft"), summary("fit"), summary("klems")
    t_normal = None
    if "t_scattered_normal" in fit and klems.get("openness") is not None:
        t_normal = min(1.0, fit["t_scattered_normal"] + klems["openness"])  # scattered + straight through
    failure = entry.failure
    return {"slug": entry.slug, "name": draft.get("title") or entry.path.stem, "file": entry.path.name,
            "weave": draft.get("weave"), "cover": draft.get("cover"), "t_normal": t_normal,
            "model": fit.get("model"), "log10_rms": fit.get("log10_rms"), "why": fit.get("why"),
            "repeat": draft.get("repeat"), "status": "failed" if failure else "ok",
            "error": f"{failure['stage']}: {failure['error']}" if failure else None}


def write_site(result, store, settings) -> None:
    """Copy each fabric's finished files into ``SITE/fabrics/<slug>/`` and write the pages."""
    site = Path(result.site)
    (site / "fabrics").mkdir(parents=True, exist_ok=True)
    cards = []
    cloth = _region_cloths(result, store)
    for entry in result.fabrics:
        folder = _publish_fabric(site / "fabrics", entry, store, cloth.get(Path(entry.path), {}))
        data = card_data(entry)
        cards.append(data)
        write_text(folder / "index.html", fabric_page(entry, data, folder, settings))
    assets = site / "assets"
    assets.mkdir(exist_ok=True)
    for name in ("catalogue.css", "catalogue.js"):
        write_text(assets / name, resources.files("weave_sim.catalogue").joinpath("assets", name).read_text())
    write_text(site / "index.html", index_page(cards, settings))
    seconds = {(e.slug, s): r.get("seconds", 0.0) for e in result.fabrics for s, r in e.results.items()}
    log = {"weave_sim": weave_sim_version(), "seconds": round(result.seconds, 2),
           "computed": [[*p, round(seconds[p], 2)] for p in result.computed],
           "cached": [list(p) for p in result.cached],
           "failed": [{"fabric": e.slug, **e.failure} for e in result.failed]}
    write_text(site / "build.json", json.dumps(log, indent=1) + "\n")


def _region_cloths(result, store) -> dict:
    """Region entry's draft -> {name in its folder: file}: the curtain textured by region of the draft it is a
    region of (:func:`weave_sim.catalogue.engine.region_curtains`), as ``cloth.png``, ``cloth.exr`` and, with the
    evening, ``cloth.evening.png``."""
    out = {}
    for group in getattr(result, "region_curtains", []):
        if not group.result.get("ok"):
            continue
        folder = store.folder(group.result["address"])
        files = {name: folder / stored for name, stored in CLOTH_FILES.items() if (folder / stored).is_file()}
        out.update({Path(wif): files for wif in group.wifs})
    return out


def _publish_fabric(root: Path, entry, store, extra: dict | None = None) -> Path:
    """The fabric's folder, rebuilt from the store by one rename (hard links where possible), with the ``extra``
    files (name -> path) beside its stages'."""
    final, scratch = root / entry.slug, root / f".{entry.slug}.new"
    shutil.rmtree(scratch, ignore_errors=True)
    scratch.mkdir()
    for stage in STAGES:
        result = entry.results.get(stage)
        if not (result and result["ok"]):
            continue
        for path in sorted(store.folder(result["address"]).iterdir()):
            if path.name != SUMMARY and path.is_file() and not (scratch / path.name).exists():
                link_or_copy(path, scratch / path.name)  # sweep.csv twice: the fit's is the same file
    for name, path in (extra or {}).items():
        link_or_copy(path, scratch / name)
    old = root / f".{entry.slug}.old"
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        os.rename(final, old)
    os.rename(scratch, final)
    shutil.rmtree(old, ignore_errors=True)
    return final


def _number(value, fmt: str) -> str:
    return "—" if value is None else format(value, fmt)


def _attr(value) -> str:
    return "" if value is None else escape(str(value), quote=True)


def _head(title: str, assets: str) -> str:
    return (f'<!doctype html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">\n<title>{escape(title)}</title>\n'
            f'<link rel="stylesheet" href="{assets}/catalogue.css">\n</head>\n')


def _settings_line(settings) -> str:
    width, height = settings.resolution
    return (f"weave-sim {escape(weave_sim_version())}; sweep at median relative error {settings.rel_error:g}, "
            f"seed {settings.seed}, preset {escape(settings.preset)}, {escape(settings.variant or 'each draft by its colours')}; curtain "
            f"{width}×{height} at {settings.spp} spp, {settings.frames} frames at {settings.fps:g} fps")


def index_page(cards: list, settings) -> str:
    """``index.html``: the cards and the controls that sort and filter them."""
    weaves = sorted({c["weave"] for c in cards if c["weave"]})
    models = sorted({c["model"] for c in cards if c["model"]})

    def options(values):
        return '<option value="">all</option>' + "".join(f'<option value="{_attr(v)}">{escape(v)}</option>'
                                                         for v in values)

    failed = sum(c["status"] == "failed" for c in cards)
    body = [_head("Curtain catalogue", "assets"), "<body>", "<header>", "<h1>Curtain catalogue</h1>",
            f'<p class="meta">{len(cards)} fabrics{f", {failed} failed" if failed else ""}. '
            f"{_settings_line(settings)}. Hover a picture to play its animation.</p>",
            '<form class="controls" onsubmit="return false">',
            '<label>Sort by <select id="sort">'
            '<option value="name">name</option><option value="weave">weave class</option>'
            '<option value="cover">cover (low first)</option><option value="-cover">cover (high first)</option>'
            '<option value="-t">T at normal incidence (high first)</option>'
            '<option value="t">T at normal incidence (low first)</option>'
            '<option value="rms">fit log₁₀ RMS (best first)</option></select></label>',
            f'<label>Weave <select id="weave">{options(weaves)}</select></label>',
            f'<label>Model <select id="model">{options(models)}</select></label>',
            '<label>Find <input id="find" type="search" placeholder="name"></label>',
            '<output id="shown"></output>', "</form>", "</header>", '<main id="cards">']
    for c in cards:
        body.append(_card(c))
    body += ["</main>", '<script src="assets/catalogue.js"></script>', "</body>", "</html>"]
    return "\n".join(body) + "\n"


def _card(c: dict) -> str:
    attrs = " ".join(f'data-{k}="{_attr(v)}"' for k, v in (
        ("name", c["name"]), ("weave", c["weave"]), ("cover", c["cover"]), ("t", c["t_normal"]),
        ("model", c["model"]), ("rms", c["log10_rms"]), ("status", c["status"])))
    page = f'fabrics/{c["slug"]}/index.html'
    if c["status"] == "failed":
        return (f'<article class="card failed" {attrs}>\n<h2><a href="{page}">{escape(c["name"])}</a></h2>\n'
                f'<p class="file">{escape(c["file"])}</p>\n<p class="error">failed at {escape(c["error"])}</p>\n'
                "</article>")
    still, animation = f'fabrics/{c["slug"]}/curtain.png', f'fabrics/{c["slug"]}/curtain.webp'
    return (f'<article class="card" {attrs}>\n'
            f'<a href="{page}"><img class="thumb" src="{still}" data-animation="{animation}" '
            f'alt="{_attr(c["name"])}: curtain render" loading="lazy"></a>\n'
            f'<h2><a href="{page}">{escape(c["name"])}</a></h2>\n<dl>'
            f'<dt>weave</dt><dd>{escape(c["weave"] or "—")}</dd>'
            f'<dt>cover</dt><dd>{_number(c["cover"], ".3f")}</dd>'
            f'<dt>T at 0°</dt><dd>{_number(c["t_normal"], ".3f")}</dd>'
            f'<dt>model</dt><dd>{escape(c["model"] or "—")}</dd>'
            f'<dt>log₁₀ RMS</dt><dd>{_number(c["log10_rms"], ".3f")}</dd></dl>\n</article>')


def fabric_page(entry, c: dict, folder: Path, settings) -> str:
    """A fabric's page: the curtain, the figures, the parameter table and the downloads."""
    body = [_head(c["name"], "../../assets"), "<body>", '<p class="back"><a href="../../index.html">← catalogue</a></p>',
            f'<h1>{escape(c["name"])}</h1>', f'<p class="meta">{escape(c["file"])}; {_settings_line(settings)}</p>']
    if c["status"] == "failed":
        body.append(f'<p class="error">failed at {escape(c["error"])}</p>')
    if (folder / "curtain.png").exists():
        video = ""
        if (folder / "curtain.mp4").exists():
            video = ('<video controls loop muted playsinline preload="metadata" poster="curtain.png">'
                     '<source src="curtain.mp4" type="video/mp4">'
                     '<img src="curtain.webp" alt="the curtain animated"></video>')
        evening = ""
        if (folder / "evening.png").exists():
            evening = ('<figure><img src="evening.png" alt="the curtain in the evening, lit from the room">'
                       '<figcaption>Evening: a lamp and the ceiling light the room side (the reflection fit)'
                       '</figcaption></figure>')
        body.append(f'<section class="curtain"><figure><img src="curtain.png" alt="the curtain in a room, lit by '
                    f'the sun through the window"><figcaption>Day: the sun through the curtain (fitted BSSTDF)'
                    f'</figcaption></figure>{evening}'
                    f'{f"<figure>{video}<figcaption>Animated: the curtain sways, the sun moves</figcaption></figure>" if video else ""}'
                    "</section>")
    if (folder / "cloth.png").exists():
        evening = ('<figure><img src="cloth.evening.png" alt="the whole cloth in the evening"><figcaption>'
                   "The whole cloth in the evening</figcaption></figure>") if (folder / "cloth.evening.png").exists() \
            else ""
        body.append('<section class="curtain"><figure><img src="cloth.png" alt="the curtain of the whole draft, '
                    'textured by region"><figcaption>The whole draft this region is part of: the curtain textured '
                    "by region, each weave region's fitted BSSTDF where the draft has it (not this region's fit "
                    f"alone)</figcaption></figure>{evening}</section>")
    if (folder / "params.json").exists():
        from fit.export import export_text, load_records

        body += ["<h2>Fitted model</h2>",
                 f'<p>Chosen: <b>{escape(c["model"] or "")}</b>; {escape(c["why"] or "")}</p>',
                 export_text(load_records([folder / f for f in ("params.json", "params.R.json")
                                           if (folder / f).exists()]), "html")]
        if c["t_normal"] is not None:
            body.append(f"<p>Hemispherical transmittance at normal incidence {c['t_normal']:.3f} (scattered and "
                        "straight-through).</p>")
    figures = [(f, cap) for f, cap in FIGURES if (folder / f).exists()]
    if figures:
        body.append('<section class="figures">' + "".join(
            f'<figure><img src="{f}" alt="{escape(cap)}"><figcaption>{escape(cap)}</figcaption></figure>'
            for f, cap in figures) + "</section>")
    notes = sorted({w for r in entry.results.values() if r.get("ok") for w in r["summary"].get("warnings", [])})
    if notes:
        body += ["<h2>Notes</h2>", "<ul>" + "".join(f"<li>{escape(n)}</li>" for n in notes) + "</ul>"]
    files = [f for f in DOWNLOADS if (folder / f).exists()]
    if files:
        body += ["<h2>Downloads</h2>", '<ul class="downloads">' + "".join(
            f'<li><a href="{f}" download>{f}</a> ({_size((folder / f).stat().st_size)})</li>' for f in files) + "</ul>"]
    body += ["</body>", "</html>"]
    return "\n".join(body) + "\n"


def _size(n: int) -> str:
    return f"{n / 2**20:.1f} MB" if n >= 2**20 else f"{n / 2**10:.0f} kB"
