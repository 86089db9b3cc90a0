"""What the wheel declares: every third-party module the code imports, test-only tools in the ``test`` extra, and
no top-level package but the layered ones (a generic name such as ``catalogue`` would clash with PyPI's)."""

from __future__ import annotations

import ast
import functools
import importlib.util
import re
import sys
import tomllib
from importlib.metadata import distributions, packages_distributions
from pathlib import Path

import pytest

from helpers import REPO

PROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
LIBRARY = ("weave", "sim", "fit", "weave_sim")


def _requirement_names(requirements) -> set:
    """Distribution names of PEP 508 requirement strings, normalised (``dask[distributed]>=1`` -> ``dask``)."""
    return {re.split(r"[\[<>=!~; ]", r, maxsplit=1)[0].lower().replace("_", "-") for r in requirements}


@functools.cache  # parsed once per folder set: the parametrisations and test03 share it
def _third_party_imports(folders: tuple) -> dict:
    """Top-level module -> one file importing it, for every absolute import of a non-stdlib, non-project module."""
    local = {*LIBRARY, "bench", *(p.stem for folder in ("tests", "bench") for p in (REPO / folder).glob("*.py"))}
    found = {}
    for folder in folders:
        for path in (REPO / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                    [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module else [])
                for name in names:
                    top = name.split(".")[0]
                    if top not in sys.stdlib_module_names and top not in local:
                        found.setdefault(top, path.relative_to(REPO))
    return found


@functools.cache  # test01 and test03 ask for the same modules
def _distributions(module: str) -> set:
    """The installed distributions that provide ``module`` (an extension module such as ``OpenEXR``'s ``.so`` is
    found through the distributions' file lists)."""
    dists = packages_distributions().get(module)
    if not dists:
        origin = Path(importlib.util.find_spec(module).origin).resolve()
        dists = [d.metadata["Name"] for d in distributions()
                 if any(Path(d.locate_file(f)).resolve() == origin for f in d.files or ())]
    assert dists, f"{module} is imported but no installed distribution provides it"
    return {d.lower().replace("_", "-") for d in dists}


@pytest.mark.parametrize("module, where", sorted(_third_party_imports(LIBRARY).items()))
def test01_library_imports_are_runtime_dependencies(module, where):
    """Fails for a module the library imports that ``pip install weave-sim`` would not bring (e.g. Pillow undeclared)."""
    declared = _requirement_names(PROJECT["project"]["dependencies"])
    assert _distributions(module) & declared, f"{where} imports {module}, not in [project] dependencies"


@pytest.mark.parametrize("module, where", sorted(_third_party_imports(("tests", "bench")).items()))
def test02_test_and_bench_imports_are_declared(module, where):
    """What tests and benchmarks import is a dependency or in the ``test`` extra."""
    declared = _requirement_names(PROJECT["project"]["dependencies"] + PROJECT["project"]["optional-dependencies"]["test"])
    assert _distributions(module) & declared, f"{where} imports {module}, declared nowhere"


def test03_runtime_dependencies_are_used():
    """A runtime dependency nothing in the library imports (e.g. imageio beside imageio-ffmpeg) is dead weight.

    ``dask`` and ``distributed`` are both imported by the catalogue."""
    used = set().union(*(_distributions(m) for m in _third_party_imports(LIBRARY)))
    unused = _requirement_names(PROJECT["project"]["dependencies"]) - used
    assert not unused, f"declared but not imported by the library: {sorted(unused)}"


def test04_only_the_layered_packages_are_installed():
    """The wheel's packages are exactly weave, sim, fit and the weave_sim namespace (no generic top-level names)."""
    include = PROJECT["tool"]["setuptools"]["packages"]["find"]["include"]
    assert sorted(include) == sorted([*LIBRARY, *(f"{p}.*" for p in LIBRARY)])
