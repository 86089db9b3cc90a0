"""parse -> write -> parse gives the same draft, for every real file and every sample."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from helpers import SAMPLES
from weave.wif import parse_wif, read_wif, save_wif, write_wif


pytestmark = pytest.mark.filterwarnings("ignore::weave.wif_lexer.WIFWarning")


def differences(a, b) -> list:
    """Fields in which two drafts differ, ignoring where they came from (``source``, ``meta["wif"]``,
    ``meta["defaults"]``: a written draft states the thickness a default gave it) and the line numbers
    of the private section."""
    out = []
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if field.name == "source":
            continue
        if field.name == "meta":
            x, y = ({k: v for k, v in m.items() if k not in ("wif", "defaults")} for m in (x, y))
        if field.name == "private":
            x, y = ({k: v for k, (v, _line) in m.items()} for m in (x, y))
        same = np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y
        if not same:
            out.append(field.name)
    return out


def wif_files(shared_data):
    real = [f for f in sorted((shared_data / "wif").glob("*.wif")) if f.name != "malformed_missing_treadling.wif"
            and f.name != "malformed_weft_color_too_small.wif"]
    return real + sorted(SAMPLES.glob("*.wif"))


def test_parse_write_parse_is_exact(shared_data):
    files = wif_files(shared_data)
    assert len(files) == 17 + 11  # the public files and the project's samples
    for path in files:
        first = read_wif(path)
        text = write_wif(first)
        second = parse_wif(text.encode(), source="rewritten")
        assert differences(first, second) == [], path.name
        assert write_wif(second) == text, path.name  # and the writer is deterministic


def test_written_file_names_weave_sim_and_keeps_unknown_sections(shared_data):
    draft = read_wif(shared_data / "wif" / "fw_defaults_private_sections.wif")
    text = write_wif(draft)
    assert "Source Program=weave-sim" in text and text.count("\r\n") > 10
    again = parse_wif(text)
    assert again.extra_sections["PRIVATE SOMETHING"] == [("empty_something", ""), ("something", "value of something"),
                                                         ("5", "value of key 5")]
    assert again.extra_sections["NOTES"][0] == ("1", "line 1 of notes")


def test_save_wif_is_atomic(tmp_path):
    draft = read_wif(SAMPLES / "twill_2x2.wif")
    target = tmp_path / "out" / "twill.wif"
    save_wif(draft, target)
    assert differences(read_wif(target), draft) == []
    assert [p.name for p in target.parent.iterdir()] == ["twill.wif"]  # no temporary left behind
    broken = dataclasses.replace(draft, threading=draft.threading[:-1])
    with pytest.raises(ValueError, match="threading"):
        save_wif(broken, target)
    assert differences(read_wif(target), draft) == []  # the old file is untouched


def test_programmatic_colours_and_lengths_survive():
    """Values no palette range or unit holds exactly still come back within rounding."""
    draft = read_wif(SAMPLES / "plain.wif")
    draft.warp_colors = np.linspace(0, 1, draft.ends * 3).reshape(-1, 3) ** 1.7
    draft.weft_thickness_mm = draft.weft_thickness_mm * np.pi / 3
    draft.meta = {}
    again = parse_wif(write_wif(draft))
    assert np.allclose(again.warp_colors, draft.warp_colors, atol=0.5 / 65535)
    assert np.allclose(again.weft_thickness_mm, draft.weft_thickness_mm, rtol=1e-15)
