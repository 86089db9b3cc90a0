"""σ_t that float32 cannot resolve at a tile's coordinates: refused with the largest usable value, or warned.

A ray is pushed 32 float32 ulps of the tile's largest coordinate off every surface it
crosses, so each entry into a yarn skips σ_t × that offset of optical depth
(:mod:`sim.periodic_geometry`). The same crossed cylinders at 1 mm and at 500 mm spacing
show the limit scaling with the tile.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from tracer_tiles import crossed_cylinders
from weave.errors import InputError


def scene_of(spacing, sigma):
    from sim.optics import YarnOptics
    from sim.scene import build_scene

    o = YarnOptics(sigma, 0.9, 0.5)
    return build_scene(crossed_cylinders(0.4 * spacing, spacing), {"warp": o, "weft": o})


def test01_limit_follows_the_tile_size(mi):
    from sim.periodic_geometry import MAX_SKIPPED_DEPTH, PeriodicGeometry

    small, large = (PeriodicGeometry(scene_of(s, 1.0)) for s in (1.0, 500.0))
    eps32 = np.finfo(np.float32).eps
    for geo, spacing in ((small, 1.0), (large, 500.0)):
        assert spacing <= geo.extent <= 2 * spacing  # the replicated region's largest coordinate
        assert geo.surface_eps == pytest.approx(32 * eps32 * geo.extent)
        assert geo.max_sigma_t() == pytest.approx(MAX_SKIPPED_DEPTH / geo.surface_eps)
    assert large.max_sigma_t() < 60 < small.max_sigma_t() / 100


def test02_too_large_sigma_t_is_refused_with_the_largest_usable_value(mi):
    from sim.periodic_geometry import PeriodicGeometry
    from sim.tracer import trace

    scene = scene_of(500.0, 100.0)
    limit = PeriodicGeometry(scene).max_sigma_t()
    with pytest.raises(InputError) as exc:
        trace(scene, [[0, 0, 1.0]], [[0, 0, -1.0]], 64, seed=0)
    message = str(exc.value)
    assert "\n" not in message and "σ_t too large for this tile" in message
    assert f"largest usable σ_t here is {limit:.4g}/mm" in message and "--sigma-t" in message
    # just below the limit it is traced (with the warning of a skip above WARN_SKIPPED_DEPTH)
    ok = scene.with_optics(_optics(0.99 * limit))
    with pytest.warns(UserWarning, match="skips"):
        tally = trace(ok, [[0, 0, 1.0]], [[0, 0, -1.0]], 64, seed=0)
    assert np.isfinite(tally.R).all()


def test03_moderate_sigma_t_is_silent(mi):
    from sim.periodic_geometry import WARN_SKIPPED_DEPTH, PeriodicGeometry
    from sim.tracer import trace

    scene = scene_of(500.0, 4.0)  # the default σ_t on a half-metre repeat: skips at most 0.015
    assert 4.0 * PeriodicGeometry(scene).surface_eps < WARN_SKIPPED_DEPTH
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        trace(scene, [[0, 0, 1.0]], [[0, 0, -1.0]], 64, seed=0)
        trace(scene_of(1.0, 1e3), [[0, 0, 1.0]], [[0, 0, -1.0]], 64, seed=0)  # σ_t 1000/mm on a 1 mm tile


def test04_the_slab_never_comes_near_the_limit(mi):
    from sim.optics import YarnOptics
    from sim.periodic_geometry import WARN_SKIPPED_DEPTH, PeriodicGeometry
    from sim.slab import slab_scene, slab_thickness

    for tau in (0.5, 1e3, 1e9):
        t = slab_thickness(tau)
        geo = PeriodicGeometry(slab_scene(YarnOptics(tau / t, 0.9, 0.5), thickness_mm=t))
        assert (tau / t) * geo.surface_eps < WARN_SKIPPED_DEPTH / 100
        assert geo.z_top - 0.0 < 1e-3  # the escape plane hugs the top face however thick the slab


def _optics(sigma):
    from sim.optics import YarnOptics

    o = YarnOptics(sigma, 0.9, 0.5)
    return {"warp": o, "weft": o}
