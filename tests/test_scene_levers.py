"""The speed and memory levers keep the physics: one-tile scene, instanced copies, camera
subsets in next-event estimation, the memory estimate and the budget's refusal."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from helpers import REPO
from tracer_tiles import crossed_cylinders, lumpy_tile
from weave.errors import InputError
from weave.frame import direction

WEAVEPOINT = REPO.parent / "shared" / "data" / "wif" / "weavepoint_two_color_single_treadles.wif"


@pytest.fixture(scope="module")
def layouts(mi):
    """The lumpy tile as one tile (default), 3 × 3 instances and 3 × 3 merged copies."""
    from sim.optics import YarnOptics
    from sim.scene import build_scene

    o = YarnOptics(8.0, 0.9, 0.6)
    tile = lumpy_tile()
    return {name: build_scene(tile, {"warp": o, "weft": o}, **kw) for name, kw in
            (("single", {}), ("instanced", dict(replicas=3)), ("merged", dict(replicas=3, instanced=False)))}


def test01_one_tile_and_instanced_copies_give_the_merged_scene(layouts):
    """Same T_b (exact routine, float32 offsets aside) and the same sweep within its errors;
    instances trace the merged mesh's walks (prim_index = the face in the shape group)."""
    from sim.ballistic import ballistic_transmittance
    from sim.tracer import trace

    assert layouts["single"].replicas == 1 and layouts["instanced"].replicas == 3
    L = direction([15.0, 40.0, 70.0], [30.0, 300.0, 0.0])
    C = direction(np.arange(10, 90, 10), 180.0, back=True)
    tb = {k: ballistic_transmittance(s, L, rays_per_light=8192) for k, s in layouts.items()}
    np.testing.assert_allclose(tb["single"], tb["merged"], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(tb["instanced"], tb["merged"], rtol=1e-5, atol=1e-7)
    runs = {k: trace(s, L, C, 6000, seed=4) for k, s in layouts.items()}
    ref = runs["merged"]
    # the same seed through the same surfaces: float32 rounding of the instance transform aside,
    # the same walks (a few diverge: far inside the error bars)
    inst = runs["instanced"]
    assert np.all(np.abs(inst.f_scattered - ref.f_scattered) < 0.5 * ref.f_stderr)
    assert abs(inst.segments / ref.segments - 1) < 1e-3
    other = trace(layouts["single"], L, C, 6000, seed=5)  # an independent seed: a fair z-test
    z = (other.f_scattered - ref.f_scattered) / np.hypot(other.f_stderr, ref.f_stderr)
    assert np.all(np.abs(z) < 4.0) and 0.3 < np.mean(z * z) < 2.5, z
    for name in ("R", "T", "A"):
        zz = (getattr(other, name) - getattr(ref, name)) / np.hypot(getattr(other, f"{name}_stderr"),
                                                                 getattr(ref, f"{name}_stderr"))
        assert np.all(np.abs(zz) < 4.0), (name, zz)


def test02_rays_on_a_tile_edge_continue_from_the_opposite_edge(layouts):
    """In the one-tile scene a ray starting on an edge and leaving through it (x = 0 going -x,
    x = Lx going +x) is not stuck there: it crosses and matches the same ray in the 3 × 3 scene."""
    import drjit as dr
    import mitsuba as mi

    from sim.periodic_geometry import PeriodicGeometry
    from sim.shadow import transmittance

    out = {}
    for name in ("single", "merged"):
        geo = PeriodicGeometry(layouts[name])
        lx, ly = geo.period
        x = mi.Float([0.0, lx, 0.0, lx, 0.3 * lx])
        y = mi.Float([0.5 * ly, 0.5 * ly, 0.0, ly, ly])
        d = dr.normalize(mi.Vector3f(mi.Float([-1.0, 1.0, -0.3, 0.4, 0.0]), mi.Float([0.05, -0.05, -1.0, 1.0, 1.0]),
                                     mi.Float([-0.02, -0.02, -0.05, -0.05, -0.03])))
        tr, segs = transmittance(geo, mi.Point3f(x, y, mi.Float([0.2] * 5)), d, mi.UInt32(geo.empty), mi.Bool(True))
        out[name] = (tr.numpy(), segs.numpy())
    np.testing.assert_allclose(out["single"][0], out["merged"][0], rtol=1e-4, atol=1e-7)
    assert np.all(out["single"][1] < 1000)


def test03_a_yarn_past_or_on_the_tile_edge_gets_copies(mi):
    from sim.optics import YarnOptics
    from sim.scene import build_scene

    tile = crossed_cylinders(0.4, 1.0, 32)
    tile.yarns[1].mesh.vertices[:, 0] -= 0.45  # the warp now reaches past x = 0
    o = YarnOptics(1.0, 0.5, 0.0)
    assert build_scene(tile, {"warp": o, "weft": o}).replicas == 3
    # a yarn filling the tile across its length (the homogeneous slab) has faces on the edges
    from sim.slab import slab_tile

    assert build_scene(slab_tile(1.0), {"weft": o}).replicas == 3
    # the weave's own tiles keep their yarns inside their cells: one tile
    from weave.geometry import build_tile

    plain = np.array([[True, False], [False, True]])
    assert build_scene(build_tile(plain, [0.3] * 2, [0.5] * 2, [0.3] * 2, [0.5] * 2), {"warp": o, "weft": o}).replicas == 1


@pytest.mark.parametrize("sampling", ["phase", "uniform"])
def test04_camera_subsets_agree_with_every_camera_nee(layouts, sampling):
    """A random subset of K cameras per collision (weights C/K or V/K) is unbiased: against
    every-camera NEE of other seeds, z-scores consistent with N(0, 1) on every point."""
    from sim.tracer import trace

    L = direction([40.0, 60.0], [0.0, 90.0])
    C = direction(np.arange(10, 90, 4), 0.0, back=True)  # 20 cameras on an arc, as OGM-3's
    scene = layouts["single"]
    full = trace(scene, L, C, 12000, seed=11, nee_cameras=None)
    sub = trace(scene, L, C, 12000, seed=12, nee_cameras=4, nee_full_collisions=0, nee_sampling=sampling)
    z = (sub.f_scattered - full.f_scattered) / np.hypot(sub.f_stderr, full.f_stderr)
    assert np.all(np.abs(z) < 4.0), z
    assert 0.4 < np.mean(z * z) < 2.0, np.mean(z * z)
    assert sub.segments < 0.5 * full.segments  # the point of it
    # R, T, A do not depend on the shadow rays at all: the same walks as far as their own draws go
    assert np.all(np.abs(sub.T - full.T) < 4 * np.hypot(sub.T_stderr, full.T_stderr))


def test05_a_subset_as_large_as_the_cameras_is_every_camera(layouts):
    from sim.tracer import trace

    L = direction([40.0], [0.0])
    C = direction([20.0, 50.0, 80.0], 0.0, back=True)
    a = trace(layouts["single"], L, C, 2000, seed=3, nee_cameras=None)
    b = trace(layouts["single"], L, C, 2000, seed=3, nee_cameras=3, nee_full_collisions=0)
    np.testing.assert_array_equal(a.f_scattered, b.f_scattered)
    with pytest.raises(InputError):
        trace(layouts["single"], L, C, 16, seed=0, nee_cameras=0)
    with pytest.raises(InputError):
        trace(layouts["single"], L, C, 16, seed=0, nee_sampling="best")
    # the default ("auto"): every camera below NEE_SUBSET_MIN_CAMERAS cameras
    c = trace(layouts["single"], L, C, 2000, seed=3)
    np.testing.assert_array_equal(a.f_scattered, c.f_scattered)


def _rss_bytes() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) * 1024
    return 0


@pytest.mark.validate
@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc to read the resident memory")
def test06_memory_estimate_is_within_a_factor_of_the_scene_built(mi):
    """A 0.9 M-triangle tile: the triangles are predicted exactly before meshing, and the
    scene's resident memory lies between a quarter of the budget's estimate and the estimate."""
    import drjit as dr

    from sim.budget import SCENE_BYTES_PER_TRIANGLE
    from sim.optics import YarnOptics
    from sim.scene import build_scene
    from weave.geometry import TileOptions, build_tile_report

    inter = np.tile(np.array([[True, False], [False, True]]), (6, 6))
    n = inter.shape[0]
    tile, report = build_tile_report(inter, [0.3] * n, [0.5] * n, [0.3] * n, [0.5] * n,
                                     TileOptions(tolerance_mm=0.0012, max_triangles=10**8))
    assert report.triangles_predicted == tile.triangle_count > 500_000
    o = YarnOptics(6.0, 0.9, 0.7)
    before = _rss_bytes()
    scene = build_scene(tile, {"warp": o, "weft": o})
    dr.eval(scene.face_normal)
    grown = _rss_bytes() - before
    estimate = SCENE_BYTES_PER_TRIANGLE * tile.triangle_count
    assert estimate / 4 < grown < estimate, (grown, estimate)


def test07_over_the_memory_budget_a_default_tolerance_coarsens_a_given_one_is_refused(mi):
    from sim.budget import plan
    from weave.geometry import TileOptions, build_tile_report

    inter = np.tile(np.array([[True, False], [False, True]]), (4, 4))
    n = inter.shape[0]
    args = (inter, [0.3] * n, [0.5] * n, [0.3] * n, [0.5] * n)
    free, _ = build_tile_report(*args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tile, report = build_tile_report(*args, TileOptions(max_triangles=int(free.triangle_count / 1.7)))
    assert tile.triangle_count <= free.triangle_count / 1.7
    assert tile.tolerance_mm > free.tolerance_mm == report.tolerance_coarsened_from_mm
    assert any("coarsened" in str(w.message) for w in caught)
    with pytest.raises(InputError, match="M triangles at a tolerance"):  # past the coarsest (4 %) allowed
        build_tile_report(*args, TileOptions(max_triangles=free.triangle_count // 3))
    note = plan(4.0).note
    with pytest.raises(InputError, match="more than the .* M that fit the memory budget") as err:
        build_tile_report(*args, TileOptions(tolerance_mm=1e-4, max_triangles=free.triangle_count, limit_note=note))
    message = str(err.value)
    assert "\n" not in message and "--max-memory-gb" in message and "coarser --tolerance" in message


@pytest.mark.skipif(not WEAVEPOINT.is_file(), reason="needs ../shared/data/wif (the 1200 × 1200 WeavePoint draft)")
def test08_a_draft_that_cannot_fit_is_refused_in_one_line_before_any_mesh(tmp_path):
    """The WeavePoint draft's repeat is the whole 1200 × 1200 draft: refused by the CLI with exit
    status 2 and one line that says why and what raises the limit, and nothing written."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "weave_sim.cli.main", "simulate", str(WEAVEPOINT), "-o",
                           str(tmp_path / "s.csv"), "--no-progress"], capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "warning" not in line]
    assert len(errors) == 1 and "crossings" in errors[0] and "--max-memory-gb" in errors[0], proc.stderr
    assert not (tmp_path / "s.csv").exists()
