"""``weave-sim render``: files written whole, animations with every frame, bad input in one line.

The render runs in a child process (it sets the ``llvm_ad_rgb`` variant; the test session keeps
its own); the refusals happen before Mitsuba starts and run in-process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import SAMPLES
from render_models import write_params
from weave_sim.cli.main import main

WEAVE_SIM = Path(sys.executable).with_name("weave-sim")


def test01_still_and_animation_are_written_with_every_frame(tmp_path):
    t, r = write_params(tmp_path, "two-lobe-streak"), write_params(tmp_path, "reflect-lobe")
    out = tmp_path / "curtain.png"
    done = subprocess.run([str(WEAVE_SIM), "render", t, r, "-o", str(out), "--resolution", "64x48", "--spp", "4",
                           "--frames", "3", "--fps", "6", "--no-progress"], capture_output=True, text=True,
                          timeout=600, env={**os.environ})
    assert done.returncode == 0, done.stderr
    from PIL import Image

    still = np.asarray(Image.open(out))
    assert still.shape == (48, 64, 3) and still.max() > 0  # the room is lit through the curtain
    assert Image.open(out.with_suffix(".webp")).n_frames == 3
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(out.with_suffix(".mp4")))
    meta = next(reader)
    assert meta["fps"] == 6 and sum(1 for _ in reader) == 3
    assert out.with_suffix(".exr").stat().st_size > 0
    assert not list(tmp_path.glob("*.part"))


@pytest.mark.parametrize("args, message", [
    (["--resolution", "640by480"], "--resolution must read WIDTHxHEIGHT"),
    (["--spp", "0"], "out of range"),
])
def test02_bad_options_are_one_line_and_exit_2(tmp_path, capsys, args, message):
    t = write_params(tmp_path, "two-lobe")
    out = tmp_path / "c.png"
    assert main(["render", t, "-o", str(out), "--ballistic", "none", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test03_two_transmission_fits_or_a_non_png_output_are_refused(tmp_path, capsys):
    a, b = write_params(tmp_path, "two-lobe"), write_params(tmp_path, "two-lobe-path")
    assert main(["render", a, b, "-o", str(tmp_path / "c.png")]) == 2
    assert "two fits of side T" in capsys.readouterr().err
    assert main(["render", a, "-o", str(tmp_path / "c.jpg"), "--ballistic", "none"]) == 2
    assert "name it *.png" in capsys.readouterr().err


def test04_ballistic_table_agrees_with_the_sweeps_own_unscattered_part(mi, tmp_path):
    """The render's T_b table (24 azimuths × 2048 lattice rays per angle) against the T_b the sweep
    recorded at its light elevations (12 azimuths × 16384 rays): within 3e-3 at each polar angle
    (the 12-azimuth mean itself is 1.6e-3 above the converged one at 50°)."""
    import sim
    from sim.sweepfile import SIDECAR_BALLISTIC, T_B, read_sidecar
    from weave_sim.twin.klems_fabric import ballistic_table

    sweep = sim.simulate_draft(SAMPLES / "plain.wif", photons=128, batch_photons=64, seed=1)
    csv = tmp_path / "sweep.csv"
    sweep.write(csv, exr=False)
    params = tmp_path / "params.json"
    params.write_text(json.dumps({"model": "two-lobe", "side": "T", "source": {"file": str(csv)},
                                  "parameters": {}}))
    table = dict(tuple(float(x) for x in item.split(":")) for item in ballistic_table(params).split(","))
    records = read_sidecar(csv)[SIDECAR_BALLISTIC]
    by_polar = {}
    for record in records:
        by_polar.setdefault(90.0 - float(record["light_elevation_deg"]), []).append(float(record[T_B]))
    assert set(by_polar) <= set(table)
    for polar, values in by_polar.items():
        assert table[polar] == pytest.approx(np.mean(values), abs=3e-3), polar
    assert table[0.0] >= max(table.values()) - 1e-9  # the plain weave is most open at normal incidence
