"""Defaults for real drafts: what the file leaves unsaid, what is assumed, what that implies, and the warnings.

The real files are the public ones in ``../shared/data/wif`` (through the ``shared_data``
fixture); the project's samples give everything and must stay silent.
"""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest

from helpers import SAMPLES
from weave.analysis import minimal_repeat
from weave.defaults import DEFAULTS, DefaultWarning, default_warnings, describe_defaults
from weave.private_settings import YarnSettings
from weave.wif import read_wif
from weave.wif_format import DEFAULT_SPACING_MM
from weave_sim.cli.main import main

NO_THICKNESS = "fw_two_color_single_treadles.wif"  # FiberWorks, 4 × 6, spacing 0.212 cm, no thickness
EQUAL_THICKNESS = "fw_simple_draft_crlf.wif"  # writes Thickness = Spacing (the program's default)


def read_quietly(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_wif(path)


def real_files(shared_data):
    """The 16 well-formed real drafts (the three ``malformed_*`` ones are malformed on purpose)."""
    files = [f for f in sorted((shared_data / "wif").glob("*.wif")) if not f.name.startswith("malformed_")]
    assert len(files) == 16
    return files


def test01_the_defaults_themselves():
    assert DEFAULTS["spacing_mm"] == pytest.approx(25.4 / 12) == DEFAULT_SPACING_MM
    assert (DEFAULTS["sigma_t_per_mm"], DEFAULTS["albedo"], DEFAULTS["g"]) == (4.0, 0.9, 0.7)
    assert DEFAULTS["thickness"] == "= spacing" and DEFAULTS["thickness_cv"] == 0.0
    # the optical depth the defaults imply for a default-spaced yarn: σ_t × thickness
    assert YarnSettings().sigma_t_per_mm * DEFAULT_SPACING_MM == pytest.approx(8.467, abs=1e-3)


def test02_every_real_file_is_described(shared_data):
    touching = 0
    for path in real_files(shared_data):
        draft = read_quietly(path)
        doc = describe_defaults(draft)
        json.dumps(doc)  # the info --json document carries it
        # none of the real files gives optics: all three fields of both systems are defaults
        assert set(doc["optics"]) == {"warp", "weft"} and all(len(v) == 3 for v in doc["optics"].values())
        ends, picks = minimal_repeat(draft)
        for system, thickness in (("warp", draft.warp_thickness_mm[:ends]), ("weft", draft.weft_thickness_mm[:picks])):
            assert doc["optical_depth"][system] == pytest.approx(4.0 * thickness.mean())  # σ_t × thickness
            assert 4.0 <= doc["optical_depth"][system] <= 21.0  # 1.06 to 5.08 mm yarns
        for key, d in doc["lengths"].items():
            system, what = key.split()
            assert what == "thickness" and 0 < d["threads"] <= d["of"]
            spacing = draft.warp_spacing_mm if system == "warp" else draft.weft_spacing_mm
            thickness = draft.warp_thickness_mm if system == "warp" else draft.weft_thickness_mm
            np.testing.assert_array_equal(thickness, spacing)  # the default: each thread fills its cell
        messages = default_warnings(draft)
        assert any("optics not in the file" in m for m in messages) and all("\n" not in m for m in messages)
        if doc["cover"] >= 0.999:
            touching += 1
            assert any("yarns touching" in m and "85%" in m for m in messages), path.name
        else:
            assert not any("yarns touching" in m for m in messages), path.name
    assert touching == 15  # all but the shadow weave, whose wide spacings leave gaps


def test03_missing_and_written_thickness_are_told_apart(shared_data):
    missing = read_quietly(shared_data / "wif" / NO_THICKNESS)
    assert missing.meta["defaults"] == {"warp thickness": 4, "weft thickness": 6}
    assert "no warp and weft thickness in the file" in default_warnings(missing)[0]
    written = read_quietly(shared_data / "wif" / EQUAL_THICKNESS)
    assert written.meta["defaults"] == {}
    assert "thickness equal to their spacing" in default_warnings(written)[0]


def test04_samples_say_everything(mi):
    for path in sorted(SAMPLES.glob("*.wif")):
        draft = read_quietly(path)
        assert draft.meta["defaults"] == {} and default_warnings(draft) == [], path.name
        assert describe_defaults(draft)["optics"] == {}


def test05_overrides_silence_the_optics_warning(shared_data):
    draft = read_quietly(shared_data / "wif" / NO_THICKNESS)
    all_fields = ["sigma_t_per_mm", "albedo", "g"]
    messages = default_warnings(draft, overridden={"warp": all_fields, "weft": all_fields})
    assert len(messages) == 1 and "yarns touching" in messages[0]
    partly = default_warnings(draft, overridden={"warp": ["sigma_t_per_mm"]})
    assert any(m.split(": ", 1)[1].startswith("some optics not in the file") for m in partly)


def test06_info_prints_the_defaults(shared_data, capsys):
    path = str(shared_data / "wif" / NO_THICKNESS)
    assert main(["info", path]) == 0
    out, err = capsys.readouterr()
    assert err == ""  # info describes; the warnings come where a sweep depends on the defaults
    lines = out.splitlines()
    optics = next(line for line in lines if line.startswith("  optics "))
    assert "σ_t 4/mm, albedo 0.9, g 0.7 for both systems (defaults: not in the file)" in optics
    assert "optical depth σ_t × thickness 8.48 warp, 8.48 weft" in optics
    assert any(line.startswith("  defaults   warp thickness = spacing (4 of 4 threads)") for line in lines)
    assert sum(line.startswith("  note ") for line in lines) == 2
    assert main(["info", path, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["optics"]["warp"] == {"sigma_t_per_mm": 4.0, "albedo": 0.9, "g": 0.7}
    assert doc["defaults"]["cover"] == 1.0 and len(doc["defaults"]["warnings"]) == 2
    assert main(["info", str(SAMPLES / "plain.wif")]) == 0
    out = capsys.readouterr().out
    assert "(from the file)" in out and "  defaults " not in out and "  note " not in out


def test07_run_prints_the_defaults(shared_data, capsys, tmp_path, monkeypatch):
    from weave_sim.pipeline import runner

    plan = runner.plan
    monkeypatch.setattr(runner, "plan", lambda settings: plan(settings)[:1])  # the info stage alone
    assert main(["run", str(shared_data / "wif" / NO_THICKNESS), "-o", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "optics     σ_t 4/mm" in out and "yarns touching" in out and "defaults   warp thickness" in out
    assert json.loads((tmp_path / "out" / "info.json").read_text())["defaults"]["lengths"]


def test08_the_default_drives_the_answer(mi, shared_data):
    """Touching yarns: the draft's cover is 1 (no open area), yet the tile passes light straight
    through the geometry's 85 % margin: T_b comes from the default, hence the warning."""
    from sim.ballistic import ballistic_transmittance
    from sim.pipeline import prepare_fabric, simulate_draft

    path = shared_data / "wif" / NO_THICKNESS
    with pytest.warns(DefaultWarning) as record:
        fabric = prepare_fabric(path)
    messages = [str(w.message) for w in record if issubclass(w.category, DefaultWarning)]
    assert len(messages) == 2 and "yarns touching" in messages[0] and "8.48" in messages[1]
    assert fabric.defaults["cover"] == 1.0
    t_b = ballistic_transmittance(fabric.scene, [[0.0, 0.0, 1.0]], rays_per_light=16384)[0]
    # open area 0 by the draft's cover, 3.26 % by the geometry. Deterministic (a lattice of rays): 16384
    # rays are within 5e-5 of 65536 and 262144 rays' value; fails for a 0.5 % change in T_b
    assert t_b == pytest.approx(0.03262, abs=1e-4)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        prepare_fabric(path, optics={s: {"sigma_t_per_mm": 2.0, "albedo": 0.8, "g": 0.5} for s in ("warp", "weft")})
    messages = [str(w.message) for w in caught if issubclass(w.category, DefaultWarning)]
    assert len(messages) == 1 and "yarns touching" in messages[0]
    # the sweep's sidecar carries what was assumed
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sweep = simulate_draft(fabric, photons=256, batch_photons=64)
    record = sweep.as_sweep_file().sidecar["fabric"]["defaults"]
    assert record["lengths"]["weft thickness"]["threads"] == 6 and record["optics"]["weft"]["sigma_t_per_mm"] == 4.0
    assert dataclasses.asdict(fabric.settings)["warp"]["sigma_t_per_mm"] == 4.0
