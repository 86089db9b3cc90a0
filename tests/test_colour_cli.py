"""Colour from the command line: ``simulate --variant llvm_ad_rgb`` -> ``fit`` -> ``render``, and the refusals.

References: the monochrome run of the same draft and seed (a white draft's channels must be its
numbers exactly), the channel columns' own mean, and the CLI contract (exit 2, one line).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import coloured_plain
from sim.sweepfile import CHANNELS, channel_column, read_sidecar, read_sweep
from weave_sim.cli.main import main

SMALL = {"name": "small", "light_elevation_deg": [50, 70], "light_azimuth_deg": [0, 180],
         "camera_elevation_deg": {"start": 30, "stop": 80, "step": 10}, "camera_azimuth_deg": [0]}
RUN = ["--photons", "1024", "--batch-photons", "256", "--seed", "2", "--no-progress"]


@pytest.fixture()
def small(tmp_path):
    path = tmp_path / "small.json"
    path.write_text(json.dumps(SMALL))
    return path


@pytest.fixture(autouse=True)
def keep_variant(mi):
    """The RGB runs set Mitsuba's variant: give the session its own back."""
    previous = mi.variant()
    yield
    from sim.variant import set_variant

    set_variant(previous)


def _simulate(wif, out, small, *extra):
    return main(["simulate", str(wif), "-o", str(out), "--preset", str(small), *RUN, *extra])


def test01_white_draft_in_rgb_is_the_mono_sweep_in_every_channel(tmp_path, small, capsys):
    """A white draft traced in llvm_ad_rgb: each channel column is the llvm_ad_mono sweep's, bit for bit
    (the channel mean to the last bit)."""
    wif = coloured_plain(tmp_path / "white.wif", warp=((1.0, 1.0, 1.0),) * 8, weft=((1.0, 1.0, 1.0),) * 8)
    assert _simulate(wif, tmp_path / "mono.csv", small, "--variant", "llvm_ad_mono") == 0
    assert _simulate(wif, tmp_path / "rgb.csv", small, "--variant", "llvm_ad_rgb") == 0
    mono, rgb = read_sweep(tmp_path / "mono.csv"), read_sweep(tmp_path / "rgb.csv")
    assert mono.channels == () and rgb.channels == CHANNELS
    for c in CHANNELS:
        for name in ("bsstdf", "stderr"):
            np.testing.assert_array_equal(rgb.columns[channel_column(name, c)], mono.columns[name])
    # the standard column is the channels' mean: (3x)/3 may differ from x in the last bit
    np.testing.assert_allclose(rgb.columns["bsstdf"], mono.columns["bsstdf"], rtol=1e-15, atol=0)


def test02_colour_sweep_fit_and_render(tmp_path, small, capsys):
    """Red/white warp stripes and a blue weft: the sweep's channels differ as the colours do, the
    standard columns are their mean, the fit carries per-channel amplitudes, and the render finds the
    draft the sweep records and writes the curtain."""
    wif = coloured_plain(tmp_path / "stripes.wif")
    sweep_csv, params = tmp_path / "stripes.csv", tmp_path / "stripes.params.json"
    assert _simulate(wif, sweep_csv, small, "--variant", "llvm_ad_rgb") == 0
    sweep = read_sweep(sweep_csv)
    r, g, b = (sweep.columns[channel_column("bsstdf", c)] for c in CHANNELS)
    np.testing.assert_allclose(sweep.columns["bsstdf"], (r + g + b) / 3, rtol=1e-12)
    assert np.median(b / r) > 1.2  # the blue weft (and white half of the warp) lets more blue through
    colour = read_sidecar(sweep_csv)["colour"]
    assert colour["channels"] == list(CHANNELS) and set(colour["albedo"]) == {"warp", "weft"}
    assert len(colour["hemispherical"]) == 4 and len(colour["hemispherical"][0]["T"]) == 3

    assert main(["fit", str(sweep_csv), "-o", str(params), "--model", "two-lobe", "--starts", "4"]) == 0
    doc = json.loads(params.read_text())
    scale = doc["channels"]["scale"]
    assert scale[2] > scale[0] and doc["channels"]["order"] == list(CHANNELS)
    assert set(doc["channels"]["amplitudes"]) == {"A_d", "A_s"}

    capsys.readouterr()
    out = tmp_path / "curtain.png"
    assert main(["render", str(params), "-o", str(out), "--resolution", "16x12", "--spp", "1", "--ballistic", "none",
                 "--no-progress"]) == 0
    assert f"drawdown pattern from {wif}" in capsys.readouterr().out
    assert out.is_file() and out.with_suffix(".exr").is_file()


@pytest.mark.parametrize("case", ["exposure", "channel column", "fabric"])
def test03_what_cannot_take_colour_says_so_in_one_line(tmp_path, small, capsys, case):
    """A colour sweep with an emulated (monochrome) exposure, a colour sweep missing a channel column
    given to fit, and a missing --fabric: exit 2, one line naming what is wrong, nothing written."""
    wif = coloured_plain(tmp_path / "stripes.wif")
    if case == "exposure":
        code = _simulate(wif, tmp_path / "s.csv", small, "--variant", "llvm_ad_rgb", "--dynamic-range-db", "30")
        expected = "[--dynamic-range-db]: the exposure emulation"
        written = tmp_path / "s.csv"
    elif case == "channel column":
        assert _simulate(wif, tmp_path / "s.csv", small, "--variant", "llvm_ad_rgb") == 0
        lines = (tmp_path / "s.csv").read_text().splitlines()
        keep = [i for i, name in enumerate(lines[0].split(",")) if name != "stderr_g"]
        (tmp_path / "cut.csv").write_text("\n".join(",".join(np.array(line.split(","))[keep]) for line in lines) + "\n")
        capsys.readouterr()
        code = main(["fit", str(tmp_path / "cut.csv"), "-o", str(tmp_path / "p.json"), "--model", "two-lobe"])
        expected = f"{tmp_path / 'cut.csv'} [stderr_g]: a colour sweep needs all of"
        written = tmp_path / "p.json"
    else:
        from render_models import write_params

        code = main(["render", write_params(tmp_path, "two-lobe"), "-o", str(tmp_path / "c.png"),
                     "--fabric", str(tmp_path / "nowhere.wif")])
        expected = "nowhere.wif [--fabric]: no such WIF file"
        written = tmp_path / "c.png"
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and expected in err, err
    assert not written.exists()
