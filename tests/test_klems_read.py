"""Reading LBNL Klems BSDF XML: published totals, Radiance's own reader, the straight-through diagonal, bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest

from fit.klems import patch_vectors, read_klems, read_klems_sweep, vector_patches
from fit.klems_basis import FULL
from weave.errors import InputError

from helpers import MECHO
from klems_radiance import radiance, to_radiance_angles

CGDB = "bsdf/cgdb_2011-SA1_Satine5500_5pct_WhitePearl.xml"


@pytest.fixture(scope="module")
def cgdb(shared_data):
    return read_klems(shared_data / CGDB)


# SOURCES.tsv: normal-incidence totals computed independently (Klems quadrature, columns = incident)
@pytest.mark.parametrize("side, face, wavelength, published", [
    ("T", "front", "visible", 0.0179), ("T", "back", "visible", 0.0107),
    ("R", "front", "visible", 0.4006), ("R", "back", "visible", 0.2178)])
def test_mecho_normal_incidence_totals(mecho, side, face, wavelength, published):
    assert mecho.hemispherical(side, face, wavelength)[0] == pytest.approx(published, abs=6e-5)


@pytest.mark.parametrize("side, face, wavelength, published", [
    ("T", "front", "solar", 0.1179), ("R", "front", "solar", 0.4654), ("T", "back", "solar", 0.1163),
    ("R", "back", "solar", 0.5258), ("T", "front", "visible", 0.0959)])
def test_cgdb_normal_incidence_totals(cgdb, side, face, wavelength, published):
    assert cgdb.hemispherical(side, face, wavelength)[0] == pytest.approx(published, abs=6e-5)


def test_every_block_is_read(mecho, cgdb):
    assert len(mecho.blocks) == 4 and len(cgdb.blocks) == 8
    assert mecho.name.startswith("Mecho_shade_fabric_6216")
    assert "bsdf2klems" in mecho.meta["comment"]
    assert all(m.shape == (145, 145) for m in cgdb.blocks.values())


def test_cgdb_diagonal_is_straight_through(shared_data, cgdb):
    """The direct term sits on the diagonal, and there outgoing = −incident in the sample frame."""
    tf = cgdb.block("T", "front", "visible")
    off = tf - np.diag(np.diag(tf))
    assert np.all(np.diag(tf) > 10 * off.max(axis=0))  # each incident column: diagonal dominates
    # the direct part (diagonal minus the diffuse level) carries the 5 % openness at normal incidence
    direct = (np.diag(tf) - np.median(tf, axis=0)) * FULL.projected_solid_angle
    assert direct[0] == pytest.approx(0.049, abs=0.003)
    sweep = read_klems_sweep(shared_data / CGDB, side="T")
    diag = sweep.meta["diagonal"]
    assert np.allclose(sweep.outgoing[diag], -sweep.incident[diag], atol=1e-12)
    assert np.all(sweep.incident[:, 2] > 0) and np.all(sweep.outgoing[:, 2] < 0)
    # the brightest outgoing patch for each incident patch is the straight-through one
    values = sweep.value.reshape(145, 145)
    assert (np.argmax(values, axis=1) == np.arange(145)).all()


@pytest.mark.parametrize("side, face", [("T", "front"), ("T", "back"), ("R", "front"), ("R", "back")])
def test_mapping_agrees_with_radiance(shared_data, mecho, side, face):
    """Radiance's SDevalBSDF at our sample-frame directions returns our matrix value (anisotropic measured file)."""
    rng = np.random.default_rng(7)
    inc, out = rng.integers(0, 145, 150), rng.integers(0, 145, 150)
    theta, phi = np.radians(FULL.polar_deg), np.radians(FULL.phi_deg)
    ti, pi = to_radiance_angles(patch_vectors(theta[inc], phi[inc], "incident", side, face))
    to, po = to_radiance_angles(patch_vectors(theta[out], phi[out], "outgoing", side, face))
    values = radiance(shared_data / MECHO, query=np.stack([ti, pi, to, po], axis=1))["query"]
    assert np.allclose(values, mecho.block(side, face)[out, inc], rtol=1e-3)


def test_back_blocks_are_turned_over(shared_data, mecho):
    sweep = read_klems_sweep(shared_data / MECHO, side="T", face="back", averaging="centre")
    assert np.all(sweep.incident[:, 2] > 0) and np.all(sweep.outgoing[:, 2] < 0)
    diag = sweep.meta["diagonal"]
    assert np.allclose(sweep.outgoing[diag], -sweep.incident[diag])
    assert sweep.value.reshape(145, 145)[0, 0] == mecho.block("T", "back")[0, 0]
    assert (vector_patches(FULL, sweep.incident, "incident", turned=True) == sweep.meta["incident_patch"]).all()


def test_sweep_quadrature_and_incidence_limit(shared_data):
    sweep = read_klems_sweep(shared_data / MECHO, incidence_max_deg=50, quadrature=(3, 3), incident_quadrature=(2, 2))
    assert len(sweep) == 93 * 145  # bands θ = 0…50°: 1 + 8 + 16 + 20 + 24 + 24 incident patches
    assert sweep.outgoing_quadrature.shape == (len(sweep), 9, 3)
    assert sweep.incident_quadrature.shape == (len(sweep), 4, 3)
    assert np.allclose(sweep.quadrature_weights.sum(axis=1), 1) and np.allclose(sweep.incident_weights.sum(axis=1), 1)
    assert np.allclose(np.linalg.norm(sweep.outgoing_quadrature, axis=-1), 1)
    # off the diagonal every node lies in its point's patch; on it, the incident direction is the patch
    # centre and the outgoing rings (peak quadrature) keep most of their weight inside the patch
    diag = sweep.meta["diagonal"]
    nodes = vector_patches(FULL, sweep.outgoing_quadrature, "outgoing")
    assert (nodes[~diag] == sweep.meta["outgoing_patch"][~diag, None]).all()
    assert np.allclose(sweep.incident_quadrature[diag], sweep.incident[diag][:, None, :])
    inside = (nodes[diag] == sweep.meta["outgoing_patch"][diag, None]) * sweep.quadrature_weights[diag]
    assert np.median(inside.sum(axis=1)) > 0.9
    assert sweep.light_elevation_deg.min() == pytest.approx(40.0)
    centre = read_klems_sweep(shared_data / MECHO, averaging="centre")
    assert centre.outgoing_quadrature is None and len(centre) == 145 * 145


# ---------------------------------------------------------------------------------------
# Bad input: one InputError naming the file and the section
# ---------------------------------------------------------------------------------------
def _variant(shared_data, tmp_path, edit):
    text = (shared_data / MECHO).read_text(encoding="utf-8")
    path = tmp_path / "bad.xml"
    path.write_text(edit(text), encoding="utf-8")
    return path


BAD = {
    "not XML": (lambda t: "weave,draft\n1,2\n", "not well-formed XML"),
    "truncated": (lambda t: t[: len(t) // 2], "not well-formed XML"),
    "tensor tree": (lambda t: t.replace("LBNL/Klems Full", "LBNL/Shirley-Chiu"), "not a Klems basis"),
    "altered basis": (lambda t: t.replace("<nPhis>8</nPhis>", "<nPhis>9</nPhis>", 1), "basis"),
    "non-numeric": (lambda t: t.replace("8.921e-03", "8.921e-O3", 1), "is not a number"),
    "short matrix": (lambda t: t.replace("\t8.921e-03", "", 1), "values"),
    "negative": (lambda t: t.replace("8.921e-03", "-8.921e-03", 1), "negative"),
    "foreign root": (lambda t: t.replace("WindowElement", "Scene"), "WindowElement"),
    "no data": (lambda t: re.sub(r"<WavelengthData>.*</WavelengthData>", "", t, flags=re.S), "WavelengthData"),
    "bad direction": (lambda t: t.replace("Transmission Front", "Transmission Sideways"), "WavelengthDataDirection"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_files_raise_one_input_error(shared_data, tmp_path, case):
    edit, message = BAD[case]
    path = _variant(shared_data, tmp_path, edit)
    with pytest.raises(InputError) as info:
        read_klems(path)
    text = str(info.value)
    assert message in text and str(path) in text and "\n" not in text


def test_missing_block_names_what_the_file_has(shared_data, tmp_path):
    path = _variant(shared_data, tmp_path, lambda t: re.sub(
        r"<WavelengthData>(?:(?!</WavelengthData>).)*Reflection (?:(?!</WavelengthData>).)*</WavelengthData>", "", t,
        flags=re.S))
    assert sorted(read_klems(path).blocks) == [("T", "back", "visible"), ("T", "front", "visible")]
    with pytest.raises(InputError, match=r"no Reflection Front block .*T back visible") as info:
        read_klems_sweep(path, side="R")
    assert info.value.section == "WavelengthData" and info.value.file == str(path)
    with pytest.raises(InputError, match="wavelength 'solar'"):
        read_klems_sweep(path, wavelength="solar")


def test_rows_layout_is_transposed_on_reading(shared_data, tmp_path, mecho):
    text = (shared_data / MECHO).read_text(encoding="utf-8")

    def transpose(match):
        m = np.array(match.group(1).split(), dtype=float).reshape(145, 145).T
        return "<ScatteringData>\n" + "\n".join(" ".join(f"{v:.4e}" for v in row) for row in m) + "\n</ScatteringData>"

    rows = re.sub(r"<ScatteringData>(.*?)</ScatteringData>", transpose, text, flags=re.S)
    rows = rows.replace("<IncidentDataStructure>Columns", "<IncidentDataStructure>Rows")
    path = tmp_path / "rows.xml"
    path.write_text(rows, encoding="utf-8")
    assert np.allclose(read_klems(path).block("T", "front"), mecho.block("T", "front"))
