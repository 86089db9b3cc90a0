"""The built catalogue shows the drafts' colours: the day stills of its fabric pages, as Chromium shows them.

A catalogue of two coloured samples (gingham: red and white; satin_colour: a burgundy warp over a gold
weft) and the white plain weave is built at the smallest settings that still run every stage as a
catalogue does (sweep error 0.25, the two-lobe model, transmission only, 64 × 48 stills at 4 spp,
denoised, no animation: about a minute on 2 cores). The site is served over HTTP on 127.0.0.1 and
each fabric page opened in headless Chromium (tests/browser.py); the page's ``curtain.png`` is read
back through a canvas, so what is checked is what a customer's browser shows.

The cloth region of a still: the pixels whose 4 × 4 sub-pixel rays all hit the curtain mesh
(:func:`cloth_pixels`, the scene's own camera and curtain, nothing else loaded); edge pixels, half
wall, are left out. Its mean colour: the pixels' sRGB values linearised, averaged in linear light,
then CIELAB under D65 (:func:`sim.colour.linear_to_lab`); differences are ΔE*ab (CIE 1976, the
Euclidean distance in L*a*b*: the formula by which :data:`sim.variant.SAME_COLOUR_DELTA_E` says
two thread colours differ).

Checks (:func:`colour_problems`):

1. Where two drafts' mean face colours differ by ΔE*ab ≥ 10, their stills' cloth colours do too.
2. Each still's cloth colour is near its draft's mean face colour (the drawdown's colours averaged
   in linear light) once what the render does to colour that is not the cloth's is taken out:
   the light's colour (the bluish sky and the white sun, the room's walls), by adapting every still
   to the white sample's (von Kries: per channel, the plain weave's still times the ratio that makes
   its cloth colour its own face colour), and the exposure and the cloth's transmittance, by
   scaling the colour to the face colour's luminance Y (lightness is not colour here: a back-lit
   curtain is as bright as the sun makes it). Then within :data:`FACE_DELTA_E` of its own face
   colour, and nearer to it than to the other drafts'.

:data:`FACE_DELTA_E` is what remains, stated: (a) a thin cloth's transmitted colour is not the
thick-layer reflectance a draft's colour names (:mod:`sim.colour`): the fits' channel scales at
this sweep error, Y-matched, lie 8.9 (gingham) and 5.2 (satin) from the face colours; (b) light
that does not take the yarn's colour reaches the camera: straight through the open area (gingham
12.2 %, satin 5.5 %) and in channels the PNG's tone mapping clips at 1 (8 % of gingham's cloth
pixels, none of satin's), each diluting the chroma (gingham C*ab 17.7) by its share, at most
0.2 × 17.7 = 3.5. 8.9 + 3.5 ≈ 12. Noise is small beside it: 585 pixels at 4 spp, denoised.

Seen: stills gingham L*a*b* (71.9, 7.8, −2.2), satin (48.7, 16.5, 19.0), plain (79.9, −0.6, −3.7),
pairwise 11.7 (gingham, plain), 32.6, 42.2 (the drafts: 21.4, 41.6, 56.4); adapted, 7.0 (gingham) and
9.1 (satin) from their face colours, the next nearest draft's 16.7 and 37.3.

A render that ignored colour fails: forcing the sweep monochrome (``variant="llvm_ad_mono"``: fits
without channel scales, no drawdown texture) leaves the three stills within ΔE*ab 1.3 of each other
and gingham and satin grey, 16.1 and 32.7 from their face colours
(:func:`test_a_monochrome_catalogue_fails_the_colour_check`). Both tests are the validate tier
(each builds a catalogue: a minute on an idle machine, 3 to 4 at a load of 12).
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import itertools
import threading
from pathlib import Path

import numpy as np
import pytest

from sim.colour import linear_to_lab, srgb_to_linear
from weave.wif import read_wif
from weave_sim.catalogue import Settings, build_catalogue

REPO = Path(__file__).resolve().parents[1]
#: slug -> draft: two coloured samples and the white one (the white reference of check 2).
SAMPLES = {"gingham": REPO / "wif_samples" / "gingham.wif", "satin-colour": REPO / "wif_samples" / "satin_colour.wif",
           "plain": REPO / "wif_samples" / "plain.wif"}
WHITE = "plain"
SETTINGS = Settings(rel_error=0.25, model="two-lobe", resolution=(64, 48), spp=4, frames=1, side="T")
#: Drafts whose mean face colours differ by this (ΔE*ab) must give stills that differ by it.
DIFFER_DELTA_E = 10.0
#: Largest ΔE*ab of a still's adapted, Y-matched cloth colour from its draft's face colour (module docstring).
FACE_DELTA_E = 12.0
#: Luminance of linear sRGB (Rec. 709).
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])

#: JavaScript: the RGBA pixels of the page's image ``src`` as decoded and shown by the browser.
IMAGE_PIXELS = """async (src) => {
  const img = [...document.images].find(i => i.getAttribute("src") === src);
  if (!img) return null;
  await img.decode();
  const canvas = document.createElement("canvas");
  canvas.width = img.naturalWidth; canvas.height = img.naturalHeight;
  const context = canvas.getContext("2d");
  context.drawImage(img, 0, 0);
  return {width: canvas.width, height: canvas.height,
          data: Array.from(context.getImageData(0, 0, canvas.width, canvas.height).data)};
}"""


@functools.lru_cache(maxsize=4)
def cloth_pixels(width: int, height: int, sub: int = 4) -> np.ndarray:
    """(height, width) bool: pixels of the curtain room's still whose ``sub`` × ``sub`` rays from the scene's
    camera all hit the curtain (:func:`weave_sim.render.scenes.curtain_scene`'s sensor and mesh alone)."""
    from sim.variant import set_variant
    from weave_sim.render.scenes import curtain_scene

    import mitsuba

    previous = mitsuba.variant()
    mi = set_variant("llvm_ad_rgb")
    try:
        scene = curtain_scene(mi, {"type": "diffuse"}, width=width, height=height, spp=1)
        loaded = mi.load_dict({"type": "scene", "sensor": scene["sensor"], "curtain": scene["curtain"]})
        offsets = (np.arange(sub) + 0.5) / sub
        ys, xs = np.mgrid[0:height, 0:width]
        px = (xs[..., None, None] + offsets[None, None, None, :]) / width
        py = (ys[..., None, None] + offsets[None, None, :, None]) / height
        px, py = np.broadcast_arrays(px, py)
        ray, _ = loaded.sensors()[0].sample_ray(0.0, 0.5, mi.Point2f(px.ravel().astype(np.float32),
                                                                     py.ravel().astype(np.float32)), mi.Point2f(0.5))
        hit = np.asarray(loaded.ray_test(ray)).reshape(height, width, sub * sub)
    finally:
        if previous:
            set_variant(previous)
    return hit.all(axis=-1)


def face_colour(draft_path) -> np.ndarray:
    """The draft's mean face colour, linear sRGB: its drawdown's colours averaged in linear light."""
    return srgb_to_linear(read_wif(draft_path).face_colors()).reshape(-1, 3).mean(axis=0)


def cloth_colour(rgba: np.ndarray) -> np.ndarray:
    """Mean linear sRGB of the cloth region of an (h, w, 4) 8-bit still."""
    mask = cloth_pixels(rgba.shape[1], rgba.shape[0])
    return srgb_to_linear(rgba[..., :3] / 255.0)[mask].mean(axis=0)


def colour_problems(stills: dict, drafts: dict) -> list:
    """What is wrong with the stills' colours (module docstring, checks 1 and 2), as lines; [] when nothing.

    stills : slug -> mean linear cloth colour of its still; drafts : slug -> its WIF (:data:`WHITE` among them)
    """
    faces = {slug: face_colour(path) for slug, path in drafts.items()}
    lab = {slug: linear_to_lab(c) for slug, c in stills.items()}
    face_lab = {slug: linear_to_lab(c) for slug, c in faces.items()}
    problems = []
    for a, b in itertools.combinations(sorted(stills), 2):
        drafts_differ = np.linalg.norm(face_lab[a] - face_lab[b])
        shown = np.linalg.norm(lab[a] - lab[b])
        if drafts_differ >= DIFFER_DELTA_E and shown < DIFFER_DELTA_E:
            problems.append(f"{a} and {b}: drafts ΔE*ab {drafts_differ:.1f} apart, stills only {shown:.1f}")
    adapt = faces[WHITE] / stills[WHITE]  # von Kries to the white sample: the room's light taken out
    for slug, colour in stills.items():
        adapted = colour * adapt
        adapted_lab = linear_to_lab(adapted * (faces[slug] @ LUMINANCE) / (adapted @ LUMINANCE))
        distance = {other: float(np.linalg.norm(adapted_lab - face_lab[other])) for other in faces}
        if distance[slug] > FACE_DELTA_E:
            problems.append(f"{slug}: still's colour {np.round(adapted_lab, 1).tolist()} is ΔE*ab {distance[slug]:.1f} "
                            f"from the draft's face colour {np.round(face_lab[slug], 1).tolist()} (> {FACE_DELTA_E})")
        nearest = min(distance, key=distance.get)
        if nearest != slug:
            problems.append(f"{slug}: still's colour nearer {nearest}'s face colour ({distance[nearest]:.1f}) than "
                            f"its own ({distance[slug]:.1f})")
    return problems


@contextlib.contextmanager
def served(folder: Path):
    """``folder`` served over HTTP on 127.0.0.1 (a free port); yields the base URL."""
    handler = functools.partial(_QuietHandler, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    """A static server that logs nothing and answers the browser's own ``/favicon.ico`` with 204 (the site has
    none; a 404 would be a console error)."""

    def do_GET(self):
        if self.path == "/favicon.ico":
            self.send_response(204)
            self.end_headers()
            return
        super().do_GET()

    def log_message(self, *args):
        pass


def stills_in_chromium(site: Path, slugs) -> dict:
    """slug -> mean linear cloth colour of the day still on its fabric page, as Chromium decodes it."""
    from browser import broken_media, browser_page

    colours = {}
    with served(site) as base, browser_page() as page:
        for slug in slugs:
            page.goto(f"{base}/fabrics/{slug}/index.html")
            page.wait_for_load_state("load")
            assert broken_media(page) == [], slug
            shown = page.evaluate(IMAGE_PIXELS, "curtain.png")
            assert shown is not None, f"{slug}: no curtain.png on its page"
            rgba = np.asarray(shown["data"], dtype=float).reshape(shown["height"], shown["width"], 4)
            assert (shown["width"], shown["height"]) == SETTINGS.resolution
            colours[slug] = cloth_colour(rgba)
        assert page.problems == []
    return colours


def _build(tmp_path_factory, name: str, settings: Settings) -> Path:
    site = tmp_path_factory.mktemp(name)
    result = build_catalogue(list(SAMPLES.values()), site, settings=settings, workers=2, progress=False)
    assert result.exit_status() == 0, [f.failure for f in result.failed]
    assert [f.slug for f in result.fabrics] == list(SAMPLES)
    return site


@pytest.mark.validate
def test_the_stills_on_the_fabric_pages_show_the_drafts_colours(tmp_path_factory):
    site = _build(tmp_path_factory, "site_colour", SETTINGS)
    stills = stills_in_chromium(site, SAMPLES)
    assert colour_problems(stills, SAMPLES) == []


@pytest.mark.validate
def test_a_monochrome_catalogue_fails_the_colour_check(tmp_path_factory):
    """The same catalogue with the sweep forced monochrome: the stills are alike and the coloured samples'
    grey; check 1 says so for every pair and check 2 for both coloured samples (the check can fail)."""
    import dataclasses

    site = _build(tmp_path_factory, "site_mono", dataclasses.replace(SETTINGS, variant="llvm_ad_mono"))
    problems = colour_problems(stills_in_chromium(site, SAMPLES), SAMPLES)
    for slug in ("gingham", "satin-colour"):
        assert any(p.startswith(f"{slug}: still's colour") and "from the draft's face colour" in p for p in problems), \
            problems
    assert sum("apart, stills only" in p for p in problems) == 3, problems  # and check 1, for every pair
