"""Klems files that are models, not measurements: every incident column a diagonal term plus one constant.

Independent references: a file written here from known direct fractions and diffuse values (the detector must
give them back), the measured Mecho file (angle-resolved: negative), the CGDB Satiné file (a database model:
positive in every block)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fit.klems import read_klems
from fit.klems_basis import FULL
from fit.klems_content import UNIFORM_SPREAD, ModelFileWarning, describe, uniform_blocks
from helpers import MECHO, SATINE
from weave.atomic import write_text
from weave_sim.cli.main import main

DIRECT = np.linspace(0.10, 0.0, FULL.size)  # direct fraction per incident patch, falling with incidence
DIFFUSE_T = np.full(FULL.size, 0.03)  # uniform diffuse T, BSDF = T / π
DIFFUSE_R = np.linspace(0.15, 0.12, FULL.size)


def _model_file(path, perturb: float = 0.0):
    """A diagonal-plus-constant file (T front/back, R front/back); ``perturb`` scales one off-diagonal T value."""
    from fit.klems import klems_xml

    lam = FULL.projected_solid_angle
    t = np.tile(DIFFUSE_T / np.pi, (FULL.size, 1)) + np.diag(DIRECT / lam)
    r = np.tile(DIFFUSE_R / np.pi, (FULL.size, 1))
    t_front = t.copy()
    t_front[40, 3] *= 1.0 + perturb
    write_text(path, klems_xml({("T", "front"): t_front, ("T", "back"): t, ("R", "front"): r, ("R", "back"): r}))
    return path


def test01_constructed_model_file_gives_back_its_terms(tmp_path):
    """Positive on a constructed file, and the direct and diffuse parts come back to the file's print precision."""
    blocks = uniform_blocks(_model_file(tmp_path / "model.xml"))
    assert [b.label for b in blocks] == ["Transmission Front (visible)", "Transmission Back (visible)",
                                         "Reflection Front (visible)", "Reflection Back (visible)"]
    np.testing.assert_allclose(blocks[0].direct, DIRECT, rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(blocks[0].diffuse * np.pi, DIFFUSE_T, rtol=1e-5)
    np.testing.assert_allclose(blocks[2].diffuse * np.pi, DIFFUSE_R, rtol=1e-5)


def test02_one_value_off_by_a_percent_is_not_a_model(tmp_path):
    """A single off-diagonal value 1 % away from its column's constant (10 × the tolerance) makes that block
    angle-resolved and leaves the others uniform."""
    assert 0.01 > 10 * UNIFORM_SPREAD - 1e-12
    labels = [b.label for b in uniform_blocks(_model_file(tmp_path / "m.xml", perturb=0.01))]
    assert "Transmission Front (visible)" not in labels and len(labels) == 3


def test03_measured_mecho_is_angle_resolved(shared_data):
    """Negative on the goniophotometer file, every block."""
    assert uniform_blocks(read_klems(shared_data / MECHO)) == []
    assert describe(shared_data / MECHO)["note"] is None


def test04_cgdb_satine_is_a_model_in_every_block(shared_data):
    """Positive in all eight blocks; its normal-incidence direct fraction is the file's openness (about 5 %)."""
    bsdf = read_klems(shared_data / SATINE)
    blocks = uniform_blocks(bsdf)
    assert len(blocks) == len(bsdf.blocks) == 8
    front = next(b for b in blocks if b.key == ("T", "front", "visible"))
    assert front.direct[0] == pytest.approx(0.0489, abs=1e-4)


def test05_info_and_fit_say_so_in_one_line(shared_data, tmp_path, capsys):
    """``info`` lists each block's content; ``fit`` on a model file warns once, naming the file."""
    assert main(["info", str(shared_data / SATINE)]) == 0
    out = capsys.readouterr().out
    assert out.count("uniform model") == 8 and out.count("note") == 1
    assert main(["info", str(shared_data / MECHO), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {b["content"] for b in doc["blocks"]} == {"angle-resolved"} and len(doc["blocks"]) == 4
    assert main(["fit", str(_model_file(tmp_path / "m.xml")), "-o", str(tmp_path / "p.json"),
                 "--model", "two-lobe", "--starts", "1", "--incidence-max", "20"]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if "plus one constant" in line]
    assert len(warned) == 1 and warned[0].startswith("weave-sim: warning: ") and "m.xml" in warned[0]


def test06_reading_a_model_block_warns_and_a_measured_one_does_not(shared_data, recwarn):
    """The library call warns too (:class:`ModelFileWarning`), for the side being read only."""
    from fit.sources import load_sweep

    load_sweep(shared_data / MECHO, side="T", incidence_max_deg=10)
    assert not [w for w in recwarn if issubclass(w.category, ModelFileWarning)]
    with pytest.warns(ModelFileWarning, match="every block"):
        load_sweep(shared_data / SATINE, side="R", incidence_max_deg=10)
