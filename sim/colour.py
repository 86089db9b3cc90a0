"""Yarn colour as per-channel single-scattering albedo: the draft's RGB -> (r, g, b) albedos.

A dyed yarn is the undyed yarn plus dye that absorbs: the dye changes the albedo, not σ_t or
g. The colour a weaver gives a thread is what an optically thick layer of that yarn looks
like, so each channel's albedo is the one whose semi-infinite layer reflects that colour.

The reflectance used is the *spherical albedo* of a semi-infinite, index-matched medium
(diffuse incidence, total reflected flux) with Henyey–Greenstein scattering, in van de
Hulst's closed form (van de Hulst 1974; Kokhanovsky, *Light Scattering Media Optics*, 2004,
§2.5)::

    R∞(a, g) = (1 − s)(1 − 0.139 s) / (1 + 1.17 s),   s = √((1 − a) / (1 − a g)).

It is exact at a = 0 (R∞ = 0) and a = 1 (R∞ = 1) and monotone in between; against
adding–doubling (iadpython, a slab of optical depth 10⁴, diffuse incidence) it is within
0.0025 of the reflectance (at most 0.0021) for g in [0, 0.9] and a in [0.3, 0.99], and the
project's own Monte Carlo slab (:func:`sim.slab.run_slab`, optical depth 50, integrated over
incidence) traced at an inverted albedo reflects the colour it was made for within that
(tests/test_colour.py).
The analytic form inverts in closed form (:func:`albedo_for_reflectance`: a quadratic in s,
then a = (1 − s²) / (1 − g s²)), so no root finding and no Monte Carlo slab
(:mod:`sim.slab`) are needed per colour.

Which reflectance a colour means
---------------------------------
WIF colours are display (sRGB) values: they are linearised first (:func:`srgb_to_linear`).
White (1, 1, 1) is taken to be the *undyed* yarn, whose albedo the settings give
(``[PRIVATE WEAVE-SIM]`` or ``--albedo``, 0.9 by default): a colour c is the thick layer's
reflectance relative to it, R∞(a_c, g) = c_lin · R∞(a_white, g). So a white draft traces
exactly the albedo of a monochrome run (and no channel reaches albedo 1, where walks would
never end), a black thread absorbs everything it meets (a = 0), and the colours of one draft
keep their ratios as reflectances.
"""

from __future__ import annotations

import numpy as np

from weave.errors import InputError

#: The colour channels of an RGB trace, in order (sweep-file columns end in ``_r``, ``_g``, ``_b``).
CHANNELS = ("r", "g", "b")
#: How the albedos were derived, as the sweep sidecar's ``colour.method`` records it.
COLOUR_METHOD = ("sRGB colour linearised; per channel the albedo whose semi-infinite layer's spherical albedo "
                 "(van de Hulst's closed form) is colour x that of the undyed yarn (the settings' albedo)")
#: van de Hulst's coefficients of the spherical albedo (module docstring).
_C1, _C2 = 0.139, 1.17


def srgb_to_linear(c) -> np.ndarray:
    """sRGB display values in [0, 1] -> linear reflectance-like values (IEC 61966-2-1)."""
    c = np.clip(np.asarray(c, dtype=float), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


#: Linear sRGB (Rec. 709 primaries) -> CIE XYZ, and the D65 white point (Y = 1).
_SRGB_TO_XYZ = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
_D65 = np.array([0.95047, 1.0, 1.08883])


def linear_to_lab(linear) -> np.ndarray:
    """Linear sRGB values (..., 3) -> CIELAB (L*, a*, b*) under D65 (CIE 15: the cube root above
    (6/29)³, its linear continuation below)."""
    xyz = np.asarray(linear, dtype=float) @ _SRGB_TO_XYZ.T / _D65
    e = (6.0 / 29.0) ** 3
    f = np.where(xyz > e, np.cbrt(np.maximum(xyz, e)), xyz / (3.0 * (6.0 / 29.0) ** 2) + 4.0 / 29.0)
    return np.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]), 200.0 * (f[..., 1] - f[..., 2])],
                    axis=-1)


def srgb_to_lab(c) -> np.ndarray:
    """sRGB display values in [0, 1] (..., 3) -> CIELAB (:func:`linear_to_lab`)."""
    return linear_to_lab(srgb_to_linear(c))


def thick_layer_reflectance(albedo, g) -> np.ndarray:
    """Spherical albedo R∞ of a semi-infinite index-matched HG medium (module docstring).

    Parameters
    ----------
    albedo : float or array in [0, 1]
    g : float or array in (-1, 1)

    Returns
    -------
    ndarray : R∞ in [0, 1], the broadcast shape of the inputs.
    """
    a = np.asarray(albedo, dtype=float)
    g = np.asarray(g, dtype=float)
    s = np.sqrt(np.clip((1.0 - a) / (1.0 - a * g), 0.0, 1.0))
    return (1.0 - s) * (1.0 - _C1 * s) / (1.0 + _C2 * s)


def albedo_for_reflectance(reflectance, g) -> np.ndarray:
    """The albedo whose thick layer reflects ``reflectance``: the inverse of :func:`thick_layer_reflectance`.

    With R = R∞: _C1 s² − (1 + _C1 + _C2 R) s + (1 − R) = 0, whose root in [0, 1] is taken in
    the form that does not cancel (s = 2c / (b + √(b² − 4 _C1 c)), c = 1 − R); then
    a = (1 − s²) / (1 − g s²).

    Parameters
    ----------
    reflectance : float or array in [0, 1]
    g : float or array in (-1, 1)
    """
    r = np.asarray(reflectance, dtype=float)
    if np.any(~np.isfinite(r)) or np.any((r < 0.0) | (r > 1.0)):
        raise InputError("a thick layer's reflectance must lie in [0, 1]", section="colour")
    g = np.asarray(g, dtype=float)
    b = 1.0 + _C1 + _C2 * r
    c = 1.0 - r
    s = 2.0 * c / (b + np.sqrt(b * b - 4.0 * _C1 * c))
    s2 = s * s
    return np.clip((1.0 - s2) / (1.0 - g * s2), 0.0, 1.0)


def channel_albedos(colours, white_albedo, g, *, linear: bool = False) -> np.ndarray:
    """Per-channel albedos (n, 3) of threads of the given colours (module docstring).

    Parameters
    ----------
    colours : (n, 3) float in [0, 1]
        sRGB colours (a draft's ``warp_colors`` or ``weft_colors``), or linear ones with ``linear``.
    white_albedo : float in [0, 1]
        Albedo of the undyed yarn (what a white thread gets).
    g : float in (-1, 1)
        The yarn's HG asymmetry.
    linear : bool
        The colours are linear already (not sRGB display values).

    Examples
    --------
    >>> channel_albedos([[1.0, 1.0, 1.0]], 0.9, 0.7).round(6).tolist()
    [[0.9, 0.9, 0.9]]
    """
    colours = np.asarray(colours, dtype=float)
    if colours.ndim != 2 or colours.shape[1] != 3:
        raise InputError(f"colours must be an (n, 3) array, got shape {colours.shape}", section="colour")
    if not 0.0 <= float(white_albedo) <= 1.0:
        raise InputError(f"the undyed yarn's albedo must lie in [0, 1], got {white_albedo}", section="colour")
    lin = np.clip(colours, 0.0, 1.0) if linear else srgb_to_linear(colours)
    white = thick_layer_reflectance(white_albedo, g)
    albedo = albedo_for_reflectance(lin * white, g)
    # white maps back to its own albedo up to rounding: keep it exact (a white draft = a mono run)
    return np.where(np.isclose(lin, 1.0, rtol=0.0, atol=1e-12), float(white_albedo), albedo)


def tile_channel_albedos(draft, tile, optics) -> dict:
    """Per-channel albedos of every thread of a draft's tile: ``{(system, thread): (3,) albedos}``.

    The tile is the draft's minimal *weave* repeat (:func:`weave.geometry.draft_tile_inputs`),
    which may be shorter than its colour repeat: tile thread t stands for every thread
    t, t + n, t + 2n, ... of the draft (n the tile's threads of that system), so it gets the
    mean of their linear colours, and the sweep is the whole fabric's mean appearance (the
    render's drawdown texture, :mod:`weave_sim.render.texture`, puts the pattern back around that mean).

    Parameters
    ----------
    draft : weave.draft.Draft
    tile : weave.tile.Tile
    optics : dict ``{"warp": YarnOptics, "weft": YarnOptics}``
        The undyed yarns (their albedo is white's, their g the inversion's).
    """
    picks_rep, ends_rep = np.asarray(tile.interlacement).shape
    linear = {"warp": srgb_to_linear(draft.warp_colors), "weft": srgb_to_linear(draft.weft_colors)}
    period = {"warp": ends_rep, "weft": picks_rep}
    out = {}
    for yarn in tile.yarns:
        system, t = yarn.system, int(yarn.thread)
        mean = linear[system][t::period[system]].mean(axis=0)
        o = optics[system]
        out[(system, t)] = channel_albedos(mean[None, :], o.albedo, o.g, linear=True)[0]
    return out
