"""Klems data on the OGM-3 layout: the patch lookup against Radiance's own evaluation at the same directions."""

from __future__ import annotations

import numpy as np
import pytest

from fit.resample import resample_klems

from helpers import MECHO
from klems_radiance import radiance, to_radiance_angles


def test_layout_and_row_order(mecho):
    sweep = resample_klems(mecho)
    assert len(sweep) == 1920
    assert sweep.light_elevation_deg[:40].tolist() == [40.0] * 40
    assert sweep.camera_elevation_deg[:3].tolist() == [10.0, 12.0, 14.0]
    assert np.all(sweep.incident[:, 2] > 0) and np.all(sweep.outgoing[:, 2] < 0)


@pytest.mark.parametrize("side", ["T", "R"])
def test_values_match_radiance_at_the_same_directions(mecho, shared_data, side):
    sweep = resample_klems(mecho, side=side)
    pick = np.random.default_rng(5).choice(len(sweep), 200, replace=False)
    (ti, pi), (to, po) = to_radiance_angles(sweep.incident[pick]), to_radiance_angles(sweep.outgoing[pick])
    values = radiance(shared_data / MECHO, query=np.stack([ti, pi, to, po], axis=1))["query"]
    assert np.allclose(values, sweep.value[pick], rtol=1e-3)


def test_straight_through_camera_sees_the_diagonal(mecho):
    """Light azimuth 180° puts the straight-through direction on the camera arc (azimuth 0°)."""
    sweep = resample_klems(mecho)
    ahead = (sweep.light_azimuth_deg == 180.0) & (sweep.camera_elevation_deg == sweep.light_elevation_deg)
    assert ahead.sum() == 4
    assert (sweep.meta["incident_patch"][ahead] == sweep.meta["outgoing_patch"][ahead]).all()
    diag = np.diag(mecho.block("T", "front"))
    assert np.allclose(sweep.value[ahead], diag[sweep.meta["incident_patch"][ahead]])
