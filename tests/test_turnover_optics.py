"""The turned-over draft (weave.turnover) traced: geometry (ballistic transmittance) and reciprocity.

In the turned-over frame, (x, y, z) -> (x, -y, -z) (docs/formats.md), the back of the cloth faces +z,
and a direction v of the sample frame is ``FLIP * v`` there.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings

import numpy as np
import pytest
from helpers import SAMPLES
from tracer_checks import z_scores

from sim.ballistic import ballistic_transmittance
from sim.pipeline import prepare_fabric
from weave.frame import direction  # (elevation above the cloth plane, azimuth), degrees
from weave.turnover import turned_over
from weave.wif import read_wif

#: Standard errors two estimates may differ by.
SIGMAS = 4.0
#: Lattice points per light and random lattice shifts per estimate (randomised QMC: the spread of
#: the shifted lattices' T_b is the standard error; :func:`sim.ballistic.ballistic_transmittance`).
RAYS, SHIFTS = 4096, 8
#: Oblique lights (elevation, azimuth; degrees) where the 3/1 twill's T_b and its mirror image's
#: differ by far more than SIGMAS standard errors, so that a wrong mirroring fails.
LIGHTS = np.array([direction(*a) for a in ((60.0, 60.0), (40.0, 20.0), (40.0, 110.0), (25.0, 60.0))])
#: The turn-over of a direction, (x, y, z) -> (x, -y, -z), and a wrong one, a mirror image.
FLIP, WRONG_FLIP = np.array([1.0, -1.0, -1.0]), np.array([1.0, 1.0, -1.0])


def _draft(name):
    """A sample without along-yarn unevenness (``Thickness CV``: drawn per thread index, so the turned
    cloth would be another realisation, weave.turnover); plain_uneven keeps its per-pick thicknesses."""
    draft = read_wif(SAMPLES / f"{name}.wif")
    return dataclasses.replace(draft, private={k: v for k, v in draft.private.items() if not k.endswith("cv")})


def _unreversed(draft):
    """A wrong turn-over: the interlacement complemented, the picks left in their order."""
    turned = turned_over(draft)
    return dataclasses.replace(turned, treadling=list(draft.treadling), weft_spacing_mm=draft.weft_spacing_mm,
                               weft_thickness_mm=draft.weft_thickness_mm)


def _ballistic(draft, lights):
    """T_b per light and its standard error over :data:`SHIFTS` random lattice shifts (seed fixed)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the samples' defaults are reported elsewhere
        scene = prepare_fabric(draft).scene
    shifts = np.random.default_rng(20261223).random((SHIFTS, 2))
    values = np.array([ballistic_transmittance(scene, lights, RAYS, shift=s) for s in shifts])
    return values.mean(axis=0), values.std(axis=0, ddof=1) / np.sqrt(SHIFTS)


def _z_scores(a, b):
    """|a - b| in combined standard errors, each of ``a`` and ``b`` an (estimate, standard error) pair."""
    return np.abs(z_scores(a[0], a[1], b[0], b[1]))


@pytest.mark.parametrize("name", ["twill_3x1", "plain_uneven"])
def test_turned_ballistic_is_the_mirror_images(name):
    """A straight line open one way is open the other: T_b of the turned tile at (lx, ly, lz) is the
    original's at (-lx, ly, lz) (the turned frame's line along l is the original's along -M l)."""
    draft = _draft(name)
    mirrored = LIGHTS * [-1.0, 1.0, 1.0]
    z = _z_scores(_ballistic(turned_over(draft), LIGHTS), _ballistic(draft, mirrored))
    assert np.all(z < SIGMAS), z


def test_a_wrong_mirroring_fails_on_the_twill():
    """The check above can fail: without the pick reversal, or with the light not mirrored, the twill's
    T_b is off by more than :data:`SIGMAS` standard errors."""
    draft = _draft("twill_3x1")
    original = _ballistic(draft, LIGHTS * [-1.0, 1.0, 1.0])
    assert np.any(_z_scores(_ballistic(_unreversed(draft), LIGHTS), original) > SIGMAS)
    assert np.any(_z_scores(_ballistic(turned_over(draft), LIGHTS), _ballistic(draft, LIGHTS)) > SIGMAS)


# ---- Reciprocity: the tracer and the turn-over together -------------------------------------------

#: (light, camera) pairs, (elevation, azimuth) in degrees, the camera on the back: oblique, off the
#: straight-through direction and off the axes, so that a frame mirrored in y shows.
PAIRS = (((50, 30), (40, 250)), ((35, 120), (55, 10)), ((60, 200), (30, 100)), ((45, 75), (45, 140)),
         ((30, 300), (50, 160)), ((55, 160), (35, 300)))
PAIR_LIGHTS = np.array([direction(*light) for light, _ in PAIRS])
PAIR_CAMERAS = np.array([direction(*camera, back=True) for _, camera in PAIRS])
#: Photons per light: about 1-2.5 % standard error on each f_T here.
PHOTONS = 16384


def _fibre_twill():
    """twill_3x1 with SGGX fibre yarns (r = 0.2) twisted by +30° (warp) and -20° (weft): a chiral cloth,
    so that a mirrored frame or an unturned twist is seen (Henyey-Greenstein yarns hardly show it)."""
    draft = _draft("twill_3x1")
    private = dict(draft.private)
    for system, twist in (("warp", "30"), ("weft", "-20")):
        private.update({f"{system} fibre model": ("sggx", 901), f"{system} fibre roughness": ("0.2", 902),
                        f"{system} twist": (twist, 903)})
    return dataclasses.replace(draft, private=private)


DRAFTS = {"fibre_twill": _fibre_twill, "plain_uneven": lambda: _draft("plain_uneven")}


def _f_pairs(draft, lights, cameras, seed):
    """Scattered f_T (NEE tallies, sr⁻¹) and its standard error for the pairs (lights[k], cameras[k])."""
    from sim.tracer import trace

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the samples' defaults are reported elsewhere
        scene = prepare_fabric(draft).scene
    tally = trace(scene, lights, cameras, PHOTONS, seed=seed)
    pair = np.arange(len(lights))
    return tally.f_scattered[pair, pair], tally.f_stderr[pair, pair]


@functools.lru_cache(maxsize=None)
def _front(name):
    """f_T(l -> c) of the original draft for every pair (traced once per module)."""
    return _f_pairs(DRAFTS[name](), PAIR_LIGHTS, PAIR_CAMERAS, seed=1)


@pytest.mark.validate
@pytest.mark.parametrize("name", list(DRAFTS))
def test_back_face_is_reciprocal(name):
    """Helmholtz reciprocity seen from the back: f_T(l -> c) of the cloth equals f_T of the turned draft
    for the light at FLIP c and the camera at FLIP l (fixed seeds, independent photons)."""
    back = _f_pairs(turned_over(DRAFTS[name]()), PAIR_CAMERAS * FLIP, PAIR_LIGHTS * FLIP, seed=2)
    z = _z_scores(_front(name), back)
    assert np.all(z < SIGMAS), z


@pytest.mark.validate
def test_a_wrong_flip_or_an_unturned_twist_fails():
    """The check above can fail: with the frame mirrored, (x, y, -z), or with the twists left as they
    were, the chiral twill's f_T is off by more than SIGMAS standard errors."""
    draft = _fibre_twill()
    wrong = _f_pairs(turned_over(draft), PAIR_CAMERAS * WRONG_FLIP, PAIR_LIGHTS * WRONG_FLIP, seed=3)
    assert np.any(_z_scores(_front("fibre_twill"), wrong) > SIGMAS)
    untwisted = dataclasses.replace(turned_over(draft), private=draft.private)
    unturned = _f_pairs(untwisted, PAIR_CAMERAS * FLIP, PAIR_LIGHTS * FLIP, seed=4)
    assert np.any(_z_scores(_front("fibre_twill"), unturned) > SIGMAS)
