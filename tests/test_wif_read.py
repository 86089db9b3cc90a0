"""Reading WIF: every real file, drawdowns worked out by hand, the malformed files, and the oddities."""

from __future__ import annotations

import re

import numpy as np
import pytest

from weave.errors import InputError
from weave.wif import parse_wif, read_wif
from weave.wif_lexer import WIFWarning

pytestmark = pytest.mark.filterwarnings("ignore::weave.wif_lexer.WIFWarning")  # asserted where they matter

MALFORMED = ("malformed_default_warp_color_too_big.wif", "malformed_missing_treadling.wif",
             "malformed_weft_color_too_small.wif")


def real_files(shared_data, malformed=False):
    files = sorted((shared_data / "wif").glob("*.wif"))
    return [f for f in files if f.name.startswith("malformed_") == malformed]


def header_count(text: str, section: str, key: str) -> int:
    """``key`` of ``[section]`` found with a regex: a check independent of the lexer."""
    body = re.search(rf"^\[{section}\][^\[]*", text, flags=re.M | re.I).group(0)
    return int(re.search(rf"^{key}\s*=\s*(\d+)", body, flags=re.M | re.I).group(1))


def rows(draft):
    return ["".join("1" if v else "0" for v in row) for row in draft.interlacement()]


def test_every_real_file_parses_with_its_header_counts(shared_data):
    files = real_files(shared_data)
    assert len(files) == 16
    assert tuple(f.name for f in real_files(shared_data, malformed=True)) == MALFORMED
    for path in files:
        text = path.read_bytes().decode("latin-1")
        draft = read_wif(path)
        assert draft.ends == header_count(text, "WARP", "Threads"), path.name
        assert draft.picks == header_count(text, "WEFT", "Threads"), path.name
        assert draft.shafts == header_count(text, "WEAVING", "Shafts"), path.name
        assert draft.interlacement().shape == (draft.picks, draft.ends)
        assert draft.warp_colors.shape == (draft.ends, 3) and draft.weft_colors.shape == (draft.picks, 3)
        assert np.all(draft.warp_spacing_mm > 0) and np.all(draft.weft_thickness_mm > 0)


# Worked out by hand from threading x tie-up x treadling (or the liftplan), see each comment.
HAND_DRAWDOWNS = {
    # threading end1..4 -> shafts 2,3,4,1; treadles 6,5,4,3,2,1 tie {2,4},{1,3},{1,2,4},{1,3,4},{2,3,4},{1,2,3}
    "fw_two_color_single_treadles.wif": ["1010", "0101", "1011", "0111", "1110", "1101"],
    # the same, sinking shed: the listed shafts go down, so every cell flips
    "fw_two_color_single_treadles_sinking_shed.wif": ["0101", "1010", "0100", "1000", "0001", "0010"],
    # liftplan {1,2,4},{1,3},{1,2,4},{1,3,4},{2,3,4},{1,2,3} on the same threading
    "fw_two_color_liftplan.wif": ["1011", "0101", "1011", "0111", "1110", "1101"],
    # treadles (1,6),(5),(1,2,4),(1,3,4),(2,3,4),(1,2,3) with tie-up 1..4 = shaft 1..4, 5={1,3}, 6={2,4}:
    # the same lifts as the liftplan file
    "fw_two_color_multi_treadles.wif": ["1011", "0101", "1011", "0111", "1110", "1101"],
    # ends 1,2,4 unthreaded (empty, 0, missing), end 3 on shaft 4, end 5 on shaft 1;
    # picks: treadles (1,6)={1}, (5)={}, (0,2,5)={2,4}, 0, empty, missing
    "fw_defaults_private_sections.wif": ["00001", "00000", "00100", "00000", "00000", "00000"],
    # threading 3,2,-,- (line '3' has no '=', '5=0' is past Threads=4); liftplan {1,2,4},{},{},{3,4}
    "fw_liftplan_defaults.wif": ["0100", "0000", "0000", "1000", "0000", "0000"],
    # the WIF standard's 2/2 twill: straight threading, treadles lift {1,2},{2,3},{3,4},{1,4}
    "wifstandard_v1_1_twill_color_and_weave.wif": ["11001100", "01100110", "00110011", "10011001"] * 2,
}


@pytest.mark.parametrize("name", sorted(HAND_DRAWDOWNS))
def test_drawdown_matches_hand_worked_rows(shared_data, name):
    draft = read_wif(shared_data / "wif" / name)
    assert rows(draft) == HAND_DRAWDOWNS[name]


def test_real_file_details(shared_data):
    wif = shared_data / "wif"
    standard = read_wif(wif / "wifstandard_v1_1_twill_color_and_weave.wif")
    # inline ';' comments dropped; ends 2,4,6,8 light (240/255), picks 1,3,5,7 dark (32/255)
    assert np.array_equal(standard.warp_colors[:, 0] * 255, [32, 240] * 4)
    assert np.array_equal(standard.weft_colors[:, 0] * 255, [32, 240] * 4)
    assert np.allclose(standard.warp_spacing_mm, 0.05 * 25.4)  # Units=Inches (capitalised)
    assert standard.liftplan is not None and standard.tieup is not None

    weaveit = read_wif(wif / "weaveit_multibyte_multitreadled_crlf.wif")
    assert weaveit.treadling[0] == (1, 5)  # several treadles per pick
    assert np.allclose(weaveit.warp_thickness_mm, 0.04167 * 25.4)  # 'Units=Inches ' with a trailing blank
    assert "PRIVATE IWEAVEIT YARNS" in weaveit.extra_sections

    shadow = read_wif(wif / "fw_shadow_weave_thick_thin.wif")
    assert np.allclose(shadow.warp_spacing_mm[:4], [2.12, 4.24, 2.12, 4.24])  # per-thread [WARP SPACING], cm
    colors = read_wif(wif / "fw_simple_colors_draft_crlf.wif")  # Range=0,999
    assert np.allclose(colors.warp_colors[0], np.array([799, 399, 932]) / 999)


def test_header_counts_that_disagree_with_the_data_warn(shared_data):
    with pytest.warns(WIFWarning, match=r"Treadles=4 but the data use up to 6"):
        draft = read_wif(shared_data / "wif" / "fw_simple_draft_crlf.wif")  # 6 tie-up rows under Treadles=4
    assert draft.treadles == 6 and len(draft.tieup) == 6
    with pytest.warns(WIFWarning, match="past the thread count 4"):
        read_wif(shared_data / "wif" / "fw_liftplan_defaults.wif")


def test_colour_index_past_the_table_is_a_warning(shared_data):
    """[WARP] Color=11 with a 10-colour table: the draft is intact, one colour is unknown -> warn, use grey."""
    with pytest.warns(WIFWarning, match=r"past the colour table \(10 entries; first: Color=11\)"):
        draft = read_wif(shared_data / "wif" / "malformed_default_warp_color_too_big.wif")
    assert np.allclose(draft.warp_colors[4:], 128 / 255)  # ends without a [WARP COLORS] entry
    assert np.allclose(draft.warp_colors[0], 1.0)  # 1=1 from the table


def test_colour_index_zero_is_an_error(shared_data):
    """WIF numbers colours from 1: an index 0 means a 0-based writer, every colour off by one -> error."""
    with pytest.raises(InputError) as err:
        read_wif(shared_data / "wif" / "malformed_weft_color_too_small.wif")
    assert (err.value.section, err.value.line) == ("WARP COLORS", 32)
    assert "below 1" in str(err.value)


def test_tieup_without_treadling_is_an_error(shared_data):
    """No treadling and no liftplan: which shafts each pick lifts is unknown, no drawdown exists."""
    with pytest.raises(InputError) as err:
        read_wif(shared_data / "wif" / "malformed_missing_treadling.wif")
    assert err.value.section == "TIEUP" and "malformed_missing_treadling.wif" in str(err.value)


def test_missing_or_unreadable_file(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        read_wif(tmp_path / "absent.wif")
    with pytest.raises(InputError, match="cannot read"):
        read_wif(tmp_path)  # a folder


# ---- oddities, on a small draft written here -------------------------------------------------------

BASE = """[WEAVING]
Shafts=2
Treadles=2
Rising Shed={shed}
[WARP]
Threads=2
Units={units}
Spacing=1
[WEFT]
Threads=2
Spacing=1
[THREADING]
1=1
2=2
[TIEUP]
1=1
2=2
[TREADLING]
1=1
2=2
"""


def small(**kw):
    fields = {"shed": "true", "units": "centimeters", **kw}
    return BASE.format(**fields)


@pytest.mark.parametrize("end", ["\n", "\r\n", "\r"])
def test_line_ends_and_bom(end):
    text = small().replace("\n", end)
    for data in (text.encode(), b"\xef\xbb\xbf" + text.encode()):
        assert rows(parse_wif(data)) == ["10", "01"]


@pytest.mark.parametrize("word,rising", [("true", True), ("Yes", True), ("ON", True), ("1", True),
                                          ("false", False), ("no", False), ("Off", False), ("0", False)])
def test_booleans(word, rising):
    draft = parse_wif(small(shed=word))
    assert draft.rising_shed is rising
    assert rows(draft) == (["10", "01"] if rising else ["01", "10"])


@pytest.mark.parametrize("units,mm", [("centimeters", 10.0), ("Inches", 25.4), ("decipoints", 25.4 / 720)])
def test_units(units, mm):
    assert parse_wif(small(units=units)).warp_spacing_mm == pytest.approx([mm, mm])


def test_latin1_keys_in_any_case_and_unknown_sections():
    text = small().replace("[WEAVING]", "[weaving]").replace("Shafts=2", "SHAFTS = 2")
    text = "[TEXT]\nTitle=Étamine ; café\n" + text + "[YARNS]\n1=cotton\n[PRIVATE FOO]\nx=1 ;kept\n"
    draft = parse_wif(text.encode("latin-1"))
    assert draft.title == "Étamine ; café"  # [TEXT] is kept verbatim
    assert draft.shafts == 2
    assert draft.extra_sections == {"YARNS": [("1", "cotton")], "PRIVATE FOO": [("x", "1 ;kept")]}


def test_liftplan_wins_over_tieup_and_treadling_and_a_disagreement_warns():
    text = small() + "[LIFTPLAN]\n1=2\n2=1\n"
    with pytest.warns(WIFWarning, match="differ on 2 pick"):
        draft = parse_wif(text)
    assert rows(draft) == ["01", "10"]


def test_threads_missing_is_taken_from_the_data():
    text = small().replace("[WARP]\nThreads=2\n", "[WARP]\n")
    with pytest.warns(WIFWarning, match="Threads missing; 2 taken"):
        assert parse_wif(text).ends == 2


def test_threading_on_several_shafts():
    text = small().replace("[THREADING]\n1=1\n", "[THREADING]\n1=1,2\n")
    assert rows(parse_wif(text)) == ["10", "11"]


@pytest.mark.parametrize("change,section,line", [
    (("Spacing=1\n[WEFT]", "Spacing=abc\n[WEFT]"), "WARP", 8),
    (("Spacing=1\n[WEFT]", "Spacing=0\n[WEFT]"), "WARP", 8),
    (("Units=centimeters", "Units=furlongs"), "WARP", 7),
    (("[THREADING]\n1=1", "[THREADING]\n1=x"), "THREADING", 13),
    (("[THREADING]\n1=1", "[THREADING]\none=1"), "THREADING", 13),
    (("[TIEUP]\n1=1", "[TIEUP]\n1=-1"), "TIEUP", 16),
    (("Rising Shed=true", "Rising Shed=maybe"), "WEAVING", 4),
    (("Threads=2\nUnits", "Threads=99999999\nUnits"), "WARP", 6),
    (("[THREADING]\n1=1", "[THREADING]\n1=123456"), "WEAVING", None),
])
def test_bad_values_name_section_and_line(change, section, line):
    with pytest.raises(InputError) as err:
        parse_wif(small().replace(*change), source="x.wif")
    assert (err.value.file, err.value.section, err.value.line) == ("x.wif", section, line)


@pytest.mark.parametrize("text,match", [
    ("", "no WIF sections"),
    ("[WARP\nThreads=2\n", "not closed"),
    (small().replace("[THREADING]\n1=1\n2=2\n", ""), r"no \[THREADING\]"),
    (small().replace("[TREADLING]\n1=1\n2=2\n", "").replace("[TIEUP]\n1=1\n2=2\n", ""), "neither"),
    (small().replace("Threads=2\nUnits", "Threads=0\nUnits"), "at least one thread"),
])
def test_unusable_drafts(text, match):
    with pytest.raises(InputError, match=match):
        parse_wif(text)


def naive_interlacement(draft):
    """Pick by pick, end by end, as a weaver reads a draft (the reference for Draft.interlacement)."""
    out = np.zeros((draft.picks, draft.ends), dtype=bool)
    for j in range(draft.picks):
        if draft.liftplan is not None:
            lifted = set(draft.liftplan[j])
        else:
            lifted = set()
            for t in draft.treadling[j]:
                if t <= len(draft.tieup):
                    lifted |= set(draft.tieup[t - 1])
        for i, shafts in enumerate(draft.threading):
            out[j, i] = any(s in lifted for s in shafts)
    return out if draft.rising_shed else ~out


def test_vectorised_interlacement_matches_the_naive_reading(shared_data):
    for path in real_files(shared_data):
        draft = read_wif(path)
        if draft.ends * draft.picks <= 500_000:
            assert np.array_equal(draft.interlacement(), naive_interlacement(draft)), path.name
