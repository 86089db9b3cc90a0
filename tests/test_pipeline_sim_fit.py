"""End to end: simulated sweeps of real samples are fitted by the two-lobe model.

The simulator and the fitter meet only through the sweep files, as a user's would; the
fit of the plain and twill sweeps must reach log10 RMS < 0.1 over all 1920 points.
"""

from __future__ import annotations

import json

import pytest

from helpers import SAMPLES
from weave_sim.cli.main import main


@pytest.fixture(scope="module")
def simulated(mi, tmp_path_factory):
    """``simulated(sample)``: the sample's simulated sweep CSV (16384 shared walks, seed 3), simulated once
    per module: the plain sweep serves both tests."""
    folder = tmp_path_factory.mktemp("sweeps")
    sweeps = {}

    def sweep(sample):
        if sample not in sweeps:
            path = folder / f"{sample}.csv"
            assert main(["simulate", str(SAMPLES / f"{sample}.wif"), "-o", str(path), "--photons", "16384",
                         "--seed", "3", "--no-progress"]) == 0
            sweeps[sample] = path
        return sweeps[sample]

    return sweep


@pytest.mark.parametrize("sample", ["plain", "twill_2x2"])
def test_simulated_sweep_fits_two_lobe_within_log10_rms_0_1(sample, simulated, tmp_path):
    sweep, params = simulated(sample), tmp_path / "params.json"
    assert main(["fit", str(sweep), "-o", str(params), "--model", "two-lobe"]) == 0
    doc = json.loads(params.read_text())
    assert doc["metrics"]["points"] == 1920
    assert doc["metrics"]["log10_rms"] < 0.1
    assert doc["fit"]["success"]


@pytest.mark.validate
def test_auto_passes_over_a_better_fitting_model_whose_parameters_the_data_leave_open(simulated, tmp_path):
    """On the simulated plain sweep the 13-parameter streak model has the lowest held-out error, but
    its fit leaves several parameter combinations undetermined: auto must report it and not choose it."""
    sweep, params = simulated("plain"), tmp_path / "params.json"
    assert main(["fit", str(sweep), "-o", str(params), "--model", "auto"]) == 0
    doc = json.loads(params.read_text())
    rows = {row["model"]: row for row in doc["candidates"]}
    streak = rows["two-lobe-streak"]
    assert not streak["identified"] and streak["weak_directions"] > 1
    assert doc["model"] != "two-lobe-streak" and rows[doc["model"]]["identified"]
    assert "not eligible" in doc["selection"]["reason"]
