"""The project's samples: valid WIF 1.1 with thickness and spacing sections, named right by weave_class."""

from __future__ import annotations

import re

import numpy as np
import pytest

from helpers import SAMPLES
from weave.analysis import describe, openness
from weave.private_settings import settings
from weave.wif import read_wif


EXPECTED = {
    "plain.wif": ("plain", (2, 2)),
    "plain_uneven.wif": ("plain", (2, 8)),
    "basket_2x2.wif": ("basket 2x2", (4, 4)),
    "twill_2x2.wif": ("twill 2/2 Z", (4, 4)),
    "twill_3x1.wif": ("twill 3/1 Z", (4, 4)),
    "satin_5.wif": ("satin 5/2 warp-faced", (5, 5)),
    "satin_8.wif": ("satin 8/3 weft-faced", (8, 8)),
    # coloured drafts: the weave's repeat, whatever the colour repeat
    "gingham.wif": ("plain", (2, 2)),
    "twill_stripe.wif": ("twill 2/2 Z", (4, 4)),
    "satin_colour.wif": ("satin 5/2 warp-faced", (5, 5)),
    # a sampler: two weaves in one repeat (weave.regions), simulated region by region
    "sampler_twill_plain.wif": ("other", (364, 171)),
}


def test_the_samples_are_there():
    assert sorted(p.name for p in SAMPLES.glob("*.wif")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_sample_parses_cleanly_and_is_named_right(name, recwarn):
    path = SAMPLES / name
    draft = read_wif(path)
    assert not recwarn.list, [str(w.message) for w in recwarn.list]  # no oddity in our own files
    doc = describe(draft)
    assert (doc["weave"], tuple(doc["repeat"])) == EXPECTED[name]
    text = path.read_text(encoding="ascii")
    for section in ("WARP", "WEFT"):
        body = re.search(rf"^\[{section}\][^\[]*", text, flags=re.M).group(0)
        for key in ("Units", "Spacing", "Thickness"):
            assert re.search(rf"^{key}=", body, flags=re.M), (name, section, key)
        for per_thread in ("SPACING", "THICKNESS"):
            assert f"[{section} {per_thread}]" in text
    assert "[PRIVATE WEAVE-SIM]" in text and "[COLOR TABLE]" in text
    assert 0.03 < doc["openness"] < 0.3  # curtain fabric: light shows through


def test_material_a_is_uniform_and_open_as_crossed_cylinders():
    draft = read_wif(SAMPLES / "plain.wif")
    for values in (draft.warp_thickness_mm, draft.weft_thickness_mm, draft.warp_spacing_mm, draft.weft_spacing_mm):
        assert np.ptp(values) == 0
    d, s = draft.warp_thickness_mm[0], draft.warp_spacing_mm[0]
    assert (d, s) == pytest.approx((0.28, 0.48))
    assert openness(draft) == pytest.approx(((s - d) / s) ** 2)  # the crossed-cylinder value (docs/validation.md), 17.4 %
    assert settings(draft).weft.thickness_cv == 0


def test_material_b_has_an_uneven_weft():
    draft = read_wif(SAMPLES / "plain_uneven.wif")
    weft = draft.weft_thickness_mm
    assert np.ptp(draft.warp_thickness_mm) == 0
    assert len(np.unique(weft[:8])) == 8 and np.array_equal(weft[:8], weft[8:])  # thread to thread
    assert weft.min() == pytest.approx(0.22) and weft.max() == pytest.approx(0.38)
    uneven = settings(draft)
    assert uneven.weft.thickness_cv > 0 and uneven.warp.thickness_cv == 0  # and along each yarn
    assert uneven.weft.correlation_length_mm == 1.5 and uneven.seed == 1


def test_sample_units_are_converted():
    assert read_wif(SAMPLES / "twill_3x1.wif").warp_spacing_mm[0] == pytest.approx(0.016 * 25.4)
    satin = read_wif(SAMPLES / "satin_8.wif")
    assert satin.warp_thickness_mm[0] == pytest.approx(8 * 25.4 / 720)  # decipoints
    assert satin.liftplan is not None and satin.treadles == 0
