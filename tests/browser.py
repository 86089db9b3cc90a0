"""Open a catalogue's pages in headless Chromium (Playwright driving the system browser).

The project's setup installs Debian's ``chromium`` and Playwright for Python; Playwright
downloads no browser of its own (:data:`CHROMIUM`). Used by the tests (every image and video
loads, no console errors, sorting and filtering work) and for the README's screenshot.
"""

from __future__ import annotations

import contextlib
import shutil
from pathlib import Path

from weave.errors import InputError

#: The system browser (Debian's chromium package).
CHROMIUM = "/usr/bin/chromium"
#: Flags for a closed network: no background connections to the browser vendor's hosts.
CHROMIUM_ARGS = ("--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync")

#: JavaScript: the page's images and videos that did not load (each as "tag src: why").
BROKEN_MEDIA = """async () => {
  const broken = [];
  for (const img of document.images) {
    if (img.loading === "lazy") img.loading = "eager";
    try { await img.decode(); } catch (e) { broken.push("img " + img.currentSrc + ": " + e); continue; }
    if (!img.naturalWidth) broken.push("img " + img.currentSrc + ": no pixels");
  }
  for (const video of document.querySelectorAll("video")) {
    if (video.readyState < 1) {
      video.preload = "auto"; video.load();
      await new Promise(done => {
        video.addEventListener("loadedmetadata", done, {once: true});
        video.addEventListener("error", done, {once: true});
        setTimeout(done, 10000);
      });
    }
    if (video.error || video.readyState < 1 || !video.videoWidth)
      broken.push("video " + video.currentSrc + ": " + (video.error ? video.error.message || video.error.code : "no frames"));
  }
  return broken;
}"""


@contextlib.contextmanager
def browser_page(width: int = 1280, height: int = 900):
    """A Playwright page in headless system Chromium, with ``page.problems``: console errors,
    page errors and failed requests, as lines."""
    if not Path(CHROMIUM).exists() and not shutil.which("chromium"):
        raise InputError(f"no Chromium at {CHROMIUM}: install Debian's chromium package (make setup does)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM if Path(CHROMIUM).exists() else shutil.which("chromium"),
                                     headless=True, args=list(CHROMIUM_ARGS))
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            problems = []
            page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url} ({r.failure})"))
            page.problems = problems
            yield page
        finally:
            browser.close()


def broken_media(page) -> list:
    """The images and videos of the loaded page that did not load, as lines."""
    return page.evaluate(BROKEN_MEDIA)


def screenshot(index, png, width: int = 1280, height: int = 900) -> None:
    """Save a screenshot of the page ``index`` (a file path) as ``png``."""
    with browser_page(width, height) as page:
        page.goto(Path(index).resolve().as_uri())
        page.wait_for_load_state("load")
        broken_media(page)  # every picture decoded before the shot
        page.screenshot(path=str(png), full_page=False)
