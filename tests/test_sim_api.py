"""The library call under ``weave-sim simulate``: :func:`sim.simulate_draft` and its sweep files.

Every route to a sweep (a WIF path, a parsed draft, a prepared fabric, the command line) must give
the same numbers for the same seed, bit for bit; optics overrides must act as the draft's own
``[PRIVATE WEAVE-SIM]`` values would; the in-memory sweep must read as its files do.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import sim
from fit.sweep_csv import read_sweep_data, sweep_data
from helpers import SAMPLES
from sim.optics import YarnOptics
from sim.presets import load_preset
from sim.sweepfile import FABRIC_COVER, FABRIC_OPTICAL_DEPTH, SIDECAR_FABRIC, read_sweep
from weave.errors import InputError
from weave.wif import read_wif
from weave_sim.cli.main import main

PLAIN = SAMPLES / "plain.wif"
SMALL = {"name": "small", "light_elevation_deg": [50, 70], "light_azimuth_deg": [0, 90],
         "camera_elevation_deg": {"start": 30, "stop": 80, "step": 10}, "camera_azimuth_deg": [0]}
RUN = {"photons": 512, "batch_photons": 128, "seed": 4}


@pytest.fixture(scope="module")
def small_preset(tmp_path_factory):
    path = tmp_path_factory.mktemp("preset") / "small.json"
    path.write_text(json.dumps(SMALL))
    return load_preset(path)


@pytest.fixture(scope="module")
def plain_sweep(mi, small_preset):
    return sim.simulate_draft(PLAIN, preset=small_preset, side="both", **RUN)


def test_every_route_gives_the_same_numbers(mi, small_preset, plain_sweep, tmp_path):
    from_draft = sim.simulate_draft(read_wif(PLAIN), preset=small_preset, side="both", **RUN)
    prepared = sim.prepare_fabric(PLAIN)
    from_prepared = sim.simulate_draft(prepared, preset=small_preset, side="both", **RUN)
    options = sim.SweepOptions(side="both", **{**RUN, "seed": RUN["seed"] + 1})
    from_options = sim.simulate_draft(PLAIN, options, preset=small_preset, seed=RUN["seed"])  # the keyword wins
    for other in (from_draft, from_prepared, from_options):
        for name, column in plain_sweep.columns.items():
            np.testing.assert_array_equal(other.columns[name], column)
        np.testing.assert_array_equal(other.t_ballistic, plain_sweep.t_ballistic)
    preset_file = tmp_path / "small.json"
    preset_file.write_text(json.dumps(SMALL))
    out = tmp_path / "cli.csv"
    assert main(["simulate", str(PLAIN), "-o", str(out), "--preset", str(preset_file), "--side", "both",
                 "--photons", "512", "--batch-photons", "128", "--seed", "4", "--no-progress"]) == 0
    cli = read_sweep(out)
    for name, column in plain_sweep.columns.items():
        np.testing.assert_array_equal(cli.columns[name], column)


def test_sidecar_names_the_fabric(plain_sweep, tmp_path):
    paths = plain_sweep.write(tmp_path / "plain.csv")
    record = read_sweep(paths["csv"]).sidecar
    fabric = record[SIDECAR_FABRIC]
    assert fabric["file"] == str(PLAIN) and fabric["ends"] == 8
    # 0.28 mm yarns at 0.48 mm spacing: cover 1 - (0.2/0.48)^2; optical depth 6/mm x 0.28 mm
    assert fabric[FABRIC_COVER] == pytest.approx(1 - (0.20 / 0.48) ** 2, rel=1e-9)
    assert fabric[FABRIC_OPTICAL_DEPTH] == pytest.approx(6.0 * 0.28, rel=1e-9)
    assert record["variant"] == plain_sweep.meta["variant"]
    assert {"start", "read", "geometry", "scene", "tracing"} <= set(record["timings"])
    assert record["parameters"]["optics"]["warp"] == {"sigma_t_per_mm": 6.0, "albedo": 0.95, "g": 0.75}


def test_in_memory_sweep_reads_as_its_files(plain_sweep, tmp_path):
    paths = plain_sweep.write(tmp_path / "plain.csv")
    for side in ("T", "R"):
        on_disk, in_memory = read_sweep_data(paths["csv"], side), sweep_data(plain_sweep.as_sweep_file(), side)
        for name in ("incident", "outgoing", "value", "stderr", "clipped", "light_azimuth_deg"):
            np.testing.assert_array_equal(getattr(in_memory, name), getattr(on_disk, name))
    ballistic = sweep_data(plain_sweep.as_sweep_file(), "T").ballistic
    np.testing.assert_array_equal(ballistic.t_ballistic, plain_sweep.t_ballistic)


def test_optics_overrides_act_as_the_drafts_own_settings(mi, small_preset, tmp_path):
    text = PLAIN.read_text()
    edited = tmp_path / "plain_dark.wif"
    edited.write_text(text.replace("Warp Albedo=0.95", "Warp Albedo=0.6").replace("Weft G=0.75", "Weft G=0.3"))
    run = dict(preset=small_preset, side="T", photons=256, batch_photons=64, seed=2)
    by_file = sim.simulate_draft(edited, **run)
    by_override = sim.simulate_draft(PLAIN, optics={"warp": {"albedo": 0.6}, "weft": {"g": 0.3}}, **run)
    np.testing.assert_array_equal(by_override.columns["bsstdf"], by_file.columns["bsstdf"])
    yarn = YarnOptics(sigma_t_per_mm=6.0, albedo=0.6, g=0.75)
    as_object = sim.simulate_draft(PLAIN, optics={"warp": yarn, "weft": {"g": 0.3}}, **run)
    np.testing.assert_array_equal(as_object.columns["bsstdf"], by_file.columns["bsstdf"])
    assert not np.array_equal(by_file.columns["bsstdf"], sim.simulate_draft(PLAIN, **run).columns["bsstdf"])


@pytest.mark.parametrize("kwargs, message", [
    ({"optics": {"wrap": {"g": 0.1}}}, "keys warp and weft"),
    ({"optics": {"warp": {"gee": 0.1}}}, "unknown optics field"),
    ({"optics": {"warp": {"g": 1.5}}}, r"\(-1, 1\)"),
    ({"photons": 100, "rel_error": 0.1}, "not both"),
    ({"side": "X"}, "side must be one of"),
    ({"preset": "nope"}, "no such preset"),
    ({"variant": "nope"}, "unknown Mitsuba variant"),
])
def test_bad_arguments_are_input_errors_before_tracing(kwargs, message):
    with pytest.raises(InputError, match=message):
        sim.simulate_draft(PLAIN, **kwargs)


def test_an_unknown_keyword_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="photon"):
        sim.simulate_draft(PLAIN, photon=512)


def test_missing_draft_and_prepared_fabric_with_overrides(mi, tmp_path):
    with pytest.raises(InputError, match="no such WIF file"):
        sim.simulate_draft(tmp_path / "absent.wif")
    with pytest.raises(InputError, match="give neither"):
        sim.simulate_draft(sim.prepare_fabric(PLAIN), optics={"warp": {"g": 0.1}})


def test_fit_takes_the_sweep_in_memory_as_from_its_file(plain_sweep, tmp_path):
    import fit

    paths = plain_sweep.write(tmp_path / "plain.csv")
    in_memory = fit.fit_sweep(plain_sweep, model="two-lobe", starts=4)
    from_file = fit.fit_sweep(paths["csv"], model="two-lobe", starts=4)
    np.testing.assert_array_equal(in_memory.params, from_file.params)
    assert in_memory.metrics == from_file.metrics and in_memory.success
    reflection = fit.fit_sweep(plain_sweep.as_sweep_file(), model="reflect-lobe", side="R", starts=4)
    assert reflection.side == "R" and reflection.metrics["points"] > 0


def test_resume_with_the_real_tracer_gives_the_uninterrupted_numbers(mi, small_preset, plain_sweep, tmp_path,
                                                                      monkeypatch):
    """Ctrl-C after two of the four batches, the incomplete sweep written, then resumed from its files."""
    import sim.sweep
    from sim.tracer import trace

    calls = []

    def interrupted(*args, **kwargs):
        calls.append(kwargs["seed"])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return trace(*args, **kwargs)

    monkeypatch.setattr(sim.sweep, "_default_trace", lambda: interrupted)
    with pytest.raises(sim.sweep.SweepInterrupted) as err:
        sim.simulate_draft(PLAIN, preset=small_preset, side="both", **RUN)
    part = err.value.result
    assert part.batches == 2 and not part.converged and part.meta[SIDECAR_FABRIC]["ends"] == 8
    paths = part.write(tmp_path / "part.csv")
    assert paths["state"].exists() and read_sweep(paths["csv"]).sidecar["complete"] is False
    monkeypatch.undo()
    resumed = sim.simulate_draft(PLAIN, preset=small_preset, side="both", resume_from=paths["csv"], **RUN)
    assert resumed.batches == 4 and resumed.converged and resumed.meta["resumed"]["from_batches"] == 2
    for name, column in plain_sweep.columns.items():
        np.testing.assert_array_equal(resumed.columns[name], column)
    for name in ("R", "T", "A", "R_stderr", "T_stderr", "A_stderr", "t_ballistic"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(plain_sweep, name))
    # other optics: another fabric, refused before any tracing
    with pytest.raises(InputError, match="another fabric"):
        sim.simulate_draft(PLAIN, preset=small_preset, side="both", optics={"warp": {"g": 0.3}},
                           resume_from=paths["csv"], **RUN)
    with pytest.raises(InputError, match="--seed 4 there, 5 now"):
        sim.simulate_draft(PLAIN, preset=small_preset, side="both", resume_from=paths["csv"], **{**RUN, "seed": 5})
