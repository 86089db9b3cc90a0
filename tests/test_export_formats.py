"""weave-sim export: tables with uncertainties in every format, the Mitsuba fragment, the Klems file."""

from __future__ import annotations

import csv
import io
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from fit.export import format_uncertain
from fit.fitting import fit_sweep
from fit.klems import read_klems, read_klems_sweep
from fit.klems_basis import FULL
from fit.models import get_model
from fit.result import FitResult
from weave_sim.cli.main import main

TWO_LOBE = (0.0093597, 0.2024, 0.0031859, 0.6)
TWO_LOBE_ERR = (0.000213, 0.0035, 7.7e-5, 0.0007)


def _params(path, name, model, theta, stderr, side="T", source="plain.csv", **extra):
    result = FitResult(name=name, model=get_model(model), params=np.array(theta), stderr=np.array(stderr),
                       metrics={"log10_rms": 0.0123, "points": 1920}, side=side, source=source, **extra)
    result.write(path)
    return path


@pytest.fixture()
def params(tmp_path):
    return [
        _params(tmp_path / "plain.T.json", "two-lobe", "two-lobe", TWO_LOBE, TWO_LOBE_ERR),
        _params(tmp_path / "twill.T.json", "paper", "two-lobe", TWO_LOBE, TWO_LOBE_ERR, source="twill.csv",
                undetermined=("rho", "k_d", "k_s", "tau")),
        _params(tmp_path / "plain.R.json", "reflect-lobe", "reflect-lobe", (0.3, 0.05, 0.5), (0.01, 0.002, 0.02),
                side="R"),
    ]


def run(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("value, stderr, text", [
    (0.0093597, 0.000213, "0.00936 ± 0.00021"), (12.345, 1.2, "12.3 ± 1.2"), (0.96215, 0.00072, "0.96215 ± 0.00072"),
    (1234.5, 56.0, "1234 ± 56"), (0.5, None, "0.5"), (-0.108, 0.0023, "-0.1080 ± 0.0023")])
def test_uncertainty_formatting(value, stderr, text):
    assert format_uncertain(value, stderr) == text


def test_markdown_table(params, capsys):
    code, out, _ = run(["export", *map(str, params[:2]), "--format", "md"], capsys)
    assert code == 0
    lines = out.strip().splitlines()
    assert lines[0] == "| fabric | model | side | A_d | g_d | A_s | g_s | rho | k_d | k_s | tau | log₁₀ RMS | points |"
    assert len(lines) == 4 and all(line.count("|") == lines[0].count("|") for line in lines)
    assert "| plain | two-lobe | T | 0.00936 ± 0.00021 | 0.2024 ± 0.0035 |" in lines[2]
    assert lines[3].count("—") == 4  # ρ, k_d, k_s, τ of the paper model: not determined, not invented


def test_latex_table(params, capsys):
    code, out, _ = run(["export", *map(str, params[:2]), "--format", "latex"], capsys)
    assert code == 0
    assert out.startswith(r"\begin{tabular}{lll" + "r" * 10 + "}")
    body = [line for line in out.splitlines() if line.endswith(r"\\")]
    assert len(body) == 3 and all(line.count("&") == 12 for line in body)
    assert r"$A_{d}$" in body[0] and r"$\rho$" in body[0] and r"$0.00936 \pm 0.00021$" in body[1]


def test_csv_and_json_keep_full_precision(params, capsys):
    code, out, _ = run(["export", *map(str, params), "--format", "csv"], capsys)
    assert code == 0
    table = list(csv.DictReader(io.StringIO(out)))
    assert [r["fabric"] for r in table] == ["plain", "twill", "plain"]
    assert float(table[0]["A_d"]) == TWO_LOBE[0] and float(table[0]["A_d_stderr"]) == TWO_LOBE_ERR[0]
    assert table[1]["rho"] == "" and table[2]["A_l"] == "0.3"
    code, out, _ = run(["export", *map(str, params), "--format", "json"], capsys)
    rows = json.loads(out)
    assert rows[1]["parameters"]["rho"]["status"] == "undetermined"
    assert rows[0]["parameters"]["g_s"] == {"value": 0.6, "stderr": 0.0007, "status": "fitted"}


def test_mitsuba_fragment(params, tmp_path, capsys, mi):
    out_path = tmp_path / "bsdf.xml"
    code, out, _ = run(["export", str(params[0]), str(params[2]), "--format", "mitsuba", "-o", str(out_path)], capsys)
    assert code == 0
    root = ET.fromstring(f"<root>{out_path.read_text()}</root>")
    (custom,) = root.findall("bsdf[@type='weave_bsstdf']")
    assert custom.get("id") == "plain"
    files = {s.get("name"): s.get("value") for s in custom.findall("string")}
    assert files == {"transmission": str(params[0].resolve()), "reflection": str(params[2].resolve())}
    # the project's plugin loads the fragment as written, and evaluates the fitted model
    from weave_sim import render

    render.register()
    plugin = mi.load_string(ET.tostring(custom, encoding="unicode").replace("<bsdf ", '<bsdf version="3.0.0" ', 1))
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(0.0, 0.3, -0.9539392)  # camera behind, light in front
    light = np.array([0.2, 0.0, 0.9797959])
    value = plugin.eval(mi.BSDFContext(), si, mi.Vector3f(*map(float, light)))
    expected = get_model("two-lobe").evaluate(np.array(TWO_LOBE), light[None], np.array([[0.0, 0.3, -0.9539392]]))
    assert np.array(value).ravel()[0] == pytest.approx(expected[0] * light[2], rel=1e-5)
    fallback = root.find("bsdf[@id='plain_stock_approximation']")
    normal = np.array([[0.0, 0.0, 1.0]])
    t = get_model("two-lobe").hemispherical(np.array(TWO_LOBE), normal)[0]
    r = get_model("reflect-lobe").hemispherical(np.array([0.3, 0.05, 0.5]), normal)[0]
    opacity = float(fallback.find("float").get("value"))
    albedo = float(fallback.find(".//rgb").get("value"))
    assert 1 - opacity == pytest.approx(t, rel=1e-5) and opacity * albedo == pytest.approx(r, rel=1e-5)
    # stock Mitsuba 3 loads the stand-in
    bsdf = mi.load_string(ET.tostring(fallback, encoding="unicode").replace("<bsdf ", '<bsdf version="3.0.0" ', 1))
    assert str(bsdf).startswith("Mask[")  # type(bsdf).__name__ is "BSDF" for every plugin
    loaded = mi.traverse(bsdf)
    assert loaded["opacity.value"][0] == pytest.approx(opacity, rel=1e-6)
    (reflectance,) = [key for key in loaded.keys() if key.endswith("reflectance.value")]  # the nested diffuse
    assert loaded[reflectance][0] == pytest.approx(albedo, rel=1e-6)


def test_klems_export_round_trip(tmp_path, capsys):
    """The exported file read back and refitted gives the model again."""
    theta = (0.02, 0.1, 0.01, 0.55)
    t = _params(tmp_path / "f.T.json", "two-lobe", "two-lobe", theta, (1e-4,) * 4)
    r = _params(tmp_path / "f.R.json", "reflect-lobe", "reflect-lobe", (0.3, 0.05, 0.5), (0.01,) * 3, side="R")
    xml = tmp_path / "f.xml"
    code, out, err = run(["export", str(t), str(r), "--format", "klems", "-o", str(xml)], capsys)
    assert code == 0 and "8 Klems blocks" in out
    # the source sweep of these hand-made fits does not exist: no ballistic part, said so
    assert "ballistic" in err and "not found" in err
    bsdf = read_klems(xml)
    assert set(bsdf.blocks) == {(s, f, b) for s in "TR" for f in ("front", "back") for b in ("visible", "solar")}
    data = read_klems_sweep(xml, incidence_max_deg=20, averaging="patch")
    refit = fit_sweep(data, model="two-lobe", starts=4)
    assert refit.params == pytest.approx(theta, rel=0.03)
    assert refit.metrics["log10_rms"] < 0.02
    normal_t = get_model("two-lobe").hemispherical(np.array(theta), np.array([[0.0, 0.0, 1.0]]))[0]
    assert bsdf.hemispherical("T")[0] == pytest.approx(normal_t, rel=0.01)


def test_klems_export_without_reflection_warns(params, tmp_path, capsys):
    xml = tmp_path / "t.xml"
    code, out, err = run(["export", str(params[0]), "--format", "klems", "-o", str(xml)], capsys)
    assert code == 0 and "no reflection fit" in err
    assert set(read_klems(xml).blocks) == {("T", f, b) for f in ("front", "back") for b in ("visible", "solar")}
    assert np.allclose(FULL.projected_solid_angle @ read_klems(xml).block("T", "back"),
                       FULL.projected_solid_angle @ read_klems(xml).block("T", "front"), rtol=2e-2)


@pytest.mark.parametrize("case", ["not json", "two T", "no output", "missing file", "back without klems"])
def test_bad_input_exits_2_with_one_line(params, tmp_path, capsys, case):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", encoding="utf-8")
    args = {"not json": ["export", str(bad), "--format", "md"],
            "two T": ["export", str(params[0]), str(params[1]), "--format", "klems", "-o", str(tmp_path / "x.xml")],
            "no output": ["export", str(params[0]), "--format", "klems"],
            "missing file": ["export", str(tmp_path / "nothing.json"), "--format", "csv"],
            "back without klems": ["export", str(params[0]), "--format", "md", "--reflection-back", str(params[2])]}[case]
    code, out, err = run(args, capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("weave-sim: error:")
    assert not (tmp_path / "x.xml").exists()


def test_klems_export_needs_the_sweeps_draft_for_the_ballistic_part(tmp_path, capsys):
    """A simulated sweep's fit without its draft: exit 2, one line saying to give --fabric."""
    sweep = tmp_path / "gone.csv"
    sweep.write_text("light_elevation_deg\n")
    (tmp_path / "gone.json").write_text(json.dumps({
        "fabric": {"file": str(tmp_path / "moved.wif"), "title": "moved"},
        "ballistic": [{"light_elevation_deg": 40.0, "light_azimuth_deg": 0.0, "T_b": 0.2}]}))
    t = _params(tmp_path / "g.T.json", "two-lobe", "two-lobe", TWO_LOBE, TWO_LOBE_ERR, source=str(sweep))
    code, out, err = run(["export", str(t), "--format", "klems", "-o", str(tmp_path / "g.xml")], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "moved.wif" in err and "--fabric" in err
    assert not (tmp_path / "g.xml").exists()
