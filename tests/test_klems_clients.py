"""The Klems export as the daylighting tools read it: pywincalc (WINDOW's engine) and Radiance.

pywincalc computes a single-layer system from the file (normal incidence, both faces,
photopic and solar); Radiance's ``rtrace`` lights a horizontal window of the fabric with
a uniform sky. Both must give what the model predicts, computed here from the model
itself (its analytic hemispherical integral and the ballistic function), not from the
file. The CGDB files in ``../shared/data/bsdf`` go through the same pywincalc run, and
weave-sim's own reading of them must give pywincalc's figures.

pywincalc and Radiance each run in a child process (:mod:`klems_wincalc`,
:mod:`klems_radiance`): pywincalc's parser crashes on some files, pyradiance after many
loads. Those round trips are the validate tier (make validate); what pywincalc needs of a file and
weave-sim's own reading of the CGDB and Mecho files stay in the fast tier.
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from fit.export import load_records
from fit.klems import KlemsMaterial, model_matrix, patch_average, read_klems, wincalc_problems, write_klems
from fit.klems_basis import FULL
from fit.models import get_model
from helpers import SAMPLES
from klems_radiance import skylit_window
from klems_wincalc import wincalc
from weave_sim.cli.main import main

TWO_LOBE = np.array([0.05, 0.2, 0.03, 0.6])   # A_d, g_d, A_s, g_s
REFLECT = np.array([0.3, 0.05, 0.6])          # A_l, A_r, g_r
OPENNESS = 0.08
NORMAL = np.array([[0.0, 0.0, 1.0]])
LAMBDA = FULL.projected_solid_angle


def ballistic(incident):
    """A stand-in for a tile's T_b: open at normal incidence, shut from 60°, like rods (1 − d / (s cos ϑ))."""
    cos = np.clip(incident[:, 2], 1e-9, 1.0)
    return OPENNESS * np.clip(2.0 - 1.0 / cos, 0.0, 1.0)


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    path = tmp_path_factory.mktemp("clients") / "fabric.xml"
    t_b = patch_average(ballistic)
    bsdf = write_klems(path, get_model("two-lobe"), TWO_LOBE, reflection=(get_model("reflect-lobe"), REFLECT),
                       ballistic=t_b, material=KlemsMaterial.woven("test fabric", "weave-sim", 0.48, t_b[0]),
                       comment="client test export")
    return path, bsdf, t_b


@pytest.fixture(scope="module")
def export_wincalc(export):
    return wincalc(export[0])


@functools.cache
def model_diffuse_diffuse(n=512):
    """(1/π) ∫ (T_model + T_b) cos ϑ dω over the front hemisphere: a mean over a grid even in sin² ϑ.

    Both depend on the incidence angle only (the two-lobe model and the stand-in T_b are
    symmetric about the normal), so one azimuth suffices.
    """
    s2 = (np.arange(n) + 0.5) / n
    incident = np.column_stack([np.sqrt(s2), np.zeros(n), np.sqrt(1 - s2)])
    return float(np.mean(get_model("two-lobe").hemispherical(TWO_LOBE, incident, warn=False) + ballistic(incident)))


def brute_hemispherical(fitted, side: str, n: int = 2000, m: int = 64) -> float:
    """∫ f |cos ϑ_o| dω_o at normal incidence by brute force (a grid even in sin² ϑ_o and φ_o).

    Independent of the model's own ``hemispherical``, whose lobe quadrature misses most of
    a lobe that peaks outside the integrated hemisphere (reflect-lobe with g_r → −1: 23 %
    low at g_r = −0.999, as the simulated plain weave's reflection fit has).
    """
    s2 = (np.arange(n) + 0.5) / n
    phi = (np.arange(m) + 0.5) / m * 2 * np.pi
    s2, phi = (a.ravel() for a in np.meshgrid(s2, phi))
    z = np.sqrt(1 - s2) * (1.0 if side == "R" else -1.0)
    outgoing = np.column_stack([np.sqrt(s2) * np.cos(phi), np.sqrt(s2) * np.sin(phi), z])
    return float(np.pi * np.mean(fitted.model.evaluate(fitted.params, np.repeat(NORMAL, len(z), axis=0), outgoing)))


@functools.cache
def scattered_diagonal(path, patch: int = 0) -> float:
    """The scattered model's power in the diagonal (straight-through) patch of a T PARAMS.json (or the test model)."""
    if path is None:
        model, params = get_model("two-lobe"), TWO_LOBE
    else:
        (record,) = load_records([path])
        model, params = record.fitted.model, record.fitted.params
    return float(model_matrix(model, params, "T", "front")[patch, patch] * LAMBDA[patch])


def test_the_export_has_what_pywincalc_needs(export):
    path, bsdf, _ = export
    assert wincalc_problems(path) == []
    assert {band for _, _, band in bsdf.blocks} == {"visible", "solar"} and len(bsdf.blocks) == 8


@pytest.mark.validate
def test_pywincalc_front_transmittance_is_the_model_at_normal_incidence(export, export_wincalc):
    """Visible direct-hemispherical T (front and back), R: the model's analytic values within 0.3 %
    and 0.1 % (deterministic: the patch averages of the peaked lobe put T 0.17 % low, R 0.02 %);
    fails for a 0.5 % bias in the exported T or R."""
    _, _, t_b = export
    t_model = get_model("two-lobe").hemispherical(TWO_LOBE, NORMAL)[0] + ballistic(NORMAL)[0]
    r_model = get_model("reflect-lobe").hemispherical(REFLECT, NORMAL)[0]
    for face in ("front", "back"):
        visible = export_wincalc[f"PHOTOPIC_{face}"]
        assert visible["T_dh"] == pytest.approx(t_model, rel=3e-3), face
        assert visible["R_dh"] == pytest.approx(r_model, rel=1e-3), face
        # the simulation is grey: the solar band is the visible one
        assert export_wincalc[f"SOLAR_{face}"] == pytest.approx(visible, rel=1e-9)


@pytest.mark.validate
def test_pywincalc_direct_direct_is_the_ballistic_openness(export, export_wincalc):
    """Direct-direct (WINDOW: the diagonal × Λ) is T_b plus the scattered light that stays in the 5° patch."""
    _, _, t_b = export
    scattered_share = scattered_diagonal(None)
    direct = export_wincalc["PHOTOPIC_front"]["T_dd"]
    assert direct - scattered_share == pytest.approx(t_b[0], rel=1e-6)  # they agree to 3e-8
    assert t_b[0] == pytest.approx(OPENNESS, rel=3e-3)  # the patch average of the openness at normal incidence
    assert direct == pytest.approx(OPENNESS, abs=scattered_share + 0.005 * OPENNESS)
    assert export_wincalc["openness"] == pytest.approx(t_b[0], rel=1e-5)


@pytest.mark.validate
def test_pywincalc_reads_the_material_block(export_wincalc, export):
    _, _, t_b = export
    assert export_wincalc["name"] == "test fabric"
    assert export_wincalc["thickness_mm"] == pytest.approx(0.48)
    assert export_wincalc["emissivity_front"] == pytest.approx(0.9 * (1 - t_b[0]), rel=1e-5)
    assert export_wincalc["ir_transmittance"] == pytest.approx(t_b[0], rel=1e-5)


@pytest.mark.validate
def test_pywincalc_diffuse_diffuse_is_the_model(export_wincalc):
    """Within 0.1 % (deterministic: the Klems patches put it 0.03 % high); fails for a 0.2 % bias."""
    assert export_wincalc["PHOTOPIC_front"]["T_diff"] == pytest.approx(model_diffuse_diffuse(), rel=1e-3)


@pytest.mark.validate
def test_rtrace_skylit_window_transmits_what_the_model_predicts(export):
    """Illuminance under the sky-lit fabric / sky illuminance = the model's diffuse-diffuse T.

    Within 4 Monte Carlo standard errors (64 independent sensors) and 0.25 %: Radiance's
    jittered sampling of the file's peaked part reads about 0.1 % low (with ``-ss 0`` the
    offset vanishes; measured on this export).
    """
    path, _, _ = export
    mean, stderr = skylit_window(path)
    expected = model_diffuse_diffuse()
    assert stderr < 0.002 * expected
    assert mean == pytest.approx(expected, abs=4 * stderr + 0.0025 * expected)


# ---------------------------------------------------------------------------------------
# The CGDB files, and the measured Mecho file pywincalc cannot read
# ---------------------------------------------------------------------------------------
def bsdf_files(shared_data):
    files = sorted((shared_data / "bsdf").glob("*.xml"))
    assert files, f"no BSDF XML in {shared_data / 'bsdf'}"
    return files


@pytest.mark.validate
def test_every_cgdb_file_pywincalc_reads_agrees_with_weave_sim(shared_data):
    """pywincalc on each file it can read; weave-sim's reading gives its figures to 1e-9.

    Both sum the same matrices with the same Λ (they agree to 1e-13): a transposed block, a patch
    of the wrong size or a block of the other face or band is off by far more.

    Files it cannot read (:func:`fit.klems.wincalc_problems`) are not handed to it: the
    measured Mecho file has an empty ``<Manufacturer>``, on which pywincalc's parser
    dies with a segmentation fault, a ``<Thickness>`` without a unit, tab-separated
    matrices and no solar band. weave-sim still reads it (checked here and in
    ``test_klems_read``).
    """
    checked = []
    for path in bsdf_files(shared_data):
        bsdf = read_klems(path)  # weave-sim reads every file
        assert np.all(np.isfinite(bsdf.hemispherical("T")))
        problems = wincalc_problems(path)
        if problems:
            assert path.name.startswith("mecho"), (path.name, problems)
            assert any("Manufacturer" in p for p in problems) and any("Solar" in p for p in problems)
            continue
        figures = wincalc(path)
        for method, band in (("PHOTOPIC", "visible"), ("SOLAR", "solar")):
            for face in ("front", "back"):
                theirs = figures[f"{method}_{face}"]
                t, r = bsdf.block("T", face, band), bsdf.block("R", face, band)
                ours = {"T_dh": LAMBDA @ t[:, 0], "R_dh": LAMBDA @ r[:, 0], "T_dd": t[0, 0] * LAMBDA[0],
                        "T_diff": LAMBDA @ t @ LAMBDA / np.pi, "R_diff": LAMBDA @ r @ LAMBDA / np.pi}
                for key, value in ours.items():
                    assert value == pytest.approx(theirs[key], rel=1e-9), (path.name, method, face, key)
        checked.append(path.name)
    assert any(name.startswith("cgdb") for name in checked)


def test_cgdb_satine_figures(shared_data):
    """weave-sim's reading of the CGDB file gives the published Satiné 5500 figures (front, normal incidence).

    The published figures have four decimals: within half a unit of the last (5e-5) and float
    rounding. Fails for a 0.1 % bias in the matrices weave-sim reads (each figure moves by 5e-5 to
    1.2e-4, and each already sits 1e-5 to 5e-5 from its rounded value).
    """
    bsdf = read_klems(shared_data / "bsdf" / "cgdb_2011-SA1_Satine5500_5pct_WhitePearl.xml")
    visible, solar = bsdf.block("T", "front", "visible"), bsdf.block("T", "front", "solar")
    assert LAMBDA @ visible[:, 0] == pytest.approx(0.0959, abs=6e-5)  # direct-hemispherical
    assert visible[0, 0] * LAMBDA[0] == pytest.approx(0.0493, abs=6e-5)  # direct-direct (WINDOW: diagonal × Λ)
    assert LAMBDA @ solar[:, 0] == pytest.approx(0.1179, abs=6e-5)


def test_mecho_is_read_by_weave_sim_and_why_pywincalc_is_not_asked(shared_data):
    path = shared_data / "bsdf" / "mecho_6216_measured_klems_aniso_high.xml"
    bsdf = read_klems(path)
    assert len(bsdf.blocks) == 4 and {band for _, _, band in bsdf.blocks} == {"visible"}
    assert bsdf.hemispherical("T")[0] == pytest.approx(0.0179, abs=5e-4)
    problems = wincalc_problems(path)
    assert any("Manufacturer" in p and "segmentation fault" in p for p in problems)
    assert any("Thickness" in p for p in problems)
    assert any("splits into 1 values" in p for p in problems)  # tab-separated: one number to pywincalc
    assert sum("Solar band" in p for p in problems) == 4


# ---------------------------------------------------------------------------------------
# One command: weave-sim run --side both on a real draft
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def run_both(mi, tmp_path_factory):
    out = tmp_path_factory.mktemp("run_both")
    assert main(["run", str(SAMPLES / "plain.wif"), "-o", str(out), "--side", "both", "--rel-error", "0.5",
                 "--seed", "3", "--model", "two-lobe", "--no-progress"]) == 0
    return out


@pytest.mark.validate
def test_run_side_both_writes_a_klems_file_pywincalc_reads(run_both):
    """The Klems file of ``run --side both``: all blocks; pywincalc's T at normal incidence is the model's."""
    xml = run_both / "klems.xml"
    assert wincalc_problems(xml) == []
    bsdf = read_klems(xml)
    assert len(bsdf.blocks) == 8
    t, r = load_records([run_both / "params.json", run_both / "params.R.json"])
    assert (t.side, r.side) == ("T", "R")
    openness = float(bsdf.meta["PermeabilityFactor"])
    figures = wincalc(xml)
    front = figures["PHOTOPIC_front"]
    t_model = brute_hemispherical(t.fitted, "T") + openness
    assert front["T_dh"] == pytest.approx(t_model, rel=0.01)
    assert front["R_dh"] == pytest.approx(brute_hemispherical(r.fitted, "R"), rel=0.01)
    # direct-direct: the ballistic openness plus the scattered lobe's share of the 5° patch
    share = scattered_diagonal(run_both / "params.json")
    assert front["T_dd"] == pytest.approx(openness + share, rel=0.005)
    assert figures["openness"] == pytest.approx(openness, rel=1e-5)


@pytest.mark.validate
def test_run_klems_material_is_the_tiles(run_both):
    """Thickness and name from the tile and the draft; the ballistic part is the sweep's own T_b."""
    sidecar = json.loads((run_both / "sweep.json").read_text())
    bsdf = read_klems(run_both / "klems.xml")
    low, high = sidecar["parameters"]["tile"]["z_range_mm"]
    assert float(bsdf.meta["Thickness"]) == pytest.approx(high - low, rel=1e-5)
    assert bsdf.name == sidecar["fabric"]["title"] and bsdf.manufacturer == "weave-sim"
    # the openness is T_b at normal incidence: between the sweep's T_b at 20° incidence and 1
    t_b = {(r["light_elevation_deg"], r["light_azimuth_deg"]): r["T_b"] for r in sidecar["ballistic"]}
    assert t_b[(70.0, 0.0)] < float(bsdf.meta["PermeabilityFactor"]) < 1
    # the diagonal of the patch about 20° incidence (light at 70° elevation, azimuth 0: Klems φ 180°,
    # fit.klems) less the scattered share holds the sweep's T_b there (a patch average: within 2 %)
    patch = int(FULL.patch_index(20.0, 180.0))
    share = scattered_diagonal(run_both / "params.json", patch)
    direct = bsdf.block("T", "front")[patch, patch] * LAMBDA[patch] - share
    assert direct == pytest.approx(t_b[(70.0, 0.0)], rel=0.02)
