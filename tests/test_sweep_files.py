"""Sweep files: CSV + sidecar JSON + EXR round trip, whole-or-nothing writing, reader errors, figure."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from sweep_standin import stand_in_sweep

import sim.sweepfile as sweepfile
from sim.instrument import Exposure, Instrument
from sim.presets import load_preset
from sim.sweepfile import COLUMNS
from weave.errors import InputError


@pytest.fixture(scope="module")
def result():
    return stand_in_sweep(None, load_preset("ogm3"), photons=400, batch_photons=100, side="both",
                          instrument=Instrument(exposure=Exposure(40.0)))


def test_round_trip(tmp_path, result):
    out = tmp_path / "sub" / "sweep.csv"
    described = dataclasses.replace(result, meta={**result.meta, "fabric": {"file": "plain.wif"}, "variant": "v"},
                                    timings={**result.timings, "read": 0.5})
    paths = described.write(out)
    assert paths == {"csv": out, "json": tmp_path / "sub" / "sweep.json", "exr": tmp_path / "sub" / "sweep.exr"}
    header = out.read_text().splitlines()[0].split(",")
    assert header == list(COLUMNS) + ["clipped", "below_floor"]
    back = sweepfile.read_sweep(out).columns
    for name, col in result.columns.items():
        np.testing.assert_array_equal(back[name], col)  # exact: shortest round-trip floats
    meta = sweepfile.read_sidecar(out)
    assert meta["rows"] == 3840 and meta["photons"] == 400 and meta["batches"] == 4
    assert meta["fabric"] == {"file": "plain.wif"} and meta["variant"] == "v" and meta["seed"] == 0
    assert meta["timings"]["read"] == 0.5 and "tracing" in meta["timings"]
    assert meta["instrument"]["aperture_deg"] == 1.0 and meta["version"]
    assert len(meta["ballistic"]) == 48 and len(meta["hemispherical"]) == 48
    first = meta["ballistic"][0]
    assert (first["light_elevation_deg"], first["light_azimuth_deg"]) == (40.0, 0.0)
    np.testing.assert_allclose([b["T_b"] for b in meta["ballistic"]], result.t_ballistic)
    np.testing.assert_allclose([h["T"] for h in meta["hemispherical"]], result.T)
    channels, rows, cols = sweepfile.read_sweep_exr(paths["exr"])
    assert set(channels) == {"total", "scattered", "stderr", "clipped"}
    assert channels["total"].shape == (96, 40) and len(rows) == 96 and len(cols) == 40
    np.testing.assert_array_equal(channels["total"].ravel(), result.columns["bsstdf"].astype(np.float32))
    np.testing.assert_array_equal(channels["stderr"].ravel(), result.columns["stderr"].astype(np.float32))
    assert rows[0] == ["T", 40.0, 0.0] and rows[48] == ["R", 40.0, 0.0] and cols[1] == [12.0, 0.0]


def test_a_failed_write_leaves_nothing(tmp_path, result, monkeypatch):
    out = tmp_path / "sweep.csv"

    def broken(path, res):
        raise OSError("disk full")

    monkeypatch.setattr(sweepfile, "write_exr", broken)
    with pytest.raises(OSError, match="disk full"):
        sweepfile.write_sweep(result, out)
    assert list(tmp_path.iterdir()) == []  # no CSV, no JSON, no temporary files


def test_an_old_sweep_survives_a_failed_rewrite(tmp_path, result, monkeypatch):
    out = tmp_path / "sweep.csv"
    sweepfile.write_sweep(result, out, exr=False)
    before = out.read_bytes()
    monkeypatch.setattr(sweepfile, "format_csv", lambda columns: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        sweepfile.write_sweep(result, out, exr=False)
    assert out.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["sweep.csv", "sweep.json"]


def test_sweep_name_must_not_clash_with_its_sidecar(tmp_path, result):
    with pytest.raises(InputError):
        sweepfile.write_sweep(result, tmp_path / "sweep.json")


@pytest.mark.parametrize("text, line, match", [
    ("a,b\n", 1, "header"),
    (",".join(COLUMNS) + "\n40,0,10,0,T,1,1\n", 2, "7 values"),
    (",".join(COLUMNS) + "\n40,0,10,0,T,1,1,0\n40,0,12,0,X,1,1,0\n", 3, "side"),
    (",".join(COLUMNS) + "\n40,0,10,0,T,one,1,0\n", 2, "must be a number"),
    (",".join(COLUMNS) + "\n40,0,10,0,T,nan,1,0\n", 2, "must be finite"),
    (",".join(COLUMNS) + "\n40,0,10,0,T,1,1,-0.1\n", 2, "must not be negative"),
    (",".join(COLUMNS) + "\n40,0,95,0,T,1,1,0\n", 2, "must lie in"),
    (",".join(COLUMNS) + ",clipped\n40,0,10,0,T,1,1,0,maybe\n", 2, "flag"),
])
def test_reader_names_the_line(tmp_path, text, line, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=match) as err:
        sweepfile.read_sweep(path)
    assert err.value.line == line and err.value.file == str(path)


def test_reader_takes_measured_rows_with_empty_cells(tmp_path):
    path = tmp_path / "measured.csv"
    path.write_text(",".join(COLUMNS) + "\n40,0,10,0,T,0.25,,\n")
    sweep = sweepfile.read_sweep(path)
    cols = sweep.columns
    assert sweep.sidecar == {} and sweep.ballistic is None
    assert cols["bsstdf"][0] == 0.25 and np.isnan(cols["bsstdf_scattered"][0]) and np.isnan(cols["stderr"][0])


def test_fit_reader_takes_our_files(tmp_path, result):
    from fit.sweep_csv import read_sweep_data

    out = tmp_path / "sweep.csv"
    sweepfile.write_sweep(result, out, exr=False)
    data = read_sweep_data(out, side="T")
    assert len(data) == 1920
    np.testing.assert_allclose(data.value, result.columns["bsstdf"][:1920])
    np.testing.assert_array_equal(data.clipped, result.columns["clipped"][:1920])
    np.testing.assert_array_equal(data.ballistic.t_ballistic, result.t_ballistic)


def test_figure(tmp_path, result):
    from sim.sweep_plot import plot_sweep

    png = tmp_path / "sweep.png"
    plot_sweep(result.columns, png, title="stand-in")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["sweep.png"]
