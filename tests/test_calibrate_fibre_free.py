"""Which parameters a calibration frees and reports on SGGX and HG drafts: ``g`` (the HG phase function's) left
out of the free set where every yarn is SGGX, the note that says so in the report and the command's summary; the
fibre parameters (roughness, twist) listed only where the draft has SGGX yarns."""

from __future__ import annotations

import json

import pytest

from helpers import SAMPLES
from test_calibrate import TINY
from test_calibrate_fibres import sggx_draft


def test01_g_is_dropped_where_every_yarn_is_sggx_and_kept_where_one_is_hg():
    """unused_free: g out of the free set (one note) on an all-SGGX draft; kept, no note, on an HG draft and on one
    whose weft is HG (g sets the weft's HG phase function); g alone on an all-SGGX draft is refused in one line."""
    from weave.errors import InputError
    from weave.wif import read_wif
    from weave_sim.twin.parameters import DEFAULT_FREE, G_UNUSED_NOTE, unused_free

    free, notes = unused_free(DEFAULT_FREE, sggx_draft())
    assert free == tuple(n for n in DEFAULT_FREE if n != "g") and notes == [G_UNUSED_NOTE]
    for draft in (read_wif(SAMPLES / "plain.wif"), sggx_draft(("warp",))):
        assert unused_free(DEFAULT_FREE, draft) == (DEFAULT_FREE, [])
    assert unused_free(("albedo", "sigma_t"), sggx_draft()) == (("albedo", "sigma_t"), [])
    with pytest.raises(InputError, match="g is the only free parameter but every yarn is sggx"):
        unused_free(("g",), sggx_draft())


def test02_the_fibre_parameters_are_reported_only_on_sggx_drafts():
    """reported_parameters: every parameter on a draft with an SGGX system (one is enough), all but
    fibre_roughness and twist on an HG draft."""
    from weave.wif import read_wif
    from weave_sim.twin.parameters import FIBRES, PARAMETERS, reported_parameters

    assert reported_parameters(read_wif(SAMPLES / "plain.wif")) == [n for n in PARAMETERS if n not in FIBRES]
    assert reported_parameters(sggx_draft()) == list(PARAMETERS) == reported_parameters(sggx_draft(("weft",)))


def test03_the_command_on_an_sggx_draft_says_g_was_left_out(mi, tmp_path, capsys, monkeypatch):
    """``weave-sim calibrate --free albedo,g`` on the plain sample with SGGX yarns at a tiny budget: albedo alone
    is fitted (g keeps the draft's value), the report's notes and the summary say why (and name albedo alone as
    shared by warp and weft), and the report lists the fibre parameters (not free)."""
    from helpers import MECHO, SHARED_DATA
    import weave_sim.twin.calibrate as calibration
    from weave.wif_writer import save_wif
    from weave_sim.cli.main import main
    from weave_sim.twin.parameters import G_UNUSED_NOTE

    full = calibration.CalibrationSettings
    monkeypatch.setattr(calibration, "CalibrationSettings", lambda **kw: full(**{**TINY, **kw}))
    draft, out = tmp_path / "fibres.wif", tmp_path / "twin.wif"
    save_wif(sggx_draft(), draft)
    assert main(["calibrate", str(SHARED_DATA / MECHO), "--draft", str(draft), "-o", str(out), "--free",
                 "albedo,g", "--train-max", "5", "--incidence-max", "13", "--baselines", "none", "--no-progress"]) == 0
    printed = capsys.readouterr().out.splitlines()
    report = json.loads(out.with_suffix(".json").read_text())
    assert [n for n, p in report["parameters"].items() if p["free"]] == ["albedo"]
    assert G_UNUSED_NOTE in report["notes"] and f"  note: {G_UNUSED_NOTE}" in printed
    assert "albedo is shared by warp and weft" in report["notes"]  # g, left out, is not said to be shared
    assert {"fibre_roughness", "twist"} <= set(report["parameters"])
    assert [line.split()[0] for line in printed if line.startswith("  ") and " ± " in line] == ["albedo"]
