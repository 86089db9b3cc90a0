"""weave-sim compare: two sweeps fitted and cross-validated, tables and figures written."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fit.synthetic import synthetic_sweep
from weave_sim_cli.main import main

TRUTH = (0.0095, 0.2, 0.003, 0.9)
HEADER = ("light_elevation_deg,light_azimuth_deg,camera_elevation_deg,camera_azimuth_deg,side,bsstdf,"
          "bsstdf_scattered,stderr\n")


def write_sweep_csv(path, noise, seed):
    """A synthetic two-lobe sweep in SPEC.md's CSV layout (a stand-in for a simulated or measured one)."""
    d = synthetic_sweep("two-lobe", TRUTH, noise=noise, seed=seed)
    rows = zip(d.light_elevation_deg, d.light_azimuth_deg, d.camera_elevation_deg, d.camera_azimuth_deg, d.value,
               d.stderr)
    path.write_text(HEADER + "".join(f"{a:g},{b:g},{c:g},{e:g},T,{v:.8g},,{s:.4g}\n" for a, b, c, e, v, s in rows),
                    encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def two_sweeps(tmp_path_factory):
    folder = tmp_path_factory.mktemp("compare")
    return write_sweep_csv(folder / "sim.csv", 0.02, 1), write_sweep_csv(folder / "meas.csv", 0.05, 2), folder


def test_same_fabric_cross_validates_to_the_noise(two_sweeps, capsys):
    """Two noisy sweeps of one fabric: each fit predicts the other to its noise level, log₁₀(1 + σ) ≈ σ / ln 10."""
    sim, meas, folder = two_sweeps
    out = folder / "same"
    assert main(["compare", str(sim), str(meas), "-o", str(out), "--starts", "4"]) == 0
    summary = json.loads((out / "comparison.json").read_text())
    cross = summary["cross_validation"]
    assert cross["A on B"]["log10_rms"] == pytest.approx(0.05 / np.log(10), rel=0.15)
    assert cross["B on A"]["log10_rms"] == pytest.approx(np.hypot(0.02, 0.01) / np.log(10), rel=0.6)
    for label in "AB":
        fit = summary["fits"][label]["parameters"]
        assert fit["g_s"]["value"] == pytest.approx(TRUTH[3], abs=4 * fit["g_s"]["stderr"] + 1e-3)
    by = summary["layout_metrics"]["fit A on data A"]["log10_rms_by_light_elevation"]
    assert sorted(by, key=float) == ["40", "50", "60", "70"]
    for name in ("A.params.json", "B.params.json", "comparison.md", "profiles.png", "polar.png", "residuals.png"):
        assert (out / name).stat().st_size > 1000 or name.endswith(".md")
    assert (out / "profiles.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (out / "comparison.md").read_text()
    assert "| A | B |" in table and "± " in table and "φ_L = 40°" in table
    printed = capsys.readouterr().out
    assert "fit A on B" in printed


def test_sweep_against_klems(two_sweeps, shared_data):
    """A sweep CSV against the measured Mecho file: the Klems side is fitted on its patches, drawn on OGM-3."""
    from fit.compare import compare

    sim, _, folder = two_sweeps
    comparison = compare(sim, shared_data / "bsdf/mecho_6216_measured_klems_aniso_high.xml", incidence_max_deg=50,
                         starts=4)
    assert len(comparison.b.data) == 93 * 145 and len(comparison.b.layout) == 1920
    # the baseline: a plain two-lobe at Klems patch centres reaches log10 RMS about 0.20
    assert comparison.b.fit.metrics["log10_rms"] == pytest.approx(0.20, abs=0.02)
    assert comparison.cross["A on B"]["log10_rms"] > comparison.b.fit.metrics["log10_rms"] - 1e-3


@pytest.mark.parametrize("args, message", [
    (["compare", "nothing.csv", "nothing.xml"], "no such file"),
    (["compare", "{sim}", "{sim}", "--starts", "0"], "--starts"),
    (["compare", "{sim}", "{bad}"], "bad.xml"),
])
def test_bad_input_exits_2(two_sweeps, capsys, args, message):
    sim, _, folder = two_sweeps
    bad = folder / "bad.xml"
    bad.write_text("<WindowElement><Optical>", encoding="utf-8")
    argv = [a.format(sim=sim, bad=bad) for a in args]
    assert main(argv + ["-o", str(folder / "bad")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
