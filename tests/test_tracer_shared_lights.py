"""Shared-light walks (``trace(..., lights="shared")``): one walk serves every light direction.

Checked against independent references: adding-doubling (iadpython) per light on a slab,
where each light's R and T must come out of the same walks; and the separate-light tracer
(each light its own photons, a different random-number use) on a woven tile, point by
point. Fixed seeds; comparisons within stated numbers of standard errors. The woven tile's
comparisons (8 lights, every OGM-3 camera) are the validate tier; the slab's stay fast.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import SAMPLES
from tracer_checks import adding_doubling, assert_hemispherical_agree, check_tally, z_scores


def _lights(incidences_deg, azimuth_deg=0.0):
    inc, az = np.radians(np.asarray(incidences_deg, dtype=float)), np.radians(azimuth_deg)
    return np.stack([np.sin(inc) * np.cos(az), np.sin(inc) * np.sin(az), np.cos(inc)], axis=1)


@pytest.mark.parametrize("albedo,g,tau", [(0.9, 0.5, 2.0), (0.99, 0.9, 8.0)])
def test01_every_light_of_one_walk_set_matches_adding_doubling(mi, albedo, g, tau):
    pytest.importorskip("iadpython")
    from sim.optics import YarnOptics
    from sim.slab import slab_scene, slab_thickness
    from sim.tracer import trace

    incidences = [0.0, 30.0, 50.0, 70.0]
    thickness = slab_thickness(tau)
    scene = slab_scene(YarnOptics(tau / thickness, albedo, g), thickness_mm=thickness)
    cams = np.concatenate([_lights([0.0, 45.0]) * [1, 1, -1], _lights([20.0])])
    t = trace(scene, _lights(incidences), cams, 120_000, seed=21, lights="shared")
    check_tally(t)
    for k, inc in enumerate(incidences):
        *_, R_ad, T_ad = adding_doubling(albedo, tau, g, inc)  # T_ad holds the unscattered part too
        t_b = np.exp(-tau / np.cos(np.radians(inc)))
        for name, mc, ad, err in (("R", t.R[k], R_ad, t.R_stderr[k]), ("T", t.T[k] + t_b, T_ad, t.T_stderr[k])):
            # the lights share walks, so their errors are correlated: 3.5 σ each
            assert abs(mc - ad) <= 3.5 * err + 1e-4, f"{inc}°, {name}: MC {mc:.5f} ± {err:.5f} vs AD {ad:.5f}"
            assert err < 0.005
        # the sampled T_b counts the walks along this light's own beam
        assert abs(t.t_ballistic_sampled[k] - t_b) <= 4 * t.t_ballistic_stderr[k] + 1e-4


@pytest.fixture(scope="module")
def woven_pair(mi):
    """The plain sample under 8 OGM-3 lights, T and R cameras: separate and shared walks."""
    from sim.pipeline import prepare_fabric
    from sim.presets import load_preset
    from sim.tracer import trace

    fabric = prepare_fabric(SAMPLES / "plain.wif")
    preset = load_preset("ogm3")
    lights = preset.light_dirs[::6]
    cams = np.concatenate([preset.camera_dirs("T"), preset.camera_dirs("R")])
    separate = trace(fabric.scene, lights, cams, 6000, seed=31, lights="separate")
    shared = trace(fabric.scene, lights, cams, 48_000, seed=32, lights="shared")
    return separate, shared


@pytest.mark.validate
def test02_shared_walks_agree_with_separate_beams_point_by_point(woven_pair):
    separate, shared = woven_pair
    check_tally(shared)
    assert_hemispherical_agree(separate, shared, z_max=4.0)
    signal = separate.f_scattered > 0.01 * separate.f_scattered.max()
    z = z_scores(separate.f_scattered, separate.f_stderr, shared.f_scattered, shared.f_stderr)[signal]
    assert np.mean(np.abs(z) < 2) >= 0.93, np.mean(np.abs(z) < 2)
    assert np.all(np.abs(z) < 5), np.abs(z).max()
    # no bias common to the points: the mean z of ~600 points, correlated within a light
    assert abs(z.mean()) < 0.3, z.mean()


@pytest.mark.validate
def test03_shared_walks_trace_far_fewer_segments_per_sample(woven_pair):
    separate, shared = woven_pair
    lights = len(separate.R)
    per_sample_separate = separate.segments / separate.photons
    per_sample_shared = shared.segments / shared.photons
    # a separate sample of every light costs a walk per light; a shared one a single walk
    # plus its rays towards the lights and cameras at the first collision
    assert per_sample_shared < 0.5 * per_sample_separate, (per_sample_shared, per_sample_separate, lights)


def test04_bad_light_modes_are_refused(mi):
    from sim.optics import YarnOptics
    from sim.slab import slab_scene
    from sim.tracer import trace
    from weave.errors import InputError

    scene = slab_scene(YarnOptics(1.0, 0.9, 0.5))
    with pytest.raises(InputError, match="lights must be one of"):
        trace(scene, _lights([0.0]), _lights([0.0]) * [1, 1, -1], 16, seed=0, lights="pooled")
    with pytest.raises(InputError, match="next-event"):
        trace(scene, _lights([0.0]), _lights([0.0]) * [1, 1, -1], 16, seed=0, lights="shared", estimator="bins")
