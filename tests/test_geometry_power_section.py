"""Power-ellipse (superellipse) yarn sections: their area, their meshes, the crimp that keeps them
apart, and the openness they leave at oblique incidence against the analytic shadow of straight yarns."""

from __future__ import annotations

import numpy as np
import pytest

from weave.geometry import TileOptions, build_tile_report
from weave.section import area_factor, half_height, outline, semi_axes

PLAIN = np.array([[True, False], [False, True]])
TWILL = np.array([[True, True, False, False], [False, True, True, False],
                  [False, False, True, True], [True, False, False, True]])


@pytest.mark.parametrize("n", [2.0, 3.0, 4.0, 10.0, 20.0])
def test01_area_factor_and_boundary_agree(n):
    """The boundary points lie on |x|^n + |z|^n = 1, the half-height is the same curve, and its
    shoelace area (100 000 points) is kappa(n): pi for the ellipse, towards 4 for the rectangle."""
    phi = np.linspace(0.0, 2.0 * np.pi, 100_000, endpoint=False)
    x, z = outline(phi, n)
    np.testing.assert_allclose(np.abs(x) ** n + np.abs(z) ** n, 1.0, rtol=1e-12)
    inner = np.abs(x) < 0.999  # nearer the side, 1 - |x|^n cancels: z is ill-conditioned in x there
    np.testing.assert_allclose(half_height(x[inner], n), np.abs(z[inner]), atol=1e-9)
    shoelace = 0.5 * np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z)
    assert shoelace == pytest.approx(area_factor(n), rel=1e-8)
    assert np.pi <= area_factor(n) < 4.0


@pytest.mark.parametrize("flatten", [False, True])
def test02_a_squarer_section_keeps_the_round_yarns_area(flatten):
    d, room = np.array([0.1, 0.3]), np.array([10.0, 0.12])
    for n in (2.0, 5.0, 12.0):
        a, b = semi_axes(d, np.ones(2), room, flatten, contact=0.5, flattening=3.0, exponent=n)
        np.testing.assert_allclose(area_factor(n) * a * b, np.pi * (d / 2) ** 2, rtol=1e-12)
    np.testing.assert_array_equal(semi_axes(d, np.ones(2), room, flatten, 0.5, 3.0),
                                  semi_axes(d, np.ones(2), room, flatten, 0.5, 3.0, exponent=2.0))


@pytest.mark.parametrize("n", [4.0, 10.0, 20.0])
@pytest.mark.parametrize("weave", [PLAIN, TWILL], ids=["plain", "twill"])
def test03_crimped_power_sections_are_meshed_within_tolerance_and_kept_apart(weave, n):
    """Dense flat yarns (fill 0.9, F = 4): the mesh reaches its tolerance, warp and weft do not
    overlap (the build's own check, here read back), and each yarn's volume is its round section
    times its length (Cavalieri: vertical sections keep their area over the crimp)."""
    ends, picks = weave.shape[1], weave.shape[0]
    d, p = 0.3, 0.4
    tile, report = build_tile_report(weave, [d] * ends, [p] * ends, [d] * picks, [p] * picks,
                                     TileOptions(flattening=4.0, fill=0.9, section_exponent=n))
    assert report.tolerance_reached_mm <= report.tolerance_mm
    assert report.overlap_depth_mm <= 0.0
    for yarn in tile.yarns:
        length = tile.period[1] if yarn.system == "warp" else tile.period[0]
        assert yarn.mesh.volume == pytest.approx(np.pi * (d / 2) ** 2 * length, rel=2e-3)
    ellipse, _ = build_tile_report(weave, [d] * ends, [p] * ends, [d] * picks, [p] * picks,
                                   TileOptions(flattening=4.0, fill=0.9))
    # the fuller shoulders need more room at the crossings: the cloth is thicker
    assert np.ptp(tile.z_range) > np.ptp(ellipse.z_range)


def test04_bad_exponent_is_refused():
    from weave.errors import InputError

    for n in (1.5, 25.0, float("nan")):
        with pytest.raises(InputError, match="section exponent"):
            build_tile_report(PLAIN, [0.3] * 2, [0.5] * 2, [0.3] * 2, [0.5] * 2, TileOptions(section_exponent=n))


@pytest.mark.parametrize("n", [2.0, 6.0])
def test05_straight_yarns_cast_the_analytic_shadow(mi, n):
    """Straight round-area yarns (no crimp, no flattening), opaque: T_b at incidence theta, tilted
    across the warp, is (1 - 2 w / p)(1 - 2 a / p) with the warp's shadow half-width
    w = (a^m + (b tan theta)^m)^(1/m), m = n / (n - 1) (the section's support function), the
    weft's shadow (along its length) unchanged. The mesh tolerance (0.05 % of the thickness) and the
    lattice (about 1/N) are far below the 0.5 % allowed (measured: 0.01-0.08 % for n = 2, 0.03-0.21 % for n = 6)."""
    from sim.ballistic import ballistic_transmittance
    from sim.optics import YarnOptics
    from sim.scene import build_scene

    d, p = 0.2, 0.5
    tile, _ = build_tile_report(PLAIN, [d] * 2, [p] * 2, [d] * 2, [p] * 2,
                                TileOptions(crimp=False, flatten=False, section_exponent=n, tolerance_mm=1e-4))
    opaque = {s: YarnOptics(sigma_t_per_mm=400.0, albedo=0.5, g=0.0) for s in ("warp", "weft")}
    theta = np.radians([0.0, 20.0, 40.0, 55.0])
    lights = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], axis=1)
    t_b = np.asarray(ballistic_transmittance(build_scene(tile, opaque), lights, 16384))
    a, b = semi_axes(np.array([d]), np.ones(1), np.array([p]), flatten=False, exponent=n)
    m = n / (n - 1.0)
    w = (a ** m + (b * np.tan(theta)) ** m) ** (1.0 / m)
    expected = (1.0 - 2.0 * w / p) * (1.0 - 2.0 * a / p)
    np.testing.assert_allclose(t_b, expected, rtol=0.005)
    if n > 2:  # a square shoulder blocks a tilted sight-line sooner than an elliptical one
        ellipse = (1.0 - 2.0 * np.sqrt(a ** 2 + (b * np.tan(theta)) ** 2) / p) * (1.0 - 2.0 * a / p)
        assert t_b[1] / t_b[0] < ellipse[1] / ellipse[0] - 0.01
