"""weave.turnover: the draft of the cloth's back face in the turned-over frame (docs/formats.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import SAMPLES, with_private

from weave.private_settings import settings
from weave.turnover import turned_over
from weave.wif import read_wif
from weave.wif_writer import save_wif

#: The per-thread arrays of a draft.
ARRAYS = ("warp_colors", "weft_colors", "warp_spacing_mm", "weft_spacing_mm", "warp_thickness_mm",
          "weft_thickness_mm")


def _ramp_weft(draft):
    """``draft`` with a different colour on every pick, so that a wrong pick order shows."""
    ramp = np.linspace(0.0, 1.0, draft.picks)
    return dataclasses.replace(draft, weft_colors=np.stack([ramp, 1.0 - ramp, 0.5 + 0 * ramp], axis=1))


def _twisted(draft):
    """``draft`` with SGGX fibres twisted differently in the two systems."""
    private = dict(draft.private)
    private.update({"warp fibre model": ("sggx", 901), "weft fibre model": ("sggx", 902),
                    "warp twist": ("30", 903), "weft twist": ("-12.5", 904)})
    return dataclasses.replace(draft, private=private)


@pytest.mark.parametrize("name", ["twill_3x1", "plain_uneven", "satin_5", "gingham"])
def test_turned_twice_is_the_original(name):
    draft = _twisted(read_wif(SAMPLES / f"{name}.wif"))
    twice = turned_over(turned_over(draft))
    np.testing.assert_array_equal(twice.interlacement(), draft.interlacement())
    for array in ARRAYS:
        np.testing.assert_array_equal(getattr(twice, array), getattr(draft, array), err_msg=array)
    assert settings(twice) == settings(draft)
    assert twice.private == draft.private


@pytest.mark.parametrize("name", ["twill_3x1", "plain_uneven", "satin_5"])
def test_turned_complements_and_reverses_the_picks(name):
    draft = read_wif(SAMPLES / f"{name}.wif")
    turned = turned_over(draft)
    np.testing.assert_array_equal(turned.interlacement(), ~draft.interlacement()[::-1])
    np.testing.assert_array_equal(turned.weft_thickness_mm, draft.weft_thickness_mm[::-1])
    np.testing.assert_array_equal(turned.weft_spacing_mm, draft.weft_spacing_mm[::-1])
    np.testing.assert_array_equal(turned.warp_thickness_mm, draft.warp_thickness_mm)
    np.testing.assert_array_equal(turned.warp_spacing_mm, draft.warp_spacing_mm)


def test_turned_liftplan_draft():
    """A liftplan draft (it wins over tie-up + treadling) turns the same way."""
    draft = read_wif(SAMPLES / "twill_3x1.wif")
    lifted = draft.lift_matrix()
    liftplan = [tuple(int(s) for s in np.flatnonzero(row)) or None for row in lifted]
    as_liftplan = dataclasses.replace(draft, liftplan=liftplan, tieup=None, treadling=None, treadles=0)
    np.testing.assert_array_equal(as_liftplan.interlacement(), draft.interlacement())
    np.testing.assert_array_equal(turned_over(as_liftplan).interlacement(), turned_over(draft).interlacement())


def test_twill_3x1_warp_face_becomes_weft_face():
    draft = read_wif(SAMPLES / "twill_3x1.wif")
    assert draft.interlacement().mean() == 0.75
    assert turned_over(draft).interlacement().mean() == 0.25


def test_plain_turned_is_plain_shifted_by_one_pick():
    """The back of a plain weave is the plain weave shifted by one pick; the reversed pick order of an
    even number of picks shifts it once more, back onto itself."""
    draft = read_wif(SAMPLES / "plain.wif")
    weave = draft.interlacement()
    assert draft.picks % 2 == 0
    np.testing.assert_array_equal(~weave, np.roll(weave, 1, axis=0))
    np.testing.assert_array_equal(turned_over(draft).interlacement(), np.roll(weave, 1, axis=0)[::-1])
    np.testing.assert_array_equal(turned_over(draft).interlacement(), weave)


@pytest.mark.parametrize("name", ["twill_3x1", "gingham", "twill_stripe", "satin_colour"])
def test_back_colours_are_the_turned_drafts_face_colours(name):
    """``Draft.face_colors(back=True)`` (the drawdown's own back) is the turned draft's face, its pick
    order reversed (y -> -y); the ends keep their columns (x unchanged)."""
    draft = _ramp_weft(read_wif(SAMPLES / f"{name}.wif"))
    np.testing.assert_array_equal(turned_over(draft).face_colors(), draft.face_colors(back=True)[::-1])
    # and the mirroring matters: without the reversal the colours differ (every pick has its own)
    assert not np.array_equal(turned_over(draft).face_colors(), draft.face_colors(back=True))


def test_twist_is_negated_and_the_rest_of_the_settings_kept():
    draft = _twisted(with_private(read_wif(SAMPLES / "plain_uneven.wif"), Fuzz_Sigma_t="2.5", Fuzz_Height="0.05",
                                  Coating_Index="1.4"))
    front, back = settings(draft), settings(turned_over(draft))
    assert (back.warp.twist_deg, back.weft.twist_deg) == (-30.0, 12.5)
    assert back.warp == dataclasses.replace(front.warp, twist_deg=-30.0)
    assert back.weft == dataclasses.replace(front.weft, twist_deg=12.5)
    assert (back.fuzz, back.coating, back.seed) == (front.fuzz, front.coating, front.seed)


def test_turned_draft_survives_a_wif_round_trip(tmp_path):
    """Writing and reading commute with turning over (the writer rounds colours to its palette and
    lengths to its units, the same way for both)."""
    draft = _twisted(_ramp_weft(read_wif(SAMPLES / "plain_uneven.wif")))
    save_wif(turned_over(draft), tmp_path / "back.wif")
    save_wif(draft, tmp_path / "front.wif")
    back, front = read_wif(tmp_path / "back.wif"), read_wif(tmp_path / "front.wif")
    assert not back.rising_shed
    np.testing.assert_array_equal(back.interlacement(), turned_over(draft).interlacement())
    for array in ARRAYS:
        np.testing.assert_array_equal(getattr(back, array), getattr(turned_over(front), array), err_msg=array)
    assert settings(back) == settings(turned_over(draft))
