"""Weave class, floats, cover and openness against independent constructions and formulas."""

from __future__ import annotations

import numpy as np
import pytest

from weave.analysis import cover_factor, float_lengths, interlacement_repeat, openness, weave_class
from weave.wif import parse_wif


def shifted(first_row, step, picks=None):
    """Each pick = the previous one moved ``step`` ends to +x (``out[j + 1, i + step] = out[j, i]``)."""
    row = np.asarray(first_row, dtype=bool)
    return np.array([np.roll(row, step * j) for j in range(picks or row.size)])


def satin(n, move, warp_faced):
    tile = np.zeros((n, n), dtype=bool)
    tile[np.arange(n), (move * np.arange(n)) % n] = True  # one warp over per pick
    return ~tile if warp_faced else tile


PLAIN = np.array([[1, 0], [0, 1]], dtype=bool)


@pytest.mark.parametrize("tile,name", [
    (PLAIN, "plain"),
    (~PLAIN, "plain"),
    (np.kron(PLAIN, np.ones((2, 2), bool)), "basket 2x2"),
    (np.roll(np.kron(PLAIN, np.ones((3, 3), bool)), (1, 2), axis=(0, 1)), "basket 3x3"),
    (shifted([1, 1, 0, 0], 1), "twill 2/2 Z"),
    (shifted([1, 1, 0, 0], -1), "twill 2/2 S"),
    (shifted([1, 1, 1, 0], 1), "twill 3/1 Z"),
    (shifted([0, 1, 0, 0], -1), "twill 1/3 S"),
    (shifted([1, 0, 0], 1), "twill 1/2 Z"),
    (shifted([0, 1, 1, 0, 1, 0], 1), "twill 2/1/1/2 Z"),
    (satin(5, 2, True), "satin 5/2 warp-faced"),
    (satin(5, 3, False), "satin 5/3 weft-faced"),
    (satin(8, 3, False), "satin 8/3 weft-faced"),
    (satin(8, 5, True), "satin 8/5 warp-faced"),
    (np.array([[1, 1, 0, 0], [0, 0, 1, 1]], bool), "other"),           # a 2/2 weft rib
    (np.array([[1, 0], [1, 0]], bool), "other"),                       # warp rib: ends never interlace
    (shifted([1, 1, 0, 0], 2), "other"),                               # step 2 on 4: that is a basket-like rib
    (np.array([[1, 1, 0, 0], [0, 1, 1, 0], [1, 0, 0, 1], [0, 0, 1, 1]], bool), "other"),  # broken twill
    (satin(6, 1, False) | satin(6, 3, False), "other"),
])
def test_weave_class(tile, name):
    assert weave_class(tile) == name
    big = np.tile(tile, (3, 2))[:-1, :]  # a window of the periodic cloth that ends mid-repeat
    assert weave_class(big) == name


def test_z_twill_rises_to_the_right_in_the_spec_frame():
    """Z: where pick j has end i on the face, pick j + 1 has end i + 1 (x and y grow together: '/')."""
    tile = shifted([1, 1, 0, 0], 1)
    ends_on_face = [set(np.flatnonzero(row)) for row in tile]
    assert ends_on_face[1] == {(i + 1) % 4 for i in ends_on_face[0]}


def brute_floats(tile, warp):
    """Walk each float from where it starts, around the repeat (an independent count)."""
    lines = tile.T if warp else ~tile
    lengths = []
    for line in lines:
        n = line.size
        if line.all():
            lengths.append(n)
            continue
        for start in range(n):
            if line[start] and not line[start - 1]:
                k = 0
                while line[(start + k) % n]:
                    k += 1
                lengths.append(k)
    return max(lengths), float(np.mean(lengths))


@pytest.mark.parametrize("seed", range(6))
def test_float_lengths_match_a_walk(seed):
    rng = np.random.default_rng(seed)
    tile = rng.random((int(rng.integers(2, 9)), int(rng.integers(2, 9)))) < rng.uniform(0.2, 0.8)
    tile[0, 0], tile[0, 1] = True, False  # interlaced somewhere
    got = float_lengths(np.tile(tile, (2, 2)))
    rep = interlacement_repeat(tile)
    for system, warp in (("warp", True), ("weft", False)):
        assert (got[system]["max"], got[system]["mean"]) == pytest.approx(brute_floats(rep, warp))


def test_satin_floats_and_unbound_threads():
    floats = float_lengths(satin(8, 3, True))
    assert floats["warp"] == {"max": 7, "mean": 7.0, "unbound": 0}  # across the repeat edge: one float
    assert floats["weft"] == {"max": 1, "mean": 1.0, "unbound": 0}
    rib = float_lengths(np.array([[1, 0], [1, 0]], bool))
    assert rib["warp"]["unbound"] == 1 and rib["weft"]["unbound"] == 0


def plain_draft(warp_mm, weft_mm, spacing=(0.5, 0.5)):
    """A plain weave written as WIF with per-thread thickness (cm), for cover/openness."""
    lines = ["[WEAVING]", "Shafts=2", "Treadles=2", "[WARP]", f"Threads={len(warp_mm)}", f"Spacing={spacing[0] / 10}",
             "[WEFT]", f"Threads={len(weft_mm)}", f"Spacing={spacing[1] / 10}", "[THREADING]"]
    lines += [f"{i + 1}={i % 2 + 1}" for i in range(len(warp_mm))] + ["[TIEUP]", "1=1", "2=2", "[TREADLING]"]
    lines += [f"{j + 1}={j % 2 + 1}" for j in range(len(weft_mm))] + ["[WARP THICKNESS]"]
    lines += [f"{i + 1}={d / 10}" for i, d in enumerate(warp_mm)] + ["[WEFT THICKNESS]"]
    lines += [f"{j + 1}={d / 10}" for j, d in enumerate(weft_mm)]
    return parse_wif("\n".join(lines))


@pytest.mark.parametrize("d", [0.1, 0.25, 0.4, 0.5, 0.7])
def test_openness_is_the_crossed_cylinder_value(d):
    s = 0.5
    draft = plain_draft([d] * 4, [d] * 4)
    expected = max(s - d, 0) ** 2 / s ** 2  # crossed cylinders: ((s - d) / s)^2, zero once the yarns touch
    assert openness(draft) == pytest.approx(expected)
    cover = cover_factor(draft)
    assert cover["warp"] == pytest.approx(min(d / s, 1.0))
    assert cover["total"] == pytest.approx(1 - expected)


def test_openness_counts_each_gap():
    warp, weft = [0.2, 0.4], [0.3, 0.1, 0.3, 0.45]
    draft = plain_draft(warp, weft)
    gaps_x = sum(0.5 - d for d in warp) / 1.0
    gaps_y = sum(0.5 - d for d in weft) / 2.0
    assert openness(draft) == pytest.approx(gaps_x * gaps_y)
