"""The analytic yarn model: crimp profiles (C1, periodic, through the crossings), section sizes,
and the unevenness field (its statistics against the model it claims)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from helpers import SAMPLES
from weave.centerline import CrimpProfile, thread_centres
from weave.section import FILL, FLATTENING_RATIO, RadiusField, semi_axes


@pytest.fixture(scope="module")
def profile():
    rng = np.random.default_rng(0)
    states = np.where(rng.random((3, 7)) < 0.5, 1.0, -1.0)
    centres, period = thread_centres(rng.uniform(0.3, 0.7, 7))
    return CrimpProfile.build(states, centres, period, np.full(7, 0.08))


def test01_profile_passes_through_the_crossings(profile):
    for k in range(3):
        u, du = profile.evaluate(np.full(7, k), profile.centres)
        np.testing.assert_array_equal(u, profile.states[k])
        np.testing.assert_array_equal(du, 0.0)


def test02_profile_is_periodic_and_c1(profile):
    t = np.linspace(-profile.period, 2 * profile.period, 200001)
    for k in range(3):
        u, du = profile.evaluate(np.full(len(t), k), t)
        u1, _ = profile.evaluate(np.full(len(t), k), t + profile.period)
        np.testing.assert_allclose(u, u1, atol=1e-12)
        h = t[1] - t[0]
        numeric = np.gradient(u, h)
        # The analytic slope matches the numeric one everywhere (no kinks: C1) ...
        assert np.max(np.abs(numeric - du)) < 1e-2 * np.abs(du).max() + 1e-9
        # ... and the slope itself has no jumps beyond what its bounded curvature allows.
        assert np.max(np.abs(np.diff(du))) < 1e-2 * np.abs(du).max()


def test02b_contact_is_one_on_crossings_zero_between_and_smooth(profile):
    np.testing.assert_allclose(profile.contact(profile.centres), 1.0)
    mids = 0.5 * (profile.centres[1:] + profile.centres[:-1])
    np.testing.assert_allclose(profile.contact(mids), 0.0, atol=1e-12)
    t = np.linspace(0.0, profile.period, 100001)
    w = profile.contact(t)
    slope = np.diff(w) / np.diff(t)
    assert np.max(np.abs(np.diff(slope))) < 0.01 * np.abs(slope).max()  # no kinks


def test03_sections_keep_the_area_and_the_room():
    d = np.array([0.2, 0.4, 0.8])
    room = np.full(3, 0.5 * FILL * 0.5)  # neighbours 0.5 mm apart
    a, b = semi_axes(d, np.ones(3), room, flatten=True)
    np.testing.assert_allclose(a * b, (d / 2) ** 2)  # area of the round yarn
    assert np.all(a <= room)
    assert a[0] / b[0] == pytest.approx(FLATTENING_RATIO, rel=0.01)  # thin yarn: free aspect ratio
    free_a, free_b = semi_axes(d, np.ones(3), room, flatten=True, contact=0.0)
    np.testing.assert_allclose(free_a * free_b, (d / 2) ** 2)
    assert free_a[0] == pytest.approx(free_b[0], rel=0.01)  # free span of a thin yarn: round
    a, b = semi_axes(d, np.ones(3), room, flatten=False)
    np.testing.assert_array_equal(a, d / 2)
    np.testing.assert_array_equal(b, d / 2)


def test03b_a_flat_yarn_keeps_its_aspect_ratio_between_crossings():
    """flattening F: the free span is F times wider than high, a crossing presses it FLATTENING_RATIO
    times flatter still; the area is that of the round yarn; F = 1 is the round default, bit for bit."""
    d = np.array([0.1])
    room = np.array([10.0])  # no neighbour limits it
    free_a, free_b = semi_axes(d, np.ones(1), room, flatten=True, contact=0.0, flattening=4.0)
    pressed_a, pressed_b = semi_axes(d, np.ones(1), room, flatten=True, contact=1.0, flattening=4.0)
    assert free_a[0] / free_b[0] == pytest.approx(4.0, rel=1e-3)
    assert pressed_a[0] / pressed_b[0] == pytest.approx(4.0 * FLATTENING_RATIO, rel=1e-3)
    np.testing.assert_allclose([free_a * free_b, pressed_a * pressed_b], [(d / 2) ** 2] * 2)
    for contact in (0.0, 0.3, 1.0):
        np.testing.assert_array_equal(semi_axes(d, np.ones(1), room, True, contact),
                                      semi_axes(d, np.ones(1), room, True, contact, flattening=1.0))


def test03c_flat_yarns_keep_the_openness_at_oblique_incidence(mi):
    """Gaps between flat yarns are shallow for their width: yarns as wide as round ones of twice their
    thickness but F = 4 (a quarter as high) leave the same openness along the normal and pass a larger
    share of it at 50°. Opaque yarns, so T_b
    is the open fraction seen from the light; the tiles come from the draft, as a sweep's would."""
    from sim.ballistic import ballistic_transmittance
    from sim.scene import build_scene
    from sim.optics import YarnOptics
    from weave.geometry import tile_from_draft
    from weave.wif import read_wif

    draft = read_wif(SAMPLES / "plain.wif")
    opaque = {s: YarnOptics(sigma_t_per_mm=400.0, albedo=0.5, g=0.0) for s in ("warp", "weft")}
    lights = np.array([[0.0, 0.0, 1.0], [np.sin(np.radians(50)), 0.0, np.cos(np.radians(50))]])

    def openness(cover, flattening):
        tile = tile_from_draft(dataclasses.replace(draft, warp_thickness_mm=cover * draft.warp_spacing_mm,
                                                   weft_thickness_mm=cover * draft.weft_spacing_mm),
                               flattening=flattening)
        return np.asarray(ballistic_transmittance(build_scene(tile, opaque), lights, 4096))

    round_ = openness(0.6, 1.0)
    flat = openness(0.3, 4.0)
    assert flat[0] == pytest.approx(round_[0], rel=0.2)
    assert flat[1] / flat[0] > 1.5 * round_[1] / round_[0]


@pytest.fixture(scope="module")
def field():
    return RadiusField.draw(300, period=16.0, cv=0.1, correlation_length_mm=1.0, seed=4, system="weft")


def test04_unevenness_has_the_stated_mean_cv_and_correlation(field):
    t = np.arange(0.0, 16.0, 0.05)
    r = np.stack([field.evaluate(np.full(len(t), k), t) for k in range(300)])
    per_yarn_mean = r.mean(axis=1)
    se = per_yarn_mean.std(ddof=1) / np.sqrt(len(per_yarn_mean))
    assert abs(r.mean() - 1.0) < 4 * se
    assert r.std() == pytest.approx(0.1, rel=0.05)
    g = (r - 1.0) / 0.1
    lag = 20  # 1.0 mm = the correlation length
    rho = np.mean(g * np.roll(g, -lag, axis=1)) / np.mean(g * g)
    assert rho == pytest.approx(np.exp(-0.5), abs=0.04)  # squared-exponential kernel at one length


def test05_unevenness_is_periodic_seeded_and_per_yarn(field):
    k = np.arange(300)
    np.testing.assert_allclose(field.evaluate(k, np.zeros(300)), field.evaluate(k, np.full(300, 16.0)), atol=1e-12)
    again = RadiusField.draw(5, period=16.0, cv=0.1, correlation_length_mm=1.0, seed=4, system="weft")
    t = np.linspace(0, 16, 50)
    for j in range(5):  # yarn j's field does not depend on how many yarns were drawn
        np.testing.assert_allclose(again.evaluate(np.full(50, j), t), field.evaluate(np.full(50, j), t))
    other = RadiusField.draw(5, period=16.0, cv=0.1, correlation_length_mm=1.0, seed=5, system="weft")
    assert not np.allclose(other.evaluate(np.zeros(50, int), t), field.evaluate(np.zeros(50, int), t))
