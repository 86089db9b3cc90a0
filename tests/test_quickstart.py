"""``docs/examples/quickstart.py`` runs (WIF -> sweep -> fit -> Markdown table, in-process: the validate
tier), and the README's "Python API" section shows exactly its code (the fast tier)."""

from __future__ import annotations

import importlib.util
import re
import textwrap

import pytest

from helpers import REPO

QUICKSTART = REPO / "docs" / "examples" / "quickstart.py"
START, END = "# --- the README", "# --- ... to here."


def _example_code() -> str:
    lines = QUICKSTART.read_text(encoding="utf-8").splitlines()
    first = next(i for i, line in enumerate(lines) if START in line) + 1
    last = next(i for i, line in enumerate(lines) if END in line)
    return textwrap.dedent("\n".join(lines[first:last])).strip()


def test_readme_shows_the_quickstart_code():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Python API", 1)[1].split("\n## ", 1)[0]
    blocks = [b.strip() for b in re.findall(r"```python\n(.*?)```", section, flags=re.S)]
    assert _example_code() in blocks


@pytest.mark.validate
def test_quickstart_runs_end_to_end(mi, tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("quickstart", QUICKSTART)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    table = module.main(tmp_path, 0.05)
    assert {p.name for p in tmp_path.iterdir()} == {"plain.csv", "plain.json", "plain.exr", "plain.params.json"}
    header, rule, row = table.splitlines()[:3]
    assert header.startswith("| fabric | model | side |") and set(rule) <= set("|- ")
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[0] == "plain" and cells[1].startswith("two-lobe") and cells[2] == "T"
    log10_rms = float(cells[-2])
    assert 0 < log10_rms < 0.1  # the fit of the simulated plain sweep (tests/test_pipeline_sim_fit.py)
    out = capsys.readouterr().out
    assert "median rel. error" in out and table in out
