"""Exporting a model as a Klems BSDF file: Radiance's checkBSDF and our own reader agree with the model."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fit.klems import model_matrix, patch_vectors, read_klems, write_klems
from fit.klems_basis import FULL
from fit.models import get_model

from klems_radiance import radiance

TWO_LOBE = np.array([0.05, 0.2, 0.03, 0.9])   # A_d, g_d, A_s, g_s
REFLECT = np.array([0.3, 0.05, 0.6])          # A_l, A_r, g_r


def checkbsdf() -> Path:
    pyradiance = pytest.importorskip("pyradiance")
    binary = Path(pyradiance.__file__).parent / "bin" / "checkBSDF"
    if not binary.is_file():
        pytest.skip(f"pyradiance has no checkBSDF binary at {binary}")
    return binary


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    path = tmp_path_factory.mktemp("klems") / "fabric.xml"
    written = write_klems(path, get_model("two-lobe"), TWO_LOBE, reflection=(get_model("reflect-lobe"), REFLECT),
                          name="test fabric", comment="two-lobe test export")
    return path, written


def patch_hemispherical(model, theta, side, n=2):
    """Model's analytic directional-hemispherical integral averaged over each front incident patch."""
    it, ip, _ = FULL.quadrature(n, n)
    incident = patch_vectors(it, ip, "incident", side, "front").reshape(-1, 3)
    return model.hemispherical(theta, incident, warn=False).reshape(FULL.size, -1).mean(axis=1)


@pytest.fixture(scope="module")
def expected():
    return {side: patch_hemispherical(get_model(name), theta, side)
            for side, name, theta in (("T", "two-lobe", TWO_LOBE), ("R", "reflect-lobe", REFLECT))}


def test_columns_conserve_the_model_energy(exported, expected):
    """Σ_o f[o, i] Λ_o equals the model's analytic hemispherical integral over patch i."""
    _, written = exported
    for side, tol in (("T", 1e-2), ("R", 1e-3)):
        columns = FULL.projected_solid_angle @ written.block(side, "front")
        assert np.allclose(columns, expected[side], rtol=tol)


def test_checkbsdf_reads_the_export(exported, expected):
    path, _ = exported
    report = subprocess.run([str(checkbsdf()), str(path)], capture_output=True, text=True, timeout=60)
    assert report.returncode == 0, report.stderr
    text = report.stdout
    assert "Klems_Full" in text and "test fabric" in text

    def max_total(component):
        return float(re.search(rf"{component}\s.*?([\d.]+)%\s+[\d.]+ deg", text).group(1)) / 100

    # checkBSDF prints one decimal of a percent: within 1 % (relative) of the model, at worst ±0.05 points
    t_expected, r_expected = expected["T"].max(), expected["R"].max()
    for component, expected in (("Ext->Int Trans", t_expected), ("Int->Ext Trans", t_expected),
                                ("Exterior Refl", r_expected), ("Interior Refl", r_expected)):
        assert max_total(component) == pytest.approx(expected, rel=0.01, abs=6e-4), component
    errors = {name: [float(x) for x in values.split()] for name, values in
              re.findall(r"^(Interior Refl|Exterior Refl|Transmission)\s+([\d.\s]+)$", text, re.M)}
    assert set(errors) == {"Interior Refl", "Exterior Refl", "Transmission"}
    assert all(max(v) <= 1.0 for v in errors.values()), errors  # min/avg/max reciprocity error, %


def test_radiance_direct_hemispherical_at_normal_incidence(exported):
    path, _ = exported
    # Radiance's frame has +z on the back: front incidence is θ = 180°
    t_radiance, r_radiance = radiance(path, hemi=[(180.0, 0.0, "T"), (180.0, 0.0, "R")])["hemi"]
    normal = np.array([[0.0, 0.0, 1.0]])
    assert t_radiance == pytest.approx(get_model("two-lobe").hemispherical(TWO_LOBE, normal)[0], rel=0.01)
    assert r_radiance == pytest.approx(get_model("reflect-lobe").hemispherical(REFLECT, normal)[0], rel=0.01)


def test_reading_the_export_gives_the_matrices_back(exported):
    """Every block of both bands, in WINDOW's comma layout, read back to the written precision."""
    path, written = exported
    bsdf = read_klems(path)
    assert bsdf.name == "test fabric" and bsdf.basis == FULL
    assert set(bsdf.blocks) == set(written.blocks) == {(s, f, b) for s in "TR" for f in ("front", "back")
                                                       for b in ("visible", "solar")}
    for key, matrix in written.blocks.items():
        assert np.allclose(bsdf.block(*key), matrix, rtol=1e-6, atol=0)
    # grey model: the solar band is the visible one
    assert all(np.array_equal(bsdf.block(s, f, "solar"), bsdf.block(s, f, "visible")) for s, f, _ in bsdf.blocks)


def test_ballistic_part_sits_on_the_diagonal(tmp_path):
    """T_b per patch adds T_b / Λ to the T diagonals (front, and the back's by reciprocity), nothing else."""
    t_b = np.linspace(0.2, 0.0, FULL.size)
    plain = write_klems(tmp_path / "a.xml", get_model("two-lobe"), TWO_LOBE)
    with_direct = write_klems(tmp_path / "b.xml", get_model("two-lobe"), TWO_LOBE, ballistic=t_b)
    lam = FULL.projected_solid_angle
    added = with_direct.block("T", "front") - plain.block("T", "front")
    assert np.allclose(np.diag(added) * lam, t_b, rtol=1e-9, atol=1e-12)
    assert np.allclose(added - np.diag(np.diag(added)), 0.0)
    back = with_direct.block("T", "back") - plain.block("T", "back")
    star = FULL.patch_index(FULL.polar_deg, FULL.phi_deg + 180.0)
    assert np.allclose(np.diag(back) * lam, t_b[star], rtol=1e-9, atol=1e-12)


def test_columns_that_create_energy_are_capped(tmp_path):
    """A model sending out more than arrives has those columns scaled to T + R = 1, the ballistic part kept."""
    t_b = np.full(FULL.size, 0.1)
    written = write_klems(tmp_path / "c.xml", get_model("two-lobe"), np.array([1.2, 0.2, 0.6, 0.6]),
                          reflection=(get_model("reflect-lobe"), np.array([0.4, 0.05, 0.6])), ballistic=t_b)
    lam = FULL.projected_solid_angle
    for face in ("front", "back"):
        total = lam @ written.block("T", face) + lam @ written.block("R", face)
        assert total.max() <= 1.0 + 1e-9
        assert np.all(np.diag(written.block("T", face)) * lam >= 0.1 - 1e-12)
    front = lam @ written.block("T", "front") + lam @ written.block("R", "front")
    assert front.max() == pytest.approx(1.0, abs=1e-9)
    assert written.meta["energy_excess"]["visible"]["front"] > 0.1


def test_back_transmission_is_reciprocal(exported):
    """f_back(l, c) = f_front(c, l); for this isotropic model also T_back = T_frontᵀ."""
    _, written = exported
    assert np.allclose(written.block("T", "back"), written.block("T", "front").T, rtol=1e-10)


def test_patch_averages_match_a_brute_force_average():
    """Matrix values against a Monte Carlo average over both patches (independent estimator).

    Off the diagonal the 4 × 4-point patch averages agree to 1 %; the diagonal, closed by
    energy, carries the neighbours' quadrature error: within 6 % for this g_s = 0.9 lobe.
    """
    model = get_model("two-lobe")
    matrix = model_matrix(model, TWO_LOBE, "T", "front")
    rng = np.random.default_rng(3)
    for i, o in ((0, 0), (12, 12), (12, 13), (40, 100)):
        n = 50_000
        band_i, band_o = FULL.band[i], FULL.band[o]
        lo, hi = np.radians(FULL.polar_bounds_deg)[[band_i, band_i + 1]], np.radians(FULL.polar_bounds_deg)[[band_o, band_o + 1]]

        def sample(patch, bounds):
            s2 = np.sin(bounds[0]) ** 2 + rng.random(n) * (np.sin(bounds[1]) ** 2 - np.sin(bounds[0]) ** 2)
            width = 2 * np.pi / FULL.n_phi[FULL.band[patch]]
            return np.arcsin(np.sqrt(s2)), np.radians(FULL.phi_deg[patch]) + (rng.random(n) - 0.5) * width

        ti, pi = sample(i, lo)
        to, po = sample(o, hi)
        f = model.evaluate(TWO_LOBE, patch_vectors(ti, pi, "incident", "T", "front"),
                           patch_vectors(to, po, "outgoing", "T", "front"))
        tolerance = 0.06 if i == o else 0.01
        assert matrix[o, i] == pytest.approx(f.mean(), rel=5 * f.std() / np.sqrt(n) / f.mean() + tolerance)
