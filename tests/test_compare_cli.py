"""weave-sim compare: two sweeps fitted and cross-validated, tables and figures written."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fit.synthetic import synthetic_sweep
from helpers import MECHO
from sim.sweepfile import COLUMNS
from weave_sim.cli.main import main

TRUTH = (0.0095, 0.2, 0.003, 0.9)
HEADER = ",".join(COLUMNS) + "\n"
POINTS, PARAMETERS = 1920, 4  # an OGM-3 sweep, the two-lobe model
CROSS_REL = 0.07
"""Tolerance on a cross-validated log₁₀ RMS against :func:`cross_rms`: over 10 pairs of noise seeds
the two figures scatter by 1.7 % (relative SD) about means within 1 % of the formula; 7 % is 4 SD."""


def cross_rms(noise_data, noise_fit):
    """Expected log₁₀ RMS of a fit to data of relative noise ``noise_fit`` predicting data of noise
    ``noise_data``: the data's own noise and the fit's error, σ √(p / n) at n points with p parameters,
    in quadrature; log₁₀(1 + σ) ≈ σ / ln 10."""
    return np.hypot(noise_data, noise_fit * np.sqrt(PARAMETERS / POINTS)) / np.log(10)


def write_sweep_csv(path, noise, seed):
    """A synthetic two-lobe sweep in docs/formats.md's CSV layout (a stand-in for a simulated or measured one)."""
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
    """Two noisy sweeps of one fabric (noise 2 % and 5 %): each fit predicts the other to that one's
    noise level plus its own small error (:func:`cross_rms`)."""
    sim, meas, folder = two_sweeps
    out = folder / "same"
    assert main(["compare", str(sim), str(meas), "-o", str(out), "--starts", "4"]) == 0
    summary = json.loads((out / "comparison.json").read_text())
    cross = summary["cross_validation"]
    assert cross["A on B"]["log10_rms"] == pytest.approx(cross_rms(0.05, 0.02), rel=CROSS_REL)
    assert cross["B on A"]["log10_rms"] == pytest.approx(cross_rms(0.02, 0.05), rel=CROSS_REL)
    for label in "AB":
        fit = summary["fits"][label]["parameters"]
        assert fit["g_s"]["value"] == pytest.approx(TRUTH[3], abs=4 * fit["g_s"]["stderr"] + 1e-3)
    by = summary["layout_metrics"]["fit A on data A"]["log10_rms_by_light_elevation"]
    assert sorted(by, key=float) == ["40", "50", "60", "70"]
    for label in "AB":  # each fit's own PARAMS.json
        params = json.loads((out / f"{label}.params.json").read_text())
        assert params["model"] == "two-lobe" and set(params["parameters"]) == {"A_d", "g_d", "A_s", "g_s"}
    for name in ("profiles.png", "polar.png", "residuals.png"):
        png = (out / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000, name
    table = (out / "comparison.md").read_text()
    assert "± " in table and "φ_L = 40°" in table
    for fit_label, data_label in ("AB", "BA"):  # the table's cross-validation rows say what the JSON says
        rms = cross[f"{fit_label} on {data_label}"]["log10_rms"]
        assert f"| {fit_label} | {data_label} | {rms:.4f} |" in table
    printed = capsys.readouterr().out
    assert "fit A on B" in printed


def test_sweep_against_klems(two_sweeps, shared_data):
    """A sweep CSV against the measured Mecho file: the Klems side is fitted on its patches, drawn on OGM-3."""
    from fit.compare import compare

    sim, _, folder = two_sweeps
    comparison = compare(sim, shared_data / MECHO, incidence_max_deg=50, starts=4)
    assert len(comparison.b.data) == 93 * 145 and len(comparison.b.layout) == 1920
    # compare fits a Klems file patch-averaged: a plain two-lobe reaches log10 RMS 0.20166 there (0.20000 at
    # patch centres, tests/test_fit_mecho.py); every optimiser seed and start count gives it to 1e-15
    assert comparison.b.fit.metrics["log10_rms"] == pytest.approx(0.20166, abs=1e-4)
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
