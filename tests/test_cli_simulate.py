"""``weave-sim simulate``: option checks before any work, and one small end-to-end run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import SAMPLES
from weave_sim_cli.main import main


@pytest.fixture()
def wif(tmp_path):
    """Any file passes the path check; the option checks must fail before it is read."""
    path = tmp_path / "fabric.wif"
    path.write_text("[WIF]\n")
    return path


@pytest.mark.parametrize("extra, message", [
    (["--rel-error", "0.05", "--photons", "1000"], "either a photon budget or a relative-error target"),
    (["--side", "X"], "side must be one of T, R, both"),
    (["--preset", "nope"], "no such preset"),
    (["--aperture-deg", "0", "--source-radius-deg", "0"], "cannot both be 0"),
    (["--dynamic-range-db", "-3"], "dynamic range"),
    (["--plot", "figure.pdf"], "must end in .png"),
    (["--photons", "0"], "photons must be a positive integer"),
    (["--rel-error", "2"], "must lie in (0, 1)"),
    (["--seed", "-1"], "seed must be a non-negative integer"),
    (["--variant", "nope"], "unknown Mitsuba variant"),
])
def test_bad_options_one_line_exit_2(tmp_path, wif, capsys, extra, message):
    out = tmp_path / "sweep.csv"
    assert main(["simulate", str(wif), "-o", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
    assert not out.exists()


def test_paths_checked_before_work(tmp_path, wif, capsys):
    assert main(["simulate", str(tmp_path / "missing.wif"), "-o", str(tmp_path / "s.csv")]) == 2
    assert "no such WIF file" in capsys.readouterr().err
    assert main(["simulate", str(wif), "-o", str(tmp_path / "s.txt")]) == 2
    assert "must end in .csv" in capsys.readouterr().err
    (tmp_path / "dir.csv").mkdir()
    assert main(["simulate", str(wif), "-o", str(tmp_path / "dir.csv")]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_end_to_end_small_sweep(tmp_path, mi, capsys):
    preset = tmp_path / "small.json"
    preset.write_text(json.dumps({"name": "small", "light_elevation_deg": [50, 70], "light_azimuth_deg": [0, 180],
                                  "camera_elevation_deg": {"start": 30, "stop": 80, "step": 10},
                                  "camera_azimuth_deg": [0]}))
    out = tmp_path / "out" / "sweep.csv"
    code = main(["simulate", str(SAMPLES / "plain.wif"), "-o", str(out), "--preset", str(preset),
                 "--photons", "1024", "--batch-photons", "256", "--side", "both", "--seed", "3",
                 "--dynamic-range-db", "30", "--plot", str(tmp_path / "out" / "sweep.png"), "--no-progress"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    from sim.sweepfile import read_sidecar, read_sweep

    cols = read_sweep(out).columns
    assert len(cols["bsstdf"]) == 2 * 4 * 6 and "clipped" in cols
    assert np.all(cols["bsstdf_scattered"] >= 0)
    meta = read_sidecar(out)
    assert meta["seed"] == 3 and meta["photons"] == 1024 and meta["batches"] == 4
    assert meta["variant"] == mi.variant() and meta["fabric"]["ends"] > 0
    assert len(meta["ballistic"]) == 4 and all(0 <= b["T_b"] <= 1 for b in meta["ballistic"])  # 2 × 2 lights
    assert {p.name for p in out.parent.iterdir()} == {"sweep.csv", "sweep.json", "sweep.exr", "sweep.png"}
    assert "median rel. error" in captured.out and "dominated by" in captured.out
