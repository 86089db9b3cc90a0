"""The instrument model: the ballistic peak's kernel and the exposure emulation."""

from __future__ import annotations

import numpy as np
import pytest

from sim.instrument import Exposure, Instrument, disc_overlap_area
from weave.errors import InputError
from weave.frame import direction, straight_through

RADII = [(1.0, 1.0), (1.0, 0.3), (0.25, 2.0), (0.0, 1.0), (1.5, 0.0)]


@pytest.mark.parametrize("aperture, source", RADII)
def test_kernel_integrates_to_one_over_the_sphere(aperture, source):
    inst = Instrument(aperture, source)
    psi = np.linspace(0.0, np.radians(aperture + source) * 1.001, 200001)
    integrand = inst.kernel(psi) * 2 * np.pi * np.sin(psi)  # dω = 2π sin ψ dψ about s
    integral = np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(psi))
    assert integral == pytest.approx(1.0, abs=1e-3)  # flat approximation: O((α+β)²) ≈ 1e-4


@pytest.mark.parametrize("aperture, source", [(1.0, 1.0), (1.0, 0.3)])
def test_kernel_is_the_convolution_of_two_uniform_discs(aperture, source):
    """Monte Carlo: the offset between a point of the source disc and one of the aperture disc."""
    rng = np.random.default_rng(1)
    n = 400_000
    a, b = np.radians(aperture), np.radians(source)

    def disc(r):
        rad, ang = r * np.sqrt(rng.random(n)), 2 * np.pi * rng.random(n)
        return np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)

    d = np.linalg.norm(disc(a) - disc(b), axis=1)
    edges = np.linspace(0, a + b, 21)
    counts, _ = np.histogram(d, edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    fine = np.linspace(edges[0], edges[-1], 20001)
    density = Instrument(aperture, source).kernel(fine) * 2 * np.pi * fine  # flat: d²ψ = 2πψ dψ
    expected = n * np.array([np.trapezoid(density[(fine >= lo) & (fine <= hi)], fine[(fine >= lo) & (fine <= hi)])
                             for lo, hi in zip(edges[:-1], edges[1:])])
    keep = expected > 100
    assert np.all(np.abs(counts[keep] - expected[keep]) < 5 * np.sqrt(expected[keep]) + 1e-3 * n), mid[keep]


def test_kernel_centre_value_and_support():
    inst = Instrument(1.0, 0.5)
    assert inst.kernel(0.0) == pytest.approx(1 / (np.pi * np.radians(1.0) ** 2))  # small disc inside big one
    assert inst.kernel(np.radians(1.5 + 1e-6)) == 0.0
    assert disc_overlap_area(0.0, 1.0, 1.0) == pytest.approx(np.pi)
    assert disc_overlap_area(2.0, 1.0, 1.0) == 0.0
    assert disc_overlap_area(1.0, 1.0, 1.0) == pytest.approx(2 * np.pi / 3 - np.sqrt(3) / 2)  # lens of unit discs


def test_ballistic_peak_sits_on_the_straight_through_direction_only():
    inst = Instrument()
    lights = direction([40.0, 60.0], [180.0, 30.0])
    s = straight_through([40.0, 60.0], [180.0, 30.0])
    np.testing.assert_allclose(s[0], direction(40.0, 0.0, back=True), atol=1e-12)  # docs/formats.md: θ_C = θ_L + 180°
    cams = np.concatenate([s, -s, direction([40.0], [90.0], back=True)])  # s, front mirrors, elsewhere
    peak = inst.ballistic_peak([0.2, 0.4], lights, cams)
    k0 = inst.kernel(0.0)
    assert peak[0, 0] == pytest.approx(0.2 * k0 / np.sin(np.radians(40)))
    assert peak[1, 1] == pytest.approx(0.4 * k0 / np.sin(np.radians(60)))
    assert peak[0, 1] == 0 and peak[1, 0] == 0
    assert np.all(peak[:, 2:] == 0)  # front side and far away: nothing


def test_projected_ballistic_peak_integrates_to_t_b():
    """∫ f_b |cos θ_o| dω = T_b over a fine grid about s."""
    inst = Instrument(1.0, 1.0)
    light = direction([50.0], [0.0])
    s = -light[0]
    # an orthonormal frame about s; polar grid of offsets out to α + β
    u = np.cross(s, [0, 0, 1.0]); u /= np.linalg.norm(u)
    w = np.cross(s, u)
    psi = np.linspace(0, np.radians(2.0), 801)[1:]
    phi = np.linspace(0, 2 * np.pi, 361)[:-1]
    P, F = np.meshgrid(psi, phi, indexing="ij")
    dirs = (np.cos(P)[..., None] * s + np.sin(P)[..., None] * (np.cos(F)[..., None] * u + np.sin(F)[..., None] * w))
    f = inst.ballistic_peak([0.25], light, dirs.reshape(-1, 3))[0].reshape(P.shape)
    dpsi, dphi = psi[1] - psi[0], phi[1] - phi[0]
    projected = np.sum(f * np.abs(dirs[..., 2]) * np.sin(P)) * dpsi * dphi
    assert projected == pytest.approx(0.25, rel=2e-3)


def test_exposure_clips_and_flags():
    total = np.array([1e-4, 0.01, 0.5, 1.0, 50.0])
    scattered = np.array([1e-4, 0.01, 0.5, 1.0, 0.8])
    reading, clipped, below, saturation = Exposure(20.0).apply(total, scattered)  # 20 dB: factor 10
    assert saturation == 1.0
    np.testing.assert_array_equal(clipped, [False, False, False, False, True])
    np.testing.assert_array_equal(below, [True, True, False, False, False])
    np.testing.assert_allclose(reading, [0.1, 0.1, 0.5, 1.0, 1.0])
    reading, clipped, _, saturation = Exposure(48.0, saturation=0.4).apply(total, scattered)
    assert saturation == 0.4 and clipped.tolist() == [False, False, True, True, True]
    assert reading[0] == pytest.approx(0.4 * 10 ** (-48 / 20))


@pytest.mark.parametrize("kwargs", [dict(aperture_deg=0.0, source_radius_deg=0.0), dict(aperture_deg=-1.0),
                                    dict(source_radius_deg=float("nan")), dict(aperture_deg=45.0)])
def test_bad_instrument_is_input_error(kwargs):
    with pytest.raises(InputError):
        Instrument(**kwargs)


def test_bad_exposure_is_input_error():
    with pytest.raises(InputError):
        Exposure(0.0)
    with pytest.raises(InputError):
        Exposure(30.0).apply(np.ones(3), np.zeros(3))  # nothing scattered to meter on
