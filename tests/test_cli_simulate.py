"""``weave-sim simulate``: option checks before any work, and one small end-to-end run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import SAMPLES
from sweep_standin import with_standin
from weave_sim.cli.main import main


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


# ---- time limit, Ctrl-C and --resume

SMALL = {"name": "small", "light_elevation_deg": [50, 70], "light_azimuth_deg": [0, 180],
         "camera_elevation_deg": {"start": 30, "stop": 80, "step": 10}, "camera_azimuth_deg": [0]}


@pytest.fixture()
def small(tmp_path):
    path = tmp_path / "small.json"
    path.write_text(json.dumps(SMALL))
    return path


def test_a_hopeless_target_is_refused_with_one_line(tmp_path, small, mi, capsys):
    """--rel-error 1e-5 would trace for years: refused after the first batches, nothing written."""
    out = tmp_path / "s.csv"
    code = main(["simulate", str(SAMPLES / "plain.wif"), "-o", str(out), "--preset", str(small),
                 "--rel-error", "0.00001", "--batch-photons", "256", "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "[--max-seconds]" in err and "estimated" in err and "over --max-seconds 600" in err
    assert "raise --max-seconds or loosen --rel-error" in err
    assert list(tmp_path.iterdir()) == [small]


def simulate(out, small, *extra):
    return main(["simulate", str(SAMPLES / "plain.wif"), "-o", str(out), "--preset", str(small), "--photons", "800",
                 "--batch-photons", "100", "--seed", "5", "--no-progress", *extra])


def test_ctrl_c_writes_an_incomplete_sweep_and_resume_finishes_it(tmp_path, small, mi, capsys, monkeypatch):
    from sim.sweepfile import read_sidecar, read_sweep

    whole = tmp_path / "whole.csv"
    with_standin(monkeypatch)
    assert simulate(whole, small) == 0
    capsys.readouterr()

    out = tmp_path / "s.csv"
    with_standin(monkeypatch, interrupt_at=3)
    assert simulate(out, small) == 1
    captured = capsys.readouterr()
    assert "weave-sim: interrupted:" in captured.err and "--resume" in captured.err
    assert len(captured.err.strip().splitlines()) == 1
    assert "INCOMPLETE: interrupted (Ctrl-C)" in captured.out
    assert {p.name for p in tmp_path.iterdir()} >= {"s.csv", "s.json", "s.exr", "s.resume.npz"}
    meta = read_sidecar(out)
    assert meta["complete"] is False and meta["batches"] == 3 and meta["median_rel_error"] > 0
    assert len(read_sweep(out)) == 2 * 2 * 6

    # another seed, another fabric: refused with one line, the incomplete sweep left as it was
    before = out.read_bytes()
    assert simulate(out, small, "--resume", "--seed", "6") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot resume" in err and "--seed 5 there, 6 now" in err
    assert main(["simulate", str(SAMPLES / "satin_5.wif"), "-o", str(out), "--preset", str(small), "--photons", "800",
                 "--batch-photons", "100", "--seed", "5", "--no-progress", "--resume"]) == 2
    assert "another fabric" in capsys.readouterr().err
    assert out.read_bytes() == before

    tracer = with_standin(monkeypatch)
    assert simulate(out, small, "--resume") == 0
    assert len(tracer.seeds) == 5 and "resumed from 3 batches" in capsys.readouterr().out
    assert not (tmp_path / "s.resume.npz").exists() and read_sidecar(out)["complete"] is True
    a, b = read_sweep(out).columns, read_sweep(whole).columns
    for name in b:
        np.testing.assert_array_equal(a[name], b[name])


def test_limit_reached_writes_an_incomplete_sweep_with_a_warning(tmp_path, small, mi, capsys, monkeypatch):
    from sim.sweepfile import read_sidecar

    out = tmp_path / "s.csv"
    with_standin(monkeypatch, seconds_per_batch=lambda k: 1.0 if k < 2 else 30.0)
    assert simulate(out, small, "--max-seconds", "60") == 0
    captured = capsys.readouterr()
    assert "weave-sim: warning: --max-seconds 60 reached before its photon budget" in captured.err
    assert "INCOMPLETE: stopped by --max-seconds before the photon budget" in captured.out
    meta = read_sidecar(out)
    assert meta["complete"] is False and meta["stopped"] == "time limit" and meta["batches"] < 8
    assert (tmp_path / "s.resume.npz").exists()
    assert simulate(tmp_path / "none.csv", small, "--resume") == 2
    assert "no such sweep to resume" in capsys.readouterr().err


def test_back_face_is_the_turned_drafts_front(tmp_path, small, mi, capsys):
    """``--face back`` sweeps the draft turned over (weave.turnover): the same numbers, bit for bit, as
    the front of a WIF file of the turned draft, and the sidecar says which face it is."""
    from sim.sweepfile import read_sidecar, read_sweep
    from weave.turnover import turned_over
    from weave.wif import read_wif
    from weave.wif_writer import save_wif

    fabric = SAMPLES / "twill_3x1.wif"
    turned = tmp_path / "turned.wif"
    save_wif(turned_over(read_wif(fabric)), turned)
    run = ["--preset", str(small), "--photons", "400", "--batch-photons", "100", "--seed", "2", "--no-progress"]
    assert main(["simulate", str(fabric), "-o", str(tmp_path / "back.csv"), "--face", "back", *run]) == 0
    assert main(["simulate", str(turned), "-o", str(tmp_path / "turned.csv"), *run]) == 0
    assert main(["simulate", str(fabric), "-o", str(tmp_path / "front.csv"), *run]) == 0
    capsys.readouterr()
    back, turned_front, front = (read_sweep(tmp_path / f"{n}.csv").columns for n in ("back", "turned", "front"))
    for name in back:
        np.testing.assert_array_equal(back[name], turned_front[name], err_msg=name)
    assert not np.array_equal(back["bsstdf"], front["bsstdf"])  # the 3/1 twill's back is weft-faced
    assert read_sidecar(tmp_path / "back.csv")["fabric"]["face"] == "back"
    assert "face" not in read_sidecar(tmp_path / "front.csv")["fabric"]
    from sim.sweep import SweepOptions
    from weave.errors import InputError

    with pytest.raises(InputError, match="face must be one of front, back"):
        SweepOptions(face="top")
