"""The README and ``docs/*.md``: every relative link (and image) points at a file of the repository, every
``#anchor`` at a heading of its page; the README stays short; no tracker or outside-spec references."""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import pytest

from helpers import REPO

PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)


def prose(page: Path) -> str:
    """The page without its fenced code blocks."""
    return FENCE.sub("", page.read_text(encoding="utf-8"))


def anchors(page: Path) -> set[str]:
    """The heading anchors GitHub gives ``page``: lower case, punctuation dropped, spaces to hyphens,
    repeats numbered."""
    seen, out = Counter(), set()
    for title in HEADING.findall(prose(page)):
        slug = re.sub(r"[^\w\- ]", "", title.replace("`", "").lower()).replace(" ", "-")
        out.add(slug if not seen[slug] else f"{slug}-{seen[slug]}")
        seen[slug] += 1
    return out


def relative_links(page: Path) -> list[str]:
    return [t for t in LINK.findall(prose(page)) if not re.match(r"[a-z]+:", t)]


def test_the_pages_exist():
    assert {p.name for p in PAGES} >= {"README.md", "method.md", "calibration.md", "rendering.md", "catalogue.md",
                                       "formats.md", "validation.md", "benchmarks.md"}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_relative_link_resolves(page):
    problems = []
    for target in relative_links(page):
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.is_file() or REPO.resolve() not in file.parents:
            problems.append(f"{target}: no such file in the repository")
        elif anchor and file.suffix == ".md" and anchor not in anchors(file):
            problems.append(f"{target}: no heading #{anchor} in {file.name}")
    assert not problems, f"{page.name}: " + "; ".join(problems)


def test_the_checker_sees_a_broken_link(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# A page\n\n[ok](#a-page) [gone](missing.md) ![pic](img/none.png)\n```\n[code](x.md)\n```\n")
    assert relative_links(page) == ["#a-page", "missing.md", "img/none.png"]
    assert anchors(page) == {"a-page"}


def test_the_readme_is_short():
    assert len((REPO / "README.md").read_text(encoding="utf-8").splitlines()) <= 300


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_no_tracker_numbers_outside_spec_or_run_logs(page):
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"issue [0-9]|SPEC\.md|\.\./shared/SPEC|session", text, flags=re.I)
