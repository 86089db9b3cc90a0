"""The packages depend one way: weave -> sim -> fit -> weave_sim.twin -> weave_sim.pipeline -> weave_sim.render ->
weave_sim.catalogue -> weave_sim.cli, the import-linter "layers" contract in ``pyproject.toml``
(``[tool.importlinter]``)."""

from __future__ import annotations

import tomllib

from importlinter.cli import lint_imports

from helpers import REPO

PYPROJECT = REPO / "pyproject.toml"


def test01_layers_depend_only_downwards():
    """Fails for any import of a higher layer from a lower one (e.g. ``sim`` importing ``fit``)."""
    assert lint_imports(config_filename=str(PYPROJECT), no_cache=True, no_logo=True) == 0


def test02_the_contract_names_every_package(tmp_path):
    """Every top-level package the wheel installs is a layer, and the reversed order is broken: the contract is live."""
    config = tomllib.loads(PYPROJECT.read_text())
    layers = config["tool"]["importlinter"]["contracts"][0]["layers"]
    assert layers == ["weave_sim.cli", "weave_sim.catalogue", "weave_sim.render", "weave_sim.pipeline",
                      "weave_sim.twin", "fit", "sim", "weave"]
    reversed_config = PYPROJECT.read_text().replace(
        '"weave_sim.cli",\n    "weave_sim.catalogue",\n    "weave_sim.render",\n    "weave_sim.pipeline",\n'
        '    "weave_sim.twin",\n    "fit",\n    "sim",\n    "weave",',
        '"weave",\n    "sim",\n    "fit",\n    "weave_sim.twin",\n    "weave_sim.pipeline",\n    "weave_sim.render",\n'
        '    "weave_sim.catalogue",\n    "weave_sim.cli",')
    assert reversed_config != PYPROJECT.read_text()
    broken = tmp_path / "reversed.toml"
    broken.write_text(reversed_config)
    assert lint_imports(config_filename=str(broken), no_cache=True, no_logo=True) == 1
