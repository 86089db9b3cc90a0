"""The code's own overlap check: it passes on built tiles and fails on deliberately overlapping ones."""

from __future__ import annotations

import numpy as np
import pytest

import weave.geometry as geometry
from weave.clearance import CrossingSamples, mesh_overlap_depth
from weave.errors import InputError
from weave.geometry import TileOptions, build_tile_report

PLAIN = np.array([[True, False], [False, True]])


def _systems(monkeypatch, inter, d, s):
    """Build a tile and capture its two yarn systems (with their final crimp amplitudes)."""
    seen = {}
    real = geometry._mesh_yarns

    def spy(systems, tol, report):
        seen["systems"] = systems
        return real(systems, tol, report)

    monkeypatch.setattr(geometry, "_mesh_yarns", spy)
    n = inter.shape[0]
    tile, report = build_tile_report(inter, [d] * n, [s] * n, [d] * n, [s] * n)
    return tile, report, seen["systems"]


@pytest.mark.parametrize("d, s", [(0.3, 0.5), (0.5, 0.5)])
def test01_sampled_gap_is_nonnegative_and_fails_when_the_crimp_is_lowered(monkeypatch, d, s):
    tile, report, (warp, weft) = _systems(monkeypatch, PLAIN, d, s)
    samples = CrossingSamples(warp, weft, inflate_mm=0.0)
    assert samples.gap(warp.amplitude, weft.amplitude).min() >= 0.0
    # 20 % less separation: the sections at the crossings must collide.
    assert samples.gap(0.8 * warp.amplitude, 0.8 * weft.amplitude).min() < 0.0


def test02_mesh_points_stay_out_and_are_caught_when_moved_in(monkeypatch):
    tile, report, (warp, weft) = _systems(monkeypatch, PLAIN, 0.3, 0.5)
    weft_points = np.concatenate([y.mesh.vertices for y in tile.yarns if y.system == "weft"])
    assert mesh_overlap_depth(weft_points, warp) < 0.0
    # Lift the picks by the separation: they now sit where the warp is.
    lifted = weft_points + [0.0, 0.0, report.separation_mm]
    depth = mesh_overlap_depth(lifted, warp)
    assert depth > 0.05  # an overlap of a good fraction of the yarn height is reported


def test03_the_separation_is_the_least_that_keeps_the_yarns_apart():
    """Plain weave of even, thin yarns: at the crossing centre the sections just touch, so
    S equals the sum of the (clearance-grown) vertical semi-axes there, whatever the mesh tolerance."""
    for tol in (None, 0.006):
        tile, report = build_tile_report(PLAIN, [0.3, 0.3], [0.5, 0.5], [0.3, 0.3], [0.5, 0.5],
                                         TileOptions(flatten=False, tolerance_mm=tol))
        assert report.clearance_mm == pytest.approx(0.003)
        assert report.separation_mm == pytest.approx(2 * (0.15 + report.clearance_mm), rel=1e-6)


def test04_round_yarns_wider_than_their_spacing_are_refused():
    with pytest.raises(InputError, match="round warp yarns"):
        build_tile_report(PLAIN, [0.6, 0.6], [0.5, 0.5], [0.3, 0.3], [0.5, 0.5], TileOptions(flatten=False))


@pytest.mark.parametrize("kwargs, match", [
    (dict(warp_thickness_mm=[0.3]), "warp thickness needs 2"),
    (dict(weft_spacing_mm=[0.5, -1.0]), "weft spacing must be positive"),
    (dict(tolerance_mm=0.0), "tolerance"),
    (dict(weft_cv=1.5), "weft CV"),
    (dict(correlation_length_mm=0.0), "correlation length"),
])
def test05_bad_arguments_raise_input_error(kwargs, match):
    args = dict(interlacement=PLAIN, warp_thickness_mm=[0.3, 0.3], warp_spacing_mm=[0.5, 0.5],
                weft_thickness_mm=[0.3, 0.3], weft_spacing_mm=[0.5, 0.5])
    options = {k: kwargs.pop(k) for k in list(kwargs) if k not in args}  # the rest: TileOptions, checked when made
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        build_tile_report(*args.values(), TileOptions(**options))


def test06_random_weaves_build_closed_separate_tiles_within_tolerance():
    """Random repeats, sizes, spacings, unevenness and switches: every tile is closed, meets its
    tolerance and passes the mesh check (without having to raise the crimp), or is refused
    with an InputError when round yarns are wider than their spacing."""
    rng = np.random.default_rng(7)
    built = 0
    for case in range(25):
        ends, picks = rng.integers(1, 7, 2)
        inter = rng.random((picks, ends)) < 0.5
        fill = rng.uniform(0.2, 1.0)
        s_w, s_f = rng.uniform(0.3, 1.0, ends), rng.uniform(0.3, 1.0, picks)
        kwargs = dict(warp_cv=rng.choice([0.0, 0.1]), weft_cv=rng.choice([0.0, 0.2]),
                      correlation_length_mm=rng.uniform(0.3, 3.0), seed=case,
                      crimp=bool(rng.random() < 0.8), flatten=bool(rng.random() < 0.8))
        try:
            tile, report = build_tile_report(inter, s_w * fill * rng.uniform(0.7, 1.3, ends), s_w,
                                             s_f * fill * rng.uniform(0.7, 1.3, picks), s_f, TileOptions(**kwargs))
        except InputError as exc:
            assert not kwargs["flatten"] and "round" in str(exc)
            continue
        built += 1
        assert report.tolerance_reached_mm <= report.tolerance_mm
        assert report.overlap_depth_mm < 0.0 and report.separation_raises == 0
        assert all(y.mesh.is_watertight and y.mesh.is_winding_consistent and y.mesh.volume > 0
                   for y in tile.yarns)
    assert built >= 20
