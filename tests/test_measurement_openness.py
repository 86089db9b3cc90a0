"""The measured straight-through T_b (:meth:`weave_sim.twin.measurement.Measurement.straight_through`): what
``bench/bench_openness.py`` sets the twins' gaps against."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from helpers import MECHO, SHARED_DATA


def test_a_known_openness_over_a_scattered_floor_is_read_back():
    """A Klems layout filled with a floor of 0.01 sr⁻¹ plus T_b / Λ on each light's straight-through
    patch, T_b falling with incidence and varying with azimuth: read back exactly; the Mecho file's
    own estimate lies between 0 and its hemispherical T."""
    from weave_sim.twin.measurement import load_measurement

    m = load_measurement(SHARED_DATA / MECHO, incidence_max_deg=50.0)
    side = m.transmission
    azimuth = np.arctan2(m.lights[:, 1], m.lights[:, 0])
    truth = 0.05 * np.cos(np.radians(m.incidence_deg)) ** 2 * (1.0 + 0.2 * np.cos(4 * azimuth))
    value = 0.01 + side.ballistic_weight * truth[side.light_index]
    synthetic = dataclasses.replace(m, transmission=dataclasses.replace(
        side, data=dataclasses.replace(side.data, value=value)))
    np.testing.assert_allclose(synthetic.straight_through(), truth, rtol=1e-12)

    measured = m.straight_through()
    hemispherical = m.hemispherical(side.data.value)
    assert np.all(measured > 0) and np.all(measured < hemispherical)
    assert measured[m.incidence_deg < 1e-6][0] == pytest.approx(0.0127, abs=5e-4)  # the normal's peak
