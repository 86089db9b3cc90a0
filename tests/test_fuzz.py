"""Fibre fuzz (sim.optics.Fuzz): the dilute medium between the yarns and over both faces.

Independent checks: a fuzz layer over a transparent slab, and fuzz around a slab of its own
medium, are homogeneous slabs of known optical depth, so the tracer must give adding–doubling's
R and T (iadpython, within 3 standard errors and 0.004); opaque yarns under fuzz pass exactly
the openness times exp(-σ (t + 2h) / cos θ) (a sight-line that misses every yarn crosses the
whole widened cloth in the fuzz, the escape margins included in none); a cloth without fuzz is
the scene it was.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from helpers import SAMPLES, with_private
from weave.errors import InputError
from weave.wif import read_wif


def test01_settings_read_validate_and_spell_the_fuzz_keys():
    from sim.optics import fuzz_from_settings
    from weave.private_settings import display_key, settings

    plain = read_wif(SAMPLES / "plain.wif")
    assert fuzz_from_settings(settings(plain)) is None  # the default: no fuzz
    fuzzy = with_private(plain, Fuzz_Sigma_t=2.5, Fuzz_Height=0.04, Fuzz_Albedo=0.8, Fuzz_G=0.3)
    fuzz = fuzz_from_settings(settings(fuzzy))
    assert (fuzz.sigma_t_per_mm, fuzz.height_mm, fuzz.albedo, fuzz.g) == (2.5, 0.04, 0.8, 0.3)
    assert display_key("fuzz sigma_t") == "Fuzz Sigma_t" and display_key("fuzz height") == "Fuzz Height"
    assert fuzz_from_settings(settings(with_private(plain, Fuzz_Height=0.1))) is None  # no σ_t: no fuzz
    for key, value, allowed in (("Fuzz_Sigma_t", -1, ">= 0"), ("Fuzz_Height", -0.1, ">= 0"),
                                ("Fuzz_G", 1.0, "(-1, 1)"), ("Fuzz_Albedo", 1.2, "[0, 1]")):
        with pytest.raises(InputError) as err:
            settings(with_private(plain, **{key: value}))
        message = str(err.value)
        assert key.replace("_", " ", 1) in message and allowed in message and "line 90" in message
        assert "\n" not in message


def test02_a_cloth_without_fuzz_is_the_scene_it_was(mi):
    from sim.optics import Fuzz, YarnOptics
    from sim.scene import build_scene
    from weave.geometry import tile_from_draft

    tile = tile_from_draft(read_wif(SAMPLES / "plain.wif"))
    optics = {s: YarnOptics(6.0, 0.9, 0.5) for s in ("warp", "weft")}
    bare = build_scene(tile, optics)
    for fuzz in (None, Fuzz(0.0, 0.2, 0.5, 0.1)):  # σ_t = 0: the height does not count
        scene = build_scene(tile, optics, fuzz=fuzz)
        assert scene.fuzz is None and np.array_equal(scene.z_range, tile.z_range)
        assert np.array_equal(scene.sigma_t.numpy(), bare.sigma_t.numpy())
        assert scene.sigma_t.numpy()[-1] == 0.0 and scene.albedo.numpy()[-1] == 0.0
    fuzzy = build_scene(tile, optics, fuzz=Fuzz(3.0, 0.05, 0.7, 0.2))
    assert np.allclose(fuzzy.z_range, tile.z_range + np.array([-0.05, 0.05]))
    assert np.allclose([fuzzy.sigma_t.numpy()[-1], fuzzy.albedo.numpy()[-1], fuzzy.g.numpy()[-1]], [3.0, 0.7, 0.2])
    # with_optics follows the fuzz, z range included, and drops it when given none
    again = fuzzy.with_optics(optics, fuzz=Fuzz(3.0, 0.1, 0.7, 0.2))
    assert np.allclose(again.z_range, tile.z_range + np.array([-0.1, 0.1]))
    assert np.allclose(fuzzy.with_optics(optics).z_range, tile.z_range)
    with pytest.raises(InputError, match="Fuzz Height"):
        Fuzz(1.0, -0.1)


@pytest.mark.parametrize("incidence", [0.0, 30.0, 55.0])
def test03_opaque_yarns_under_fuzz_pass_the_openness_times_the_fuzz_transmittance(mi, incidence):
    from sim.ballistic import ballistic_transmittance
    from sim.optics import Fuzz, YarnOptics
    from sim.scene import build_scene
    from weave.geometry import tile_from_draft

    tile = tile_from_draft(read_wif(SAMPLES / "plain.wif"), fill=0.7)  # open gaps
    opaque = {s: YarnOptics(200.0, 0.5, 0.0) for s in ("warp", "weft")}
    fuzz = Fuzz(sigma_t_per_mm=2.0, height_mm=0.06, albedo=0.9, g=0.0)
    light = np.array([[math.sin(math.radians(incidence)), 0.0, math.cos(math.radians(incidence))]])
    # the openness on the same widened scene and lattice, the fuzz all but transparent
    clear = dataclasses.replace(fuzz, sigma_t_per_mm=1e-9)
    open_ = float(ballistic_transmittance(build_scene(tile, opaque, fuzz=clear), light, 16384)[0])
    fuzzy = float(ballistic_transmittance(build_scene(tile, opaque, fuzz=fuzz), light, 16384)[0])
    bare = float(ballistic_transmittance(build_scene(tile, opaque), light, 16384)[0])
    thickness = float(tile.z_range[1] - tile.z_range[0]) + 2 * fuzz.height_mm
    expected = open_ * math.exp(-fuzz.sigma_t_per_mm * thickness / math.cos(math.radians(incidence)))
    assert open_ > 0.02 and open_ == pytest.approx(bare, rel=0.01)  # the lattice moved, not the openness
    assert fuzzy == pytest.approx(expected, rel=2e-4)  # float32


@pytest.mark.parametrize("box_medium", ["transparent", "the fuzz's"])
def test04_fuzz_layers_on_a_slab_match_adding_doubling(mi, box_medium):
    pytest.importorskip("iadpython")
    from tracer_checks import adding_doubling

    from sim.ballistic import ballistic_transmittance
    from sim.optics import Fuzz, YarnOptics
    from sim.scene import build_scene
    from sim.slab import slab_tile
    from sim.tracer import trace

    albedo, g, sigma, height, box = 0.9, 0.5, 2.0, 0.25, 0.5  # 1/mm, mm, mm
    fuzz = Fuzz(sigma_t_per_mm=sigma, height_mm=height, albedo=albedo, g=g)
    same = box_medium != "transparent"
    optics = YarnOptics(sigma if same else 0.0, albedo if same else 0.0, g if same else 0.0)
    scene = build_scene(slab_tile(box), {"weft": optics}, fuzz=fuzz)
    tau = sigma * (2 * height + (box if same else 0.0))  # laterally infinite: the layers add up
    for incidence in (0.0, 50.0):
        light = np.array([[math.sin(math.radians(incidence)), 0.0, math.cos(math.radians(incidence))]])
        tally = trace(scene, light, np.array([[0.0, 0.0, -1.0]]), 200_000, seed=5, nee_cameras=None)
        t_b = float(ballistic_transmittance(scene, light, 64)[0])
        assert t_b == pytest.approx(math.exp(-tau / math.cos(math.radians(incidence))), rel=2e-4)  # float32
        *_, r_ad, t_ad = adding_doubling(albedo, tau, g, incidence)
        for name, mc, ad, err in (("R", tally.R[0], r_ad, tally.R_stderr[0]),
                                  ("T", tally.T[0] + t_b, t_ad, tally.T_stderr[0])):
            assert abs(mc - ad) <= 3 * err + 1e-4 and abs(mc - ad) <= 0.004, \
                f"{name} at {incidence}°: MC {mc:.5f} ± {err:.5f} vs AD {ad:.5f}"


def test05_prepare_fabric_reads_the_fuzz_and_fingerprints_it(mi):
    from sim.pipeline import prepare_fabric

    plain = read_wif(SAMPLES / "plain.wif")
    bare = prepare_fabric(plain)
    fuzzy = prepare_fabric(with_private(plain, Fuzz_Sigma_t=1.5, Fuzz_Height=0.03))
    assert bare.scene.fuzz is None and fuzzy.scene.fuzz.sigma_t_per_mm == 1.5
    assert np.allclose(fuzzy.scene.z_range, bare.scene.z_range + np.array([-0.03, 0.03]))
    assert fuzzy.fingerprint() != bare.fingerprint()
    assert "fuzz" not in bare.sidecar_record()["parameters"]["settings"]  # fuzz-free records as before
    assert fuzzy.sidecar_record()["parameters"]["settings"]["fuzz"]["height_mm"] == 0.03


def test06_the_calibrated_draft_carries_the_fuzz_in_yarn_thicknesses():
    from weave_sim.twin.parameters import calibrated_draft, draft_values
    from weave.private_settings import settings

    plain = read_wif(SAMPLES / "plain.wif")
    base = draft_values(plain)
    assert (base["fuzz_depth"], base["fuzz_height"]) == (0.0, 0.0)
    fuzzy = calibrated_draft(plain, {"fuzz_depth": 0.3, "fuzz_height": 0.5, "fuzz_g": 0.2, "albedo": 0.8})
    thickness = 0.5 * (np.mean(fuzzy.warp_thickness_mm) + np.mean(fuzzy.weft_thickness_mm))
    fuzz = settings(fuzzy).fuzz
    assert fuzz.sigma_t_per_mm == pytest.approx(0.3 / thickness, rel=1e-5)
    assert fuzz.height_mm == pytest.approx(0.5 * thickness, rel=1e-5)
    assert (fuzz.albedo, fuzz.g) == (0.8, 0.2)  # the fuzz's albedo is the yarns'
    back = draft_values(fuzzy)
    assert back["fuzz_depth"] == pytest.approx(0.3, rel=1e-5) and back["fuzz_height"] == pytest.approx(0.5, rel=1e-5)
    assert not any("fuzz" in k for k in calibrated_draft(fuzzy, {"fuzz_depth": 0.0}).private)


def test07_info_tells_the_fuzz_only_where_there_is_some(capsys, tmp_path):
    import json

    from weave.wif_writer import write_wif
    from weave_sim.cli.main import main

    plain = read_wif(SAMPLES / "plain.wif")
    path = tmp_path / "fuzzy.wif"
    path.write_text(write_wif(with_private(plain, Fuzz_Sigma_t=1.5, Fuzz_Height=0.03)))
    assert main(["info", str(path)]) == 0
    assert "fuzz       σ_t 1.5/mm between the yarns and 0.03 mm beyond them" in capsys.readouterr().out
    assert main(["info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["fuzz"]["height_mm"] == 0.03
    assert main(["info", str(SAMPLES / "plain.wif"), "--json"]) == 0
    assert "fuzz" not in json.loads(capsys.readouterr().out)


def test08_a_fuzz_too_dense_for_float32_is_refused_in_one_line(mi):
    from sim.optics import Fuzz, YarnOptics
    from sim.periodic_geometry import PeriodicGeometry
    from sim.scene import build_scene
    from sim.tracer import trace
    from weave.geometry import tile_from_draft

    tile = tile_from_draft(read_wif(SAMPLES / "plain.wif"))
    optics = {s: YarnOptics(6.0, 0.9, 0.5) for s in ("warp", "weft")}
    bare = PeriodicGeometry(build_scene(tile, optics))
    scene = build_scene(tile, optics, fuzz=Fuzz(2.0 * bare.max_sigma_t(), 0.01))
    with pytest.raises(InputError) as err:
        trace(scene, np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 0.0, -1.0]]), 64, seed=0)
    message = str(err.value)
    assert "σ_t too large for this tile" in message and "the fibre fuzz" in message and "\n" not in message
