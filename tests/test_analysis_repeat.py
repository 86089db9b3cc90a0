"""The minimal repeat: against brute force, and the tile property on every real file."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import SAMPLES
from weave.analysis import minimal_repeat, string_period
from weave.wif import read_wif

pytestmark = pytest.mark.filterwarnings("ignore::weave.wif_lexer.WIFWarning")


def brute_period(seq):
    n = len(seq)
    for p in range(1, n + 1):
        if all(seq[i] == seq[i + p] for i in range(n - p)) and (n % p == 0 or n >= 2 * p):
            return p
    return n


def test_string_period_matches_brute_force():
    rng = np.random.default_rng(3)
    for _ in range(300):
        unit = rng.integers(0, int(rng.integers(1, 4)), size=int(rng.integers(1, 7))).tolist()
        seq = (unit * 5)[: int(rng.integers(1, 5 * len(unit) + 1))]
        assert string_period(seq) == brute_period(seq), seq


def tile_reproduces(draft, ends, picks) -> bool:
    """The ``picks × ends`` corner, repeated, gives the whole draft back (weave, thickness, spacing)."""
    weave = draft.interlacement()
    reps = (-(-draft.picks // picks), -(-draft.ends // ends))
    tiled = np.tile(weave[:picks, :ends], reps)[:draft.picks, :draft.ends]
    ok = np.array_equal(tiled, weave)
    for name, n, p in (("warp", draft.ends, ends), ("weft", draft.picks, picks)):
        for what in ("thickness", "spacing"):
            values = getattr(draft, f"{name}_{what}_mm")
            ok &= np.array_equal(np.resize(values[:p], n), values)
    return bool(ok)


def test_every_real_file_and_sample_is_tiled_by_its_repeat(shared_data):
    files = [f for f in sorted((shared_data / "wif").glob("*.wif")) if "missing_treadling" not in f.name
             and "too_small" not in f.name] + sorted(SAMPLES.glob("*.wif"))
    for path in files:
        draft = read_wif(path)
        ends, picks = minimal_repeat(draft)
        assert tile_reproduces(draft, ends, picks), path.name
        # and it is the smallest: no smaller divisor-or-twice period reproduces the draft
        for e in range(1, ends):
            if draft.ends % e == 0 or draft.ends >= 2 * e:
                assert not tile_reproduces(draft, e, picks), (path.name, e)


def test_the_641_end_draft_has_a_32_by_32_repeat(shared_data):
    draft = read_wif(shared_data / "wif" / "weaveit_multibyte_multitreadled_crlf.wif")
    assert (draft.ends, draft.picks) == (641, 641)
    assert minimal_repeat(draft) == (32, 32)  # 20 repeats and one closing thread each way


def test_thickness_and_spacing_are_part_of_the_repeat():
    draft = read_wif(SAMPLES / "plain_uneven.wif")
    assert minimal_repeat(draft) == (2, 8)  # weave repeats in 2 × 2, the weft thickness in 8 picks
    draft.warp_spacing_mm = draft.warp_spacing_mm.copy()
    draft.warp_spacing_mm[2] *= 1.1
    assert minimal_repeat(draft) == (8, 8)
    plain = read_wif(SAMPLES / "plain.wif")
    plain.warp_thickness_mm = plain.warp_thickness_mm + 1e-12  # below LENGTH_QUANTUM_MM: same length
    plain.warp_thickness_mm[0] += 1e-13
    assert minimal_repeat(plain) == (2, 2)
