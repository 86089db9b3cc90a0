"""The draft's colour pattern on the rendered cloth: the drawdown as a texture at the fabric's real scale.

The fitted BSSTDF of a colour sweep is the fabric's *mean* appearance per channel (:mod:`fit.channels`);
the drawdown says where each colour shows. :func:`drawdown_textures` turns the drawdown
(:meth:`weave.draft.Draft.face_colors`: the colour of the thread on top at each crossing, one
cell per crossing) into two Mitsuba ``bitmap`` textures, the face and the back, in linear
light and divided by their per-channel mean, so that each averages to 1 per channel and the
textured cloth carries, on average, exactly the fitted energy per channel.

Scale: one cell is one thread spacing (the draft's mean warp spacing across u, mean weft
spacing along v), so the whole drawdown spans ``ends × spacing`` by ``picks × spacing`` mm
and repeats ``extent / that`` times over a mesh's u, v in [0, 1] (``to_uv``; the curtain's
extent from :func:`weave_sim.render.scenes.curtain_extent_mm`). Cells are looked up without filtering
(``nearest``; pick 1 at v = 0, end 1 at u = 0); the renderer's pixel samples average cells
finer than a pixel.
"""

from __future__ import annotations

import numpy as np

from sim.colour import srgb_to_linear

#: Channel means below this (a black channel) leave that channel untextured (no division by ~0).
MIN_MEAN = 1e-6


def normalised_pattern(colours, within=None) -> np.ndarray:
    """(rows, cols, 3) sRGB colours -> linear values divided by their per-channel mean (mean 1 each), or by
    their mean over the cells where the (rows, cols) bool mask ``within`` holds (a weave region's).

    A channel that is black everywhere stays 1 (its fitted scale already makes it dark).
    """
    linear = srgb_to_linear(colours)
    mean = (linear if within is None else linear[np.asarray(within, dtype=bool)]).reshape(-1, 3).mean(axis=0)
    return np.where(mean > MIN_MEAN, linear / np.maximum(mean, MIN_MEAN), 1.0)


def drawdown_textures(draft, extent_mm, within=None) -> dict | None:
    """``{"texture": spec, "texture_back": spec}`` (``mi.load_dict`` dictionaries) of the draft's
    face and back at the real scale over a mesh of ``extent_mm`` (u, v); None for a draft of one
    colour (nothing to show).

    Parameters
    ----------
    draft : weave.draft.Draft
    extent_mm : (2,) float
        The cloth's size along the mesh's u (the weft, x) and v (the warp, y), mm.
    within : (picks, ends) bool array, optional
        Normalise over these crossings only (:func:`normalised_pattern`; a weave region's,
        :func:`weave_sim.render.regions.region_textures`).
    """
    import mitsuba as mi

    face, back = draft.face_colors(), draft.face_colors(back=True)
    if np.ptp(face.reshape(-1, 3), axis=0).max() == 0 and np.ptp(back.reshape(-1, 3), axis=0).max() == 0:
        return None
    # ends run across u (warp yarns lie along y = v and sit side by side along x = u), picks down v
    period_mm = (draft.ends * float(np.mean(draft.warp_spacing_mm)),
                 draft.picks * float(np.mean(draft.weft_spacing_mm)))
    repeats = [float(e) / p for e, p in zip(extent_mm, period_mm)]
    to_uv = mi.ScalarTransform4f().scale([repeats[0], repeats[1], 1.0])

    def spec(colours):
        cells = np.ascontiguousarray(normalised_pattern(colours, within), dtype=np.float32)
        return {"type": "bitmap", "data": mi.TensorXf(cells),
                "raw": True, "filter_type": "nearest", "wrap_mode": "repeat", "to_uv": to_uv}

    return {"texture": spec(face), "texture_back": spec(back)}
