"""Colour channels on one walk (:func:`sim.tracer.trace` with ``albedo_channels``): three weights
per photon, Russian roulette on the largest.

References: the one-channel tracer itself, run with the same seed (equal channels must give
its numbers exactly) and run at each channel's albedo with other seeds (statistically equal).
"""

from __future__ import annotations

import numpy as np
import pytest

from tracer_checks import z_scores
from tracer_tiles import lumpy_tile
from weave.errors import InputError
from weave.frame import direction

LIGHTS = direction(np.array([50.0, 70.0]), np.array([0.0, 120.0]))
CAMERAS = np.concatenate([direction(np.array([30.0, 60.0, 85.0]), np.array([180.0, 200.0, 0.0]), back=True),
                          direction(np.array([45.0]), np.array([90.0]))])
#: Combined standard errors two independent estimates may differ by (4.5: ~24 points per channel,
#: Šidák-corrected 1 % false alarms ≈ 3.5 σ; the margin covers the error bars' own scatter).
Z_MAX = 4.5


def _scene(optics_albedo, channel_albedo=None):
    from sim.optics import YarnOptics
    from sim.scene import build_scene

    tile = lumpy_tile()
    optics = {"warp": YarnOptics(6.0, optics_albedo, 0.6), "weft": YarnOptics(6.0, optics_albedo, 0.3)}
    channels = None if channel_albedo is None else {(y.system, y.thread): channel_albedo for y in tile.yarns}
    return build_scene(tile, optics, channel_albedo=channels)


@pytest.mark.parametrize("lights,estimator", [("separate", "nee"), ("shared", "nee"), ("separate", "bins")])
def test01_equal_channels_give_the_one_channel_numbers_exactly(mi, lights, estimator):
    """Three channels of albedo 0.8 on one walk: each channel is the mono trace of albedo 0.8 with
    the same seed bit for bit (R, T, A, f and its error), their mean to the last bit; with both
    light modes and both estimators."""
    from sim.tracer import trace

    kw = dict(lights=lights, estimator=estimator)
    mono = trace(_scene(0.8), LIGHTS, CAMERAS, 3000, seed=5, **kw)
    rgb_scene = _scene(0.5, (0.8, 0.8, 0.8))  # the optics' own albedo is replaced by the channels'
    assert rgb_scene.channels == 3
    rgb = trace(rgb_scene, LIGHTS, CAMERAS, 3000, seed=5, **kw)
    assert rgb.f_channels.shape == mono.f_scattered.shape + (3,)
    for k in range(3):
        np.testing.assert_array_equal(rgb.f_channels[..., k], mono.f_scattered)
        np.testing.assert_array_equal(rgb.f_channels_stderr[..., k], mono.f_stderr)
        for name in ("R", "T", "A"):
            np.testing.assert_array_equal(getattr(rgb, f"{name}_channels")[:, k], getattr(mono, name))
    for name in ("f_scattered", "f_stderr", "R", "T", "A", "R_stderr", "t_ballistic_sampled", "truncated"):
        # the channel mean (3x)/3 may differ from x in the last bit of float64
        np.testing.assert_allclose(getattr(rgb, name), getattr(mono, name), rtol=1e-14, atol=0, err_msg=name)
    assert rgb.segments == mono.segments


@pytest.mark.parametrize("lights", ["separate", "shared"])
def test02_each_channel_matches_a_mono_trace_at_its_albedo(mi, lights):
    """Channels (0.95, 0.7, 0.3): channel k agrees with a mono trace at albedo k (other seeds) within
    Z_MAX combined standard errors at every light and camera, and in R, T, A; the mean column is
    the mean of the channels."""
    from sim.tracer import trace

    albedos = (0.95, 0.7, 0.3)
    rgb = trace(_scene(0.5, albedos), LIGHTS, CAMERAS, 6000, seed=11, lights=lights)
    np.testing.assert_allclose(rgb.f_scattered, rgb.f_channels.mean(axis=-1), rtol=1e-12)
    for k, a in enumerate(albedos):
        mono = trace(_scene(a), LIGHTS, CAMERAS, 6000, seed=100 + k, lights=lights)
        z = z_scores(rgb.f_channels[..., k], rgb.f_channels_stderr[..., k], mono.f_scattered, mono.f_stderr)
        assert np.all(np.abs(z) < Z_MAX), (a, z)
        for name in ("R", "T", "A"):  # the channel's own error taken as the mono one's (same walks)
            diff = np.abs(getattr(rgb, f"{name}_channels")[:, k] - getattr(mono, name))
            assert np.all(diff < Z_MAX * np.sqrt(2) * getattr(mono, f"{name}_stderr") + 1e-6), (name, a)
    # the darker channel is darker everywhere it carries light
    assert np.all(rgb.f_channels[..., 0] >= rgb.f_channels[..., 2])


def test03_channels_need_weight_absorption(mi):
    from sim.tracer import trace

    with pytest.raises(InputError, match="absorption='weight'"):
        trace(_scene(0.5, (0.9, 0.5, 0.2)), LIGHTS, CAMERAS, 16, seed=0, absorption="survival")
