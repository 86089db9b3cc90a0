"""The [PRIVATE WEAVE-SIM] section: typed, validated settings, with the line of a bad value."""

from __future__ import annotations

import dataclasses

import pytest

from helpers import SAMPLES
from weave.errors import InputError
from weave.private_settings import WeaveSimSettings, YarnSettings, override, settings, validated
from weave.wif import parse_wif, read_wif, write_wif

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
    ("Warp Sigma_t=0", "> 0"), ("Weft Albedo=1.5", "[0, 1]"), ("Warp G=1", "(-1, 1)"),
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

