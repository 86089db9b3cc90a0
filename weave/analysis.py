"""What a draft is: its minimal repeat, weave class, floats, cover and openness.

Frame (docs/formats.md): end ``i`` lies at x index ``i`` (+x), pick ``j`` at y index ``j`` (+y),
the face towards +z; ``interlacement[j, i]`` is True where end ``i`` lies over pick
``j`` on the face.

Periodicity
    A draft is read as a window onto a periodic cloth. The repeat along the ends is
    the smallest ``p`` with column ``i`` equal to column ``i + p`` for every ``i`` the
    draft has, provided the draft shows that repeat at least twice or a whole number
    of times (so a 641-end draft of 32-end repeats plus a closing end has repeat 32,
    while ``AABBBA`` is a 6-end repeat, not ``AABBB`` seen once and a bit). The same
    holds along the picks; both hold together, so the ``p_picks × p_ends`` corner
    tiles the draft.
"""

from __future__ import annotations

import math

import numpy as np

from weave.draft import Draft

#: Lengths closer than this (mm) are the same length when looking for a repeat.
LENGTH_QUANTUM_MM = 1e-9


def string_period(keys) -> int:
    """The repeat of a sequence, by the rule of the module docstring.

    The smallest ``p`` with ``keys[i] == keys[i + p]`` for all valid ``i`` that also
    divides the length or fits into it at least twice; the length itself otherwise.
    The periods of a sequence are its length minus the lengths of its borders (prefixes
    that are also suffixes), found with the Knuth–Morris–Pratt failure function.

    >>> string_period([1, 2, 1, 2, 1])
    2
    >>> string_period([1, 1, 2, 2, 2, 1])  # 5 fits once only: the sequence is its own repeat
    6
    """
    keys = list(keys)
    n = len(keys)
    failure = [0] * n
    k = 0
    for i in range(1, n):
        while k and keys[i] != keys[k]:
            k = failure[k - 1]
        if keys[i] == keys[k]:
            k += 1
        failure[i] = k
    border = failure[-1] if n else 0
    while border:  # longest border first = smallest period first
        period = n - border
        if n % period == 0 or n >= 2 * period:
            return period
        border = failure[border - 1]
    return n


def _row_ids(matrix: np.ndarray) -> list:
    """An integer id per row of ``matrix``: equal rows, equal ids (rows hashed as bytes)."""
    ids: dict = {}
    return [ids.setdefault(row.tobytes(), len(ids)) for row in np.ascontiguousarray(matrix)]


def _quantised(mm) -> np.ndarray:
    return np.round(np.asarray(mm, dtype=float) / LENGTH_QUANTUM_MM).astype(np.int64)


def minimal_repeat(draft: Draft, interlacement: np.ndarray | None = None) -> tuple[int, int]:
    """(ends, picks) of the smallest tile periodic in interlacement, thickness and spacing together.

    ``draft.interlacement()[:picks, :ends]`` and the first ``ends``/``picks`` entries of the
    per-thread arrays describe the tile. Colours are not part of it (they do not shape the cloth).
    ``interlacement`` is ``draft.interlacement()`` when the caller already has it.
    """
    weave = (draft.interlacement() if interlacement is None else interlacement).astype(np.int64)
    columns = np.column_stack([weave.T, _quantised(draft.warp_thickness_mm), _quantised(draft.warp_spacing_mm)])
    rows = np.column_stack([weave, _quantised(draft.weft_thickness_mm), _quantised(draft.weft_spacing_mm)])
    return string_period(_row_ids(columns)), string_period(_row_ids(rows))


def interlacement_repeat(interlacement: np.ndarray) -> np.ndarray:
    """The smallest tile (picks, ends) that the interlacement repeats, by the rule of the module docstring."""
    weave = np.asarray(interlacement, dtype=bool)
    ends = string_period(_row_ids(weave.T))
    picks = string_period(_row_ids(weave))
    return weave[:picks, :ends]


# ---- weave class ------------------------------------------------------------------------------

def weave_class(interlacement: np.ndarray) -> str:
    """Name the weave of an interlacement: class word first.

    Returns one of

    * ``"plain"``;
    * ``"basket NxN"`` (blocks of N ends × N picks, N ≥ 2, e.g. ``"basket 2x2"``);
    * ``"twill A/B… D"``: an n × n repeat (n ≥ 3) whose every pick is the previous
      one moved by one end; ``A/B…`` are the warp-over / warp-under run lengths along
      a pick (``"2/2"``, ``"3/1"``, ``"2/1/1/2"``), starting with the longest warp float
      sequence. ``D`` is ``Z`` when the warp floats step to +x (higher ends) as the
      picks go to +y — the diagonal runs like the middle stroke of a Z ("/") seen on
      the face in the sample frame (x right, y up), which is also how it looks in the
      weavers' drawdown with end 1 at the right and pick 1 at the top — and ``S`` when
      they step to −x;
    * ``"satin N/M warp-faced"`` or ``"satin N/M weft-faced"``: an N × N repeat (N ≥ 5)
      with one interlacing per end and per pick, each pick's interlacing M ends (in +x,
      modulo N) on from the previous pick's, 1 < M < N − 1, gcd(M, N) = 1; warp-faced
      when the warp covers all but one crossing of each pick;
    * ``"other"`` for everything else (ribs, broken twills, fancy weaves).
    """
    tile = interlacement_repeat(interlacement)
    picks, ends = tile.shape
    if ends == picks == 2 and tile[0, 0] == tile[1, 1] != tile[0, 1] == tile[1, 0]:
        return "plain"
    if ends == picks and ends % 2 == 0 and ends >= 4 and _is_basket(tile):
        return f"basket {ends // 2}x{ends // 2}"
    if ends != picks or ends < 3:
        return "other"
    step = _step(tile)
    if step is None:
        return "other"
    if step in (1, ends - 1):
        return f"twill {_ratio(tile[0])} {'Z' if step == 1 else 'S'}"
    over = tile.sum(axis=1)
    if ends >= 5 and math.gcd(step, ends) == 1 and (np.all(over == 1) or np.all(over == ends - 1)):
        return f"satin {ends}/{step} {'weft' if over[0] == 1 else 'warp'}-faced"
    return "other"


#: Largest basket block looked for (hopsacks of 2x2 to 4x4 are the ones woven; 8 is generous).
_MAX_BASKET = 8


def _is_basket(tile: np.ndarray) -> bool:
    n = tile.shape[0] // 2
    if n > _MAX_BASKET:
        return False
    i = np.arange(2 * n)
    blocks = ((i[None, :] // n + i[:, None] // n) % 2).astype(bool)
    return any(np.array_equal(np.roll(tile, (dj, di), axis=(0, 1)), blocks ^ flip)
               for dj in range(n) for di in range(n) for flip in (False, True))


def _step(tile: np.ndarray) -> int | None:
    """``s`` in [0, n) with every pick equal to the previous one moved ``s`` ends to +x, else None."""
    n = tile.shape[1]
    shifts = np.arange(n)
    # rolled[s] = pick 0 moved s ends to +x; candidates are the s that give pick 1
    rolled = tile[0][(np.arange(n)[None, :] - shifts[:, None]) % n]
    previous = np.roll(tile, 1, axis=0)
    for s in np.flatnonzero((rolled == tile[1 % tile.shape[0]]).all(axis=1)).tolist():
        if np.array_equal(tile, np.roll(previous, s, axis=1)):
            return s
    return None


def _ratio(row: np.ndarray) -> str:
    """Warp-over/warp-under run lengths of a cyclic pick, e.g. ``"2/2"``, largest rotation first."""
    runs = _cyclic_runs(row)
    candidates = [tuple(runs[k:] + runs[:k]) for k in range(0, len(runs), 2)]
    return "/".join(map(str, max(candidates)))


def _cyclic_runs(seq: np.ndarray) -> list:
    """Alternating run lengths of a cyclic bool sequence, starting with a True run (needs both values)."""
    seq = np.asarray(seq, dtype=bool)
    start = int(np.flatnonzero(seq & ~np.roll(seq, 1))[0])  # a True preceded by a False
    seq = np.roll(seq, -start)
    edges = np.flatnonzero(np.diff(seq.astype(np.int8))) + 1
    return np.diff(np.concatenate([[0], edges, [seq.size]])).tolist()


# ---- floats, cover, openness ------------------------------------------------------------------

def float_lengths(interlacement: np.ndarray) -> dict:
    """Float lengths of the periodic cloth, in threads crossed.

    A warp float is a run of picks an end lies over on the face; a weft float a run of
    ends a pick lies over on the face. Runs are counted on the minimal repeat, cyclically,
    so a float that crosses the repeat's edge is one float. A thread that never
    interlaces is *unbound*: its float is endless; it is counted in ``unbound`` and
    enters ``max``/``mean`` with the repeat's length.

    Returns
    -------
    dict
        ``{"warp": {"max", "mean", "unbound"}, "weft": {...}}``.
    """
    tile = interlacement_repeat(interlacement)
    out = {}
    for system, lines in (("warp", tile.T), ("weft", ~tile)):
        floats, unbound = [], 0
        for line in lines:  # one end (warp) or one pick (weft), True = on the face
            if line.all():
                unbound += 1
                floats.append(line.size)
            elif line.any():
                floats.extend(_cyclic_runs(line)[0::2])
        out[system] = {"max": int(max(floats, default=0)), "mean": float(np.mean(floats)) if floats else 0.0,
                       "unbound": unbound}
    return out


def cover_factor(draft: Draft, repeat: tuple[int, int] | None = None) -> dict:
    """Fractional cover of the periodic cloth seen along the normal, in [0, 1].

    Each thread occupies a band as wide as its spacing and hides ``min(thickness, spacing)``
    of it: ``warp = Σ min(d_i, s_i) / Σ s_i`` over the ends of the minimal repeat, ``weft``
    likewise over its picks, and ``total = warp + weft − warp · weft`` (the two systems
    cross, so the area both hide is counted once). ``repeat`` is ``minimal_repeat(draft)``
    when the caller has it already.
    """
    ends, picks = (slice(0, n) for n in (repeat or minimal_repeat(draft)))
    warp = _system_cover(draft.warp_thickness_mm[ends], draft.warp_spacing_mm[ends])
    weft = _system_cover(draft.weft_thickness_mm[picks], draft.weft_spacing_mm[picks])
    return {"warp": warp, "weft": weft, "total": warp + weft - warp * weft}


def _system_cover(thickness_mm, spacing_mm) -> float:
    thickness_mm, spacing_mm = np.asarray(thickness_mm, float), np.asarray(spacing_mm, float)
    return float(np.minimum(thickness_mm, spacing_mm).sum() / spacing_mm.sum())


def openness(draft: Draft, repeat: tuple[int, int] | None = None) -> float:
    """Projected open fraction at normal incidence, ``(1 − warp cover)(1 − weft cover)``.

    The open area is the sum over gaps between neighbouring ends times gaps between
    neighbouring picks; for uniform round yarns of diameter d at spacing s it is the
    crossed-cylinder value ((s − d)/s)² of docs/formats.md. ``repeat`` as in :func:`cover_factor`.
    """
    return _open_fraction(cover_factor(draft, repeat))


def _open_fraction(cover: dict) -> float:
    """``(1 − warp cover)(1 − weft cover)`` from a :func:`cover_factor` result."""
    return (1.0 - cover["warp"]) * (1.0 - cover["weft"])


# ---- the info document ------------------------------------------------------------------------

def _stats(values) -> dict:
    values = np.asarray(values, dtype=float)
    return {"mean": float(values.mean()), "min": float(values.min()), "max": float(values.max())}


def _hex(rgb) -> str:
    return "#" + "".join(f"{round(float(c) * 255):02x}" for c in rgb)


def _palette(colors: np.ndarray) -> list:
    """Distinct colours in order of first use: ``[{"rgb": "#rrggbb", "threads": n}, ...]``."""
    names = [_hex(c) for c in colors]
    counts: dict = {}
    for name in names:
        counts[name] = counts.get(name, 0) + 1
    return [{"rgb": name, "threads": n} for name, n in counts.items()]


def describe(draft: Draft) -> dict:
    """The ``weave-sim info --json`` document of a draft (lengths in mm, colours as ``#rrggbb``).

    Keys: ``title``, ``source``, ``ends``, ``picks``, ``shafts``, ``treadles``,
    ``rising_shed``, ``lifts`` (``"liftplan"`` or ``"tie-up + treadling"``), ``repeat``
    ([ends, picks]), ``weave``, ``drawdown`` (one string per pick from the first, one
    character per end from the first, ``1`` where the warp is on the face), ``thickness_mm``
    and ``spacing_mm`` (``{"warp"|"weft": {"mean", "min", "max"}}``), ``threads_per_cm``,
    ``colors``, ``floats``, ``cover``, ``openness``.
    """
    weave = draft.interlacement()
    ends, picks = minimal_repeat(draft, weave)
    tile = weave[:picks, :ends]
    cover = cover_factor(draft, (ends, picks))
    digits = (weave.astype(np.uint8) + ord("0")).tobytes()
    return {
        "title": draft.title,
        "source": draft.source,
        "ends": draft.ends,
        "picks": draft.picks,
        "shafts": draft.shafts,
        "treadles": draft.treadles,
        "rising_shed": draft.rising_shed,
        "lifts": "liftplan" if draft.liftplan is not None else "tie-up + treadling",
        "repeat": [ends, picks],
        "weave": weave_class(tile),
        "drawdown": [digits[j * draft.ends:(j + 1) * draft.ends].decode("ascii") for j in range(draft.picks)],
        "thickness_mm": {"warp": _stats(draft.warp_thickness_mm), "weft": _stats(draft.weft_thickness_mm)},
        "spacing_mm": {"warp": _stats(draft.warp_spacing_mm), "weft": _stats(draft.weft_spacing_mm)},
        "threads_per_cm": {"warp": float(10.0 / np.mean(draft.warp_spacing_mm[:ends])),
                           "weft": float(10.0 / np.mean(draft.weft_spacing_mm[:picks]))},
        "colors": {"warp": _palette(draft.warp_colors), "weft": _palette(draft.weft_colors)},
        "floats": float_lengths(tile),
        "cover": cover,
        "openness": _open_fraction(cover),
    }
