"""The turned-over draft (weave.turnover) traced: geometry (ballistic transmittance) and reciprocity.

In the turned-over frame, (x, y, z) -> (x, -y, -z) (docs/formats.md), the back of the cloth faces +z.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from helpers import SAMPLES

from sim.ballistic import ballistic_transmittance
from sim.pipeline import prepare_fabric
from weave.turnover import turned_over
from weave.wif import read_wif

#: Standard errors two estimates may differ by.
SIGMAS = 4.0
#: Lattice points per light and random lattice shifts per estimate (randomised QMC: the spread of
#: the shifted lattices' T_b is the standard error; :func:`sim.ballistic.ballistic_transmittance`).
RAYS, SHIFTS = 4096, 8
#: Oblique lights (polar angle, azimuth; degrees) where the 3/1 twill's T_b and its mirror image's
#: differ by far more than SIGMAS standard errors, so that a wrong mirroring fails.
LIGHTS_DEG = ((30.0, 60.0), (50.0, 20.0), (50.0, 110.0), (65.0, 60.0))


def _unit(polar_deg, azimuth_deg):
    t, p = np.radians(polar_deg), np.radians(azimuth_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


LIGHTS = np.array([_unit(*a) for a in LIGHTS_DEG])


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
    (ma, sa), (mb, sb) = a, b
    return np.abs(ma - mb) / np.hypot(sa, sb)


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
