"""Sweep CSV reading, PARAMS.json round trip, and the ``weave-sim fit`` command."""

from __future__ import annotations

import csv
import hashlib
import json

import numpy as np
import pytest

from fit.fitting import fit_sweep
from fit.params_file import read_params
from fit.prediction import ballistic_offset as predict_offset
from fit.sources import load_sweep
from fit.sweep_csv import read_sweep_data
from fit.synthetic import synthetic_sweep
from sim.instrument import Instrument
from sim.sweepfile import COLUMNS
from weave.errors import InputError
from weave.frame import direction
from weave_sim.cli.main import main

TRUTH_T = [0.3, 0.2, 0.4, 0.9]
TRUTH_R = [0.25, 0.08, 0.6]


def write_csv(path, sweeps, *, clipped=False, blank_optional=False, sidecar=None):
    """Write sweep layout of docs/formats.md rows for each SweepData in ``sweeps`` (an independent little writer)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(COLUMNS) + (["clipped"] if clipped else []))
        for d in sweeps:
            for i in range(len(d)):
                se = "" if blank_optional or d.stderr is None else f"{d.stderr[i]:.9g}"
                row = [f"{d.light_elevation_deg[i]:g}", f"{d.light_azimuth_deg[i]:g}",
                       f"{d.camera_elevation_deg[i]:g}", f"{d.camera_azimuth_deg[i]:g}", d.side,
                       f"{d.value[i]:.12g}", "" if blank_optional else f"{d.value[i]:.12g}", se]
                w.writerow(row + ([int(d.clipped[i])] if clipped else []))
    if sidecar is not None:
        path.with_suffix(".json").write_text(json.dumps(sidecar))
    return path


@pytest.fixture
def sweep_csv(tmp_path):
    t = synthetic_sweep("two-lobe", TRUTH_T, 0.02, 1)
    r = synthetic_sweep("reflect-lobe", TRUTH_R, 0.02, 2)
    return write_csv(tmp_path / "sweep.csv", [t, r], sidecar={"fabric": {"name": "test", "cover": 0.7}}), t, r


def test_reads_both_sides_in_the_spec_frame(sweep_csv):
    path, t, r = sweep_csv
    data_t = read_sweep_data(path, side="T")
    data_r = load_sweep(path, side="R")
    assert len(data_t) == len(data_r) == 1920
    assert np.allclose(data_t.value, t.value, rtol=1e-10) and np.allclose(data_r.value, r.value, rtol=1e-10)
    assert np.all(data_t.outgoing[:, 2] < 0) and np.all(data_r.outgoing[:, 2] > 0)
    assert np.allclose(data_t.incident, direction(data_t.light_elevation_deg, data_t.light_azimuth_deg))
    assert data_t.stderr is not None and data_t.meta["fabric"]["cover"] == 0.7
    assert not data_t.clipped.any()


def test_measured_layout_with_blank_columns_and_clipped_flags(tmp_path):
    t = synthetic_sweep("two-lobe", TRUTH_T, 0.0, clip_db=20.0)
    path = write_csv(tmp_path / "measured.csv", [t], clipped=True, blank_optional=True)
    data = read_sweep_data(path)
    assert data.stderr is None and data.below_floor is None
    assert np.array_equal(data.clipped, t.clipped) and data.clipped.any()


def test_below_floor_column_and_instrument_keys_of_the_simulator(tmp_path):
    t = synthetic_sweep("two-lobe", TRUTH_T, 0.0)
    path = write_csv(tmp_path / "sim.csv", [t], clipped=True,
                     sidecar={"instrument": {"aperture_deg": 0.5, "source_radius_deg": 0.0},
                              "ballistic": [{"light_elevation_deg": 40.0, "light_azimuth_deg": 180.0, "T_b": 0.1}]})
    text = path.read_text().splitlines()
    text = [text[0] + ",below_floor"] + [line + (",1" if i % 7 == 0 else ",0") for i, line in enumerate(text[1:])]
    path.write_text("\n".join(text) + "\n")
    data = read_sweep_data(path)
    assert data.below_floor.sum() == len(range(0, len(t), 7))
    assert data.ballistic.instrument == Instrument(aperture_deg=0.5, source_radius_deg=0.0)
    peak = predict_offset(data)
    assert np.all(np.isfinite(peak)) and peak.max() > 0


@pytest.mark.parametrize("edit, message", [
    (lambda rows: rows[0].__setitem__(5, "value"), "line 1"),
    (lambda rows: rows[3].__setitem__(5, "abc"), r"line 4 \[bsstdf\]: .*number"),
    (lambda rows: rows[2].__setitem__(2, "95"), r"line 3 \[camera_elevation_deg\]"),
    (lambda rows: rows[5].__setitem__(4, "X"), r"line 6 \[side\]"),
    (lambda rows: rows[7].__setitem__(5, "nan"), r"line 8 \[bsstdf\]: .*finite"),
    (lambda rows: rows.__setitem__(slice(1, None), []), "no data rows"),
    (lambda rows: rows.__setitem__(slice(1, None), [r for r in rows[1:] if r[4] == "R"]), "no rows with side T"),
])
def test_bad_csv_names_file_line_and_column(tmp_path, sweep_csv, edit, message):
    path, _, _ = sweep_csv
    rows = list(csv.reader(open(path)))
    edit(rows)
    bad = tmp_path / "bad.csv"
    with open(bad, "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    with pytest.raises(InputError, match=message) as err:
        read_sweep_data(bad)
    assert "bad.csv" in str(err.value)


def test_incidence_limit_keeps_only_light_directions_near_the_normal(sweep_csv):
    path, t, _ = sweep_csv
    full = load_sweep(path, "T")
    near = load_sweep(path, "T", incidence_max_deg=40.0)  # light elevations 50°, 60°, 70° of 40–70°
    assert set(np.unique(near.light_elevation_deg)) == {50.0, 60.0, 70.0}
    assert len(near) == 3 * len(full) // 4
    keep = full.light_elevation_deg >= 50.0
    np.testing.assert_array_equal(near.value, full.value[keep])
    np.testing.assert_array_equal(near.outgoing, full.outgoing[keep])
    with pytest.raises(InputError, match="no light direction"):
        load_sweep(path, "T", incidence_max_deg=5.0)


def test_unknown_suffix_and_missing_file(tmp_path):
    with pytest.raises(InputError, match="unknown sweep format"):
        load_sweep(tmp_path / "sweep.txt")
    with pytest.raises(InputError, match="no such sweep file"):
        read_sweep_data(tmp_path / "absent.csv")


def test_ballistic_peak_from_sidecar_is_a_known_offset(tmp_path):
    """A sweep with an instrument-smeared ballistic peak: the two-lobe fit sees only the scattered part."""
    t = synthetic_sweep("two-lobe", TRUTH_T, 0.01, 3, camera_elevations=np.arange(10.0, 89.0, 0.5))
    t_b = 0.02 + 0.001 * (t.light_elevation_deg - 40.0)
    t.value = t.value + Instrument().ballistic_peak_at(t_b, t.incident, t.outgoing)
    records = [{"light_elevation_deg": float(e), "light_azimuth_deg": float(a), "T_b": float(0.02 + 0.001 * (e - 40))}
               for e, a in {(float(e), float(a)) for e, a in zip(t.light_elevation_deg, t.light_azimuth_deg)}]
    path = write_csv(tmp_path / "ballistic.csv", [t], sidecar={"ballistic": records,
                                                               "instrument": {"aperture_deg": 1.0, "source_radius_deg": 1.0}})
    data = read_sweep_data(path)
    assert data.ballistic is not None and len(data.ballistic.t_ballistic) == 48
    result = fit_sweep(data, model="two-lobe")
    assert np.all(np.abs(result.params - TRUTH_T) < 4 * result.stderr)
    assert result.metrics["max_abs_log10"] < 0.06


def test_params_round_trip(tmp_path):
    data = synthetic_sweep("two-lobe-aniso", [0.3, 0.2, 0.4, 0.9, 0.3], 0.02, 4)
    result = fit_sweep(data, model="two-lobe-aniso")
    path = tmp_path / "out" / "params.json"
    result.write(path)
    again = read_params(path)
    assert again.name == "two-lobe-aniso" and np.allclose(again.params, result.params)
    assert np.allclose(again.predict(data), result.predict(data))
    assert [p.name for p in tmp_path.joinpath("out").iterdir()] == ["params.json"]  # no temporary left
    with pytest.raises(InputError, match="not a PARAMS.json"):
        bad = tmp_path / "bad.json"
        bad.write_text("[1, 2]")
        read_params(bad)



def test_public_fit_sweep_reads_a_path_and_reports_a_readable_status(sweep_csv, tmp_path):
    """``fit.fit_sweep`` on a file equals the fit of the data read from it; the record is frozen
    and PARAMS.json says how the optimiser stopped in words, never with an nlopt code."""
    import dataclasses

    import fit

    path, _, _ = sweep_csv
    from_path = fit.fit_sweep(path, model="two-lobe", starts=3)
    from_data = fit.fit_sweep(load_sweep(path), model="two-lobe", starts=3)
    assert np.array_equal(from_path.params, from_data.params)
    assert from_path.success and from_path.status in ("ftol_reached", "xtol_reached", "converged")
    assert from_path.message.startswith("the local optimiser converged")
    with pytest.raises(dataclasses.FrozenInstanceError):
        from_path.name = "other"
    out = tmp_path / "p.json"
    from_path.write(out)
    record = json.loads(out.read_text())["fit"]
    assert (record["success"], record["status"]) == (True, from_path.status) and "result_code" not in record
    # published beside a copy of its sweep, the record names that copy; the sweep's digest stays
    from_path.write(out, source_file="sweep.csv")
    source = json.loads(out.read_text())["source"]
    assert source == {"file": "sweep.csv", "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    reflection = fit.fit_sweep(path, model="reflect-lobe", side="R", starts=3)
    assert reflection.side == "R" and reflection.values.keys() == {"A_l", "A_r", "g_r"}

def test_cli_fit_writes_params_and_figure(sweep_csv, tmp_path, capsys):
    path, _, _ = sweep_csv
    out, png = tmp_path / "p.json", tmp_path / "p.png"
    assert main(["fit", str(path), "-o", str(out), "--model", "two-lobe", "--plot", str(png)]) == 0
    doc = json.loads(out.read_text())
    assert doc["model"] == "two-lobe"
    assert set(doc["parameters"]) == {"A_d", "g_d", "A_s", "g_s"}
    assert all({"value", "stderr"} <= set(v) for v in doc["parameters"].values())
    assert {"log10_rms", "rel_rms", "max_abs_log10", "points"} <= set(doc["metrics"])
    assert {"rank", "condition_number", "determined"} <= set(doc["identifiability"])
    assert {"algorithm", "starts", "evaluations", "seconds", "success", "status", "message"} <= set(doc["fit"])
    assert doc["source"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert "two-lobe: log10 RMS" in capsys.readouterr().out


def test_cli_reflection_side(sweep_csv, tmp_path):
    path, _, _ = sweep_csv
    out = tmp_path / "r.json"
    assert main(["fit", str(path), "-o", str(out), "--side", "R"]) == 0
    doc = json.loads(out.read_text())
    assert doc["model"] == "reflect-lobe" and doc["side"] == "R"
    assert doc["parameters"]["A_l"]["value"] == pytest.approx(TRUTH_R[0], rel=0.02)


@pytest.mark.parametrize("case", ["constant", "missing", "model-side"])
def test_cli_bad_input_exits_2_with_one_line(tmp_path, sweep_csv, capsys, case):
    path, t, _ = sweep_csv
    args = ["fit", str(path), "-o", str(tmp_path / "x.json")]
    if case == "constant":
        t.value[:] = 0.01
        args[1] = str(write_csv(tmp_path / "flat.csv", [t]))
    elif case == "missing":
        args[1] = str(tmp_path / "nothing.csv")
    else:
        args += ["--side", "R", "--model", "two-lobe"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("weave-sim: error:") and "\n" not in err
    assert not (tmp_path / "x.json").exists()


@pytest.mark.parametrize("meta", [{}, {"fabric": {"cover": 0.6, "optical_depth": 0.7}}])
def test_paper_params_round_trip(tmp_path, meta):
    data = synthetic_sweep("paper", [0.6, 0.8, 0.9, 0.7, 0.2, 0.9], 0.02, 5)
    data.meta = meta
    result = fit_sweep(data, model="paper")
    path = tmp_path / "paper.json"
    result.write(path)
    again = read_params(path)
    assert again.name == "paper"
    assert again.model.name == ("paper" if meta else "two-lobe")
    assert np.allclose(again.predict(data), result.predict(data))
    # strict JSON: json.loads alone accepts NaN and Infinity, so make them errors
    json.loads(path.read_text(), parse_constant=lambda name: pytest.fail(f"{name} in PARAMS.json"))
