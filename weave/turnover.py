"""The cloth turned over: the same fabric seen from its back, as a draft.

The **turned-over frame** (docs/formats.md, "Frame and angles") is the sample frame after half a
turn about the weft (x) axis, (x, y, z) -> (x, -y, -z): the back now faces +z, where the tracer's
light is, and a Klems file's back blocks are read in it (:mod:`fit.klems`). In that frame the
cloth is again a draft:

* the ends (warp, along y, side by side along x) keep their order, spacing, thickness and colour;
* the picks (weft, stacked along y) come in reverse order, y -> -y: pick ``j`` of ``picks``
  becomes pick ``picks - 1 - j``, and every per-pick array (spacing, thickness, colour; the
  treadling or liftplan) is reversed with it; the tile [0, L_y) maps onto itself by y -> L_y - y,
  so no shift is needed;
* the interlacement is complemented at every crossing, z -> -z: where the warp was on the face the
  weft is. The loom's shed sense is inverted (a rising shed becomes a sinking one), which
  complements :meth:`weave.draft.Draft.interlacement` exactly, unthreaded ends included, and keeps
  threading and tie-up as they are;
* each system's fibre twist (``Warp Twist`` / ``Weft Twist``, counter-clockwise seen from the front)
  is negated: a fibre axis at angle t from its yarn is at -t once y is mirrored. Not where that
  system's fibres wind on helices (``Fibre Helix = on``): half a turn maps a helix onto one of the
  same hand, whose top (the old bottom, turned the other way) is again at +t.

Not turned, because both faces are alike: the yarns' optics (σ_t, albedo, g, fibre model and
roughness), the section, the fibre fuzz (a layer of the same height on both faces), the coating,
the yarns' dielectric surface, the seed. Lengths stay in millimetres. Two things a draft cannot say
are *not* mirrored: the along-yarn unevenness (``Thickness CV``) is drawn per thread index and along
+x / +y (:mod:`weave.section`), so with a CV above 0 the turned cloth is another realisation with the
same statistics, not the mirror image; the uncrimped limit (``crimp=False`` of
:class:`weave.geometry.TileOptions`) lays every end above every pick whatever the draft, so it does
not turn over; and sections the reader keeps verbatim (``extra_sections``) are copied as they are.
"""

from __future__ import annotations

from dataclasses import replace

from weave.draft import Draft
from weave.errors import InputError
from weave.wif_format import NUMBER
from weave.yarn_schema import quantity

#: The faces of the cloth a light may arrive at: ``"back"`` is traced as the draft :func:`turned_over`.
FACES = ("front", "back")


def check_face(face: str) -> str:
    """``face`` if it is one of :data:`FACES`; else an :class:`weave.errors.InputError` naming ``--face``."""
    if face not in FACES:
        raise InputError(f"face must be one of {', '.join(FACES)}, not {face!r}", section="--face")
    return face


#: The lower-cased ``[PRIVATE WEAVE-SIM]`` keys of the two systems' twist.
_TWIST_KEYS = tuple(quantity("yarn", "twist_deg").wif_key(system).lower() for system in ("warp", "weft"))
#: Their ``Fibre Helix`` keys, in the same order.
_HELIX_KEYS = tuple(quantity("yarn", "fibre_helix").wif_key(system).lower() for system in ("warp", "weft"))


def turned_over(draft: Draft) -> Draft:
    """The draft of ``draft``'s back face in the turned-over frame (module docstring).

    Parameters
    ----------
    draft : Draft
        Any valid draft; it is not changed.

    Returns
    -------
    Draft
        A new draft with ``interlacement() == ~draft.interlacement()[::-1]``, the per-pick arrays
        reversed, the twists negated (but on helices), everything else as in ``draft``. Turning it over again gives
        back ``draft``'s weave, threads and settings.
    """
    private = dict(draft.private)
    for key, helix in zip(_TWIST_KEYS, _HELIX_KEYS):
        if key in private and private.get(helix, ("off", None))[0].strip().lower() != "on":
            text, line = private[key]
            private[key] = (_negated(text), line)
    return replace(
        draft,
        rising_shed=not draft.rising_shed,
        treadling=_reversed(draft.treadling, draft.picks),
        liftplan=_reversed(draft.liftplan, draft.picks),
        weft_colors=draft.weft_colors[::-1].copy(),
        weft_spacing_mm=draft.weft_spacing_mm[::-1].copy(),
        weft_thickness_mm=draft.weft_thickness_mm[::-1].copy(),
        threading=list(draft.threading),
        tieup=None if draft.tieup is None else list(draft.tieup),
        meta=dict(draft.meta),
        extra_sections=dict(draft.extra_sections),
        private=private,
    )


def _reversed(lists, picks: int):
    """A per-pick list (treadling or liftplan) in reverse pick order; a short one is first padded
    with "nothing" so that each entry stays with its pick."""
    if lists is None:
        return None
    padded = list(lists) + [None] * (picks - len(lists))
    return padded[::-1]


def _negated(text: str) -> str:
    """A number's text with its sign changed, digits untouched (turning twice gives the value back);
    zero and text that is not a number are kept (the settings reader reports a bad value)."""
    value = text.strip()
    if not NUMBER.fullmatch(value) or float(value) == 0.0:
        return text
    if value[0] == "-":
        return value[1:]
    return "-" + value.lstrip("+")
