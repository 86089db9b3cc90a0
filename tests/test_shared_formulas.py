"""Formulas with one home each, pinned where their former copies were: the polar angle of a
direction (:func:`weave.frame.polar_deg`), the preview's view direction (:func:`weave.frame.direction`),
the log₁₀ RMS of the fits and baselines (:func:`fit.objective.log10_rms`) and the Klems bands'
sin² ϑ grid (:meth:`fit.klems_basis.KlemsBasis._sin2_grid`)."""

from __future__ import annotations

import numpy as np
import pytest

from weave.frame import angles, direction, polar_deg


def test01_polar_angle_is_ninety_less_the_elevation_on_both_sides():
    rng = np.random.default_rng(2)
    v = rng.standard_normal((1000, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    elevation, _, _ = angles(v)
    assert np.allclose(polar_deg(v), 90.0 - elevation, rtol=0, atol=1e-9)  # arccos vs arcsin near the ends
    assert np.array_equal(polar_deg(v * [1.0, 1.0, -1.0]), polar_deg(v))
    assert polar_deg([0.0, 0.0, -1.0]) == 0.0 and polar_deg([1.0, 0.0, 0.0]) == 90.0


def test02_the_preview_looks_along_the_sample_frame_direction():
    from weave.preview import _view_basis

    for elevation, azimuth in ((90.0, -90.0), (35.0, -60.0)):
        basis = _view_basis(elevation, azimuth)
        assert np.array_equal(basis[2], direction(elevation, azimuth))
        assert np.allclose(basis @ basis.T, np.eye(3), atol=1e-12)


def test03_log10_rms_is_the_rms_of_the_guarded_residual():
    from fit.objective import TINY, log10_residual, log10_rms

    prediction, value = np.array([1.0, 10.0, 0.0]), np.array([10.0, 1.0, 1.0])
    d = np.array([-1.0, 1.0, np.log10(TINY)])
    assert np.allclose(log10_residual(prediction, value), d, rtol=1e-15, atol=0)
    assert log10_rms(prediction, value) == float(np.sqrt(np.mean(log10_residual(prediction, value) ** 2)))
    assert log10_rms(prediction[:2], value[:2]) == 1.0


def test04_the_sin2_grid_spans_each_band_and_its_projected_solid_angle():
    from fit.klems_basis import FULL

    lo, hi, n = FULL._edges()
    grid = FULL._sin2_grid(lo, hi, np.array([0.0, 1.0]))
    assert np.allclose(grid[:, 0], np.sin(lo) ** 2, rtol=0, atol=1e-15)
    assert np.allclose(grid[:, 1], np.sin(hi) ** 2, rtol=0, atol=1e-15)
    assert np.allclose(np.pi / n * (grid[:, 1] - grid[:, 0]), FULL.projected_solid_angle, rtol=1e-12, atol=0)
    assert FULL.projected_solid_angle.sum() == pytest.approx(np.pi, rel=1e-12)  # Σ Λ = π over the hemisphere
