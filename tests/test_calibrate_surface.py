"""The yarns' dielectric surface as calibrated parameters (``surface_index``, ``surface_roughness``): written into the
twin's draft and read back, their boxes and stage, the one-line refusals (a roughness without a surface, a surface
beside a coating), and a calibration that frees the index end to end."""

from __future__ import annotations

import dataclasses
import json

import pytest

from helpers import SAMPLES
from test_calibrate import TINY


def _draft(**keys):
    """The plain sample with these ``[PRIVATE WEAVE-SIM]`` keys (lower-cased key -> value text)."""
    from weave.wif import read_wif

    plain = read_wif(SAMPLES / "plain.wif")
    return dataclasses.replace(plain, private={**plain.private, **{k: (v, 0) for k, v in keys.items()}})


def test01_the_surface_is_written_read_back_and_dropped_at_index_1(tmp_path):
    """calibrated_draft writes Surface Index and Surface Roughness where the index is above 1, draft_values reads them
    back through a WIF file; at index 1 the draft gets no surface key (it is written as before)."""
    from weave.private_settings import settings
    from weave.wif import read_wif
    from weave.wif_writer import save_wif
    from weave_sim.twin.parameters import calibrated_draft, draft_values

    plain = _draft()
    twin = calibrated_draft(plain, {"surface_index": 1.45, "surface_roughness": 0.2})
    save_wif(twin, tmp_path / "twin.wif")
    config = settings(read_wif(tmp_path / "twin.wif"))
    assert (config.surface.index, config.surface.roughness) == pytest.approx((1.45, 0.2))
    assert draft_values(read_wif(tmp_path / "twin.wif"))["surface_index"] == pytest.approx(1.45)
    bare = calibrated_draft(twin, {"surface_index": 1.0})
    assert not [k for k in bare.private if k.startswith("surface")]
    assert bare.private == calibrated_draft(plain, {}).private


def test02_the_boxes_and_the_stage():
    """The index's box is 1.2 to 2 (the surface on everywhere in it), the roughness's the schema's 0.05 to 1 on a log
    scale; neither is free by default; both extend the bare yarns in the surface stage, and a draft without a
    surface starts the index at the box's lower end."""
    from weave_sim.twin.calibrate import DEFAULT_FREE, _partition
    from weave_sim.twin.parameters import PARAMETERS, Coordinates, draft_values

    n, a = PARAMETERS["surface_index"], PARAMETERS["surface_roughness"]
    assert (n.lower, n.upper, n.transform) == (1.2, 2.0, "linear")
    assert (a.lower, a.upper, a.transform) == (0.05, 1.0, "log")
    assert not {"surface_index", "surface_roughness"} & set(DEFAULT_FREE)
    params = [PARAMETERS[k] for k in ("cover_warp", "sigma_t", "surface_index", "surface_roughness")]
    assert _partition(params) == ([0], [1], [2, 3])
    draft = _draft()
    coords = Coordinates(params, draft_values(draft), draft)
    assert coords.values(coords.unit(coords.base))["surface_index"] == pytest.approx(1.2)


@pytest.mark.parametrize("keys, free, message", [
    ({}, ("albedo", "surface_roughness"), "surface_roughness is free but the draft has no surface"),
    ({"coating index": "1.5"}, ("surface_index",), "a surface and a coating would be calibrated together"),
    ({"surface index": "1.5"}, ("coating_index",), "a surface and a coating would be calibrated together"),
])
def test03_what_cannot_be_calibrated_is_refused_in_one_line(keys, free, message):
    """A roughness free without a surface, a surface free beside the draft's coating, a coating free beside the
    draft's surface: one InputError line (the draft, --free, what to do); a roughness free on a draft with a
    surface is accepted."""
    from weave.errors import InputError
    from weave_sim.twin.parameters import PARAMETERS, Coordinates, draft_values

    draft = _draft(**keys)
    with pytest.raises(InputError, match=message) as caught:
        Coordinates([PARAMETERS[k] for k in free], draft_values(draft), draft)
    assert "\n" not in str(caught.value) and "--free" in str(caught.value)
    with_surface = _draft(**{"surface index": "1.5"})
    Coordinates([PARAMETERS["surface_roughness"]], draft_values(with_surface), with_surface)


def test04_a_calibration_frees_the_index(mi, tmp_path, capsys, monkeypatch):
    """``weave-sim calibrate --free albedo,surface_index`` on the plain sample (no surface of its own) at a tiny
    budget: the index is fitted within its box (the surface stage moved it from the box's lower end, 1.2), and the
    twin's draft carries the surface with the reported index."""
    from helpers import MECHO, SHARED_DATA
    import weave_sim.twin.calibrate as calibration
    from weave.private_settings import settings
    from weave.wif import read_wif
    from weave_sim.cli.main import main

    full = calibration.CalibrationSettings
    cheap = {**TINY, "fuzz_evaluations": 4, "final_walks": 128}  # the surface's walks are long (its inner reflections)
    monkeypatch.setattr(calibration, "CalibrationSettings", lambda **kw: full(**{**cheap, **kw}))
    out = tmp_path / "twin.wif"
    assert main(["calibrate", str(SHARED_DATA / MECHO), "--draft", str(SAMPLES / "plain.wif"), "-o", str(out),
                 "--free", "albedo,surface_index", "--train-max", "5", "--incidence-max", "13", "--baselines",
                 "none", "--no-progress"]) == 0
    capsys.readouterr()
    report = json.loads(out.with_suffix(".json").read_text())
    index = report["parameters"]["surface_index"]
    assert index["free"] and 1.2 <= index["value_written"] <= 2.0
    assert settings(read_wif(out)).surface.index == pytest.approx(index["value_written"], rel=1e-5)
    stages = {stage["name"]: stage for stage in report["search"]["stages"]}
    assert stages["surface"]["evaluations"] > 0 and index["value_written"] > 1.2
