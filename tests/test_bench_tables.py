"""The benchmark tables of ``docs/benchmarks.md`` are exactly what ``bench/tables.py`` makes of the committed
CSVs in ``bench/results``: a table typed or edited by hand fails here."""

from __future__ import annotations

import importlib.util

import pytest

from helpers import REPO

DOC = REPO / "docs" / "benchmarks.md"


@pytest.fixture(scope="module")
def tables():
    spec = importlib.util.spec_from_file_location("bench_tables", REPO / "bench" / "tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_table_is_generated_from_the_committed_csvs(tables):
    text = DOC.read_text(encoding="utf-8")
    assert tables.stale(text) == []
    assert tables.generate(text) == text  # and regenerating changes nothing


def test_every_table_of_the_script_is_on_the_page(tables):
    names = [m.group(2) for m in tables.MARKERS.finditer(DOC.read_text(encoding="utf-8"))]
    assert sorted(names) == sorted(tables.TABLES) and len(set(names)) == len(names)


def test_a_retyped_cell_is_found_and_put_back(tables):
    text = DOC.read_text(encoding="utf-8")
    region = next(tables.MARKERS.finditer(text))
    edited = text[:region.start(3)] + region.group(3).replace("|", "| 9", 3) + text[region.end(3):]
    assert tables.stale(edited) == [region.group(2)]
    assert tables.generate(edited) == text


def test_every_table_says_where_and_when_it_was_measured(tables):
    for match in tables.MARKERS.finditer(DOC.read_text(encoding="utf-8")):
        body = match.group(3)
        for column in tables.RUN_COLUMNS:
            assert column in body, (match.group(2), column)  # a column, a figure row or the line under it


def test_an_unknown_table_name_is_refused(tables):
    with pytest.raises(KeyError, match="no_such_table"):
        tables.generate("<!-- table: no_such_table -->\n<!-- /table -->\n")
