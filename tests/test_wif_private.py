"""The [PRIVATE WEAVE-SIM] section: typed, validated settings, with the line of a bad value."""

from __future__ import annotations

import dataclasses
import math
import re

import pytest

from helpers import REPO, SAMPLES
from weave.errors import InputError
from weave.private_settings import WeaveSimSettings, YarnSettings, override, settings, validated
from weave.wif import parse_wif, read_wif, write_wif
from weave.yarn_schema import QUANTITIES

DRAFT = """[WEAVING]
Shafts=2
Treadles=2
[WARP]
Threads=2
Spacing=0.05
[WEFT]
Threads=2
Spacing=0.05
[THREADING]
1=1
2=2
[LIFTPLAN]
1=1
2=2
[PRIVATE WEAVE-SIM]
"""
FIRST_KEY_LINE = DRAFT.count("\n") + 1


def private(*lines):
    return parse_wif(DRAFT + "\n".join(lines) + "\n", source="p.wif")


def test_defaults_without_the_section():
    assert settings(read_wif(SAMPLES / "twill_2x2.wif")).warp.thickness_cv == 0.0
    assert settings(parse_wif(DRAFT.replace("[PRIVATE WEAVE-SIM]\n", ""))) == WeaveSimSettings()
    assert WeaveSimSettings().warp == YarnSettings(4.0, 0.9, 0.7, 0.0, 1.0)


def test_keys_in_any_case_with_comments():
    got = settings(private("WEFT  ALBEDO = 0.5 ; half", "weft thickness cv=0.2", "Warp Sigma_t=12", "seed=42"))
    assert got.weft.albedo == 0.5 and got.weft.thickness_cv == 0.2
    assert got.warp.sigma_t_per_mm == 12.0 and got.seed == 42
    assert got.warp.albedo == 0.9  # untouched keys keep their defaults
    assert settings(private("Weft Flattening=4")).weft.flattening == 4.0
    assert settings(private("Weft Flattening=4")).warp.flattening == 1.0  # round by default


@pytest.mark.parametrize("line,allowed", [
    ("Warp Sigma_t=-1", ">= 0"), ("Weft Albedo=1.5", "[0, 1]"), ("Warp G=1", "(-1, 1)"),
    ("Weft Thickness CV=-0.1", "[0, 1)"), ("Warp Correlation Length=0", "> 0"),
    ("Seed=-3", "[0, 4294967296)"), ("Seed=1.5", "integer"), ("Warp G=strong", "not a number"),
    ("Weft Flattening=0.5", "[1, 20]"), ("Warp Fill=1", "(0, 1)"),
])
def test_bad_values_name_file_section_line_and_range(line, allowed):
    with pytest.raises(InputError) as err:
        settings(private("Weft G=0.5", line))
    assert (err.value.file, err.value.section, err.value.line) == ("p.wif", "PRIVATE WEAVE-SIM", FIRST_KEY_LINE + 1)
    assert allowed in str(err.value)


def test_unknown_keys_warn():
    with pytest.warns(UserWarning, match="unknown key 'weft colour'"):
        assert settings(private("Weft Colour=red")) == WeaveSimSettings()


def test_overrides_are_validated():
    base = settings(read_wif(SAMPLES / "plain_uneven.wif"))
    changed = override(base, "weft", thickness_cv=0.3, albedo=None)
    assert changed.weft == dataclasses.replace(base.weft, thickness_cv=0.3)
    with pytest.raises(InputError, match="Weft Albedo=2.0 must be in"):
        override(base, "weft", albedo=2.0)
    with pytest.raises(InputError, match="Seed"):
        validated(dataclasses.replace(base, seed=-1))


def test_the_section_survives_a_rewrite():
    draft = read_wif(SAMPLES / "plain_uneven.wif")
    text = write_wif(draft)
    assert "Weft Thickness CV=0.15" in text
    assert settings(parse_wif(text)) == settings(draft)



def _outside(q):
    """Values just outside each bound of quantity ``q`` (an open bound itself, a closed one's next step out)."""
    out = [q.lower if q.lower_open else q.lower - 0.5, math.nan]
    if math.isfinite(q.upper):
        out.append(q.upper if q.upper_open else q.upper + 0.5)
    else:
        out.append(math.inf)
    return out


@pytest.mark.parametrize("q", [q for q in QUANTITIES if not q.choices], ids=lambda q: q.wif_key("warp"))
def test_the_draft_and_the_tracer_refuse_the_same_values_with_one_message(q):
    """One table, one validation: a value outside a quantity's range stops the draft reader on its
    line and the tracer's media (:mod:`sim.optics`, where it has the quantity; NaN and infinity
    too) with the same words; a closed bound itself passes both."""
    from sim.optics import Coating, Fuzz, Surface, YarnOptics

    medium = {"yarn": lambda v: YarnOptics(**{"sigma_t_per_mm": 1.0, "albedo": 0.5, "g": 0.0, q.field: v}),
              "fuzz": lambda v: Fuzz(**{q.field: v}), "coating": lambda v: Coating(**{q.field: v}),
              "surface": lambda v: Surface(**{q.field: v})}[q.group]
    traced = q.group != "yarn" or q.field in ("sigma_t_per_mm", "albedo", "g", "fibre_roughness", "twist_deg")
    for value in _outside(q):
        if math.isfinite(value):  # the reader takes "nan" and "inf" for no number at all
            with pytest.raises(InputError) as err:
                settings(private(f"{q.wif_key('weft')}={value!r}"))
            assert (err.value.section, err.value.line) == ("PRIVATE WEAVE-SIM", FIRST_KEY_LINE)
            assert err.value.message == f"{q.wif_key('weft')}={value!r} must be {q.allowed()}"
        if traced:
            with pytest.raises(InputError) as err:
                medium(value)
            assert err.value.section == "optics" and err.value.message.endswith(f"must be {q.allowed()}")
    sggx = ("Weft Fibre Model=sggx",) if q.field == "fibre_diffuse" else ()  # refused away from 0 with hg
    for value in [b for b, open_ in ((q.lower, q.lower_open), (q.upper, q.upper_open)) if not open_ and b < math.inf]:
        assert getattr(getattr(settings(private(f"{q.wif_key('weft')}={value!r}", *sggx)), "weft" if q.group == "yarn"
                               else q.group), q.field) == value
        if traced:
            assert getattr(medium(value), q.field) == value


def test_the_fibre_model_is_a_word_refused_with_its_choices():
    """``Fibre Model`` takes a word (any case), not a number: an unknown one stops the reader on its
    line and the tracer's media with the words allowed."""
    from sim.optics import YarnOptics

    assert settings(private("Warp Fibre Model = SGGX", "Warp Fibre Roughness=0.3", "Warp Twist=-20")).warp == \
        dataclasses.replace(YarnSettings(), fibre_model="sggx", fibre_roughness=0.3, twist_deg=-20.0)
    assert settings(private("Warp Fibre Model=sggx")).weft.fibre_model == "hg"
    with pytest.raises(InputError) as err:
        settings(private("Weft G=0.5", "Weft Fibre Model=isotropic"))
    assert (err.value.section, err.value.line) == ("PRIVATE WEAVE-SIM", FIRST_KEY_LINE + 1)
    assert err.value.message == "Weft Fibre Model='isotropic' must be one of hg, sggx"
    with pytest.raises(InputError) as err:
        YarnOptics(1.0, 0.5, 0.0, fibre_model="mie")
    assert err.value.section == "optics" and err.value.message == "Yarn Fibre Model='mie' must be one of hg, sggx"


def test_the_formats_doc_lists_the_schema_ranges_and_defaults():
    """docs/formats.md's [PRIVATE WEAVE-SIM] table gives every quantity's range and default as the schema does."""
    rows = {}
    for line in (REPO / "docs" / "formats.md").read_text().splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]  # not at an escaped \|
        if len(cells) == 4 and cells[0].startswith("`"):
            keys = re.findall(r"`([^`]+)`", cells[0])
            ranges, defaults = cells[2].split(" / "), cells[3].split(" / ")
            for i, key in enumerate(keys):
                rows[key] = (ranges[min(i, len(ranges) - 1)], defaults[min(i, len(defaults) - 1)])
    for q in QUANTITIES:
        for key in {q.wif_key("warp"), q.wif_key("weft")}:
            written, default = rows[key]
            assert written.replace("−", "-").replace("≥", ">=") == q.range_text(), key
            assert (default if q.choices else float(default)) == q.default, key
