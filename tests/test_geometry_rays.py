"""Ray casting through tile meshes with Mitsuba: the crossed-cylinder formula of docs/formats.md, and a
mesh-level check that warp and weft never share space (with a tile built to fail it)."""

from __future__ import annotations

import numpy as np
import pytest

from weave.geometry import TileOptions, build_tile
from weave.tile import Tile

#: Rays per side of the jittered grid over one period (error of a fraction ~ 1 / RAYS).
RAYS = 256


def _mitsuba_mesh(mi, name, vertices, faces):
    mesh = mi.Mesh(name, vertex_count=len(vertices), face_count=len(faces),
                   has_vertex_normals=False, has_vertex_texcoords=False)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(np.asarray(vertices, dtype=np.float32).ravel())
    params["faces"] = mi.UInt32(np.asarray(faces, dtype=np.uint32).ravel())
    params.update()
    return mesh


def _scene(mi, tile: Tile, systems=("warp", "weft"), copies: int = 1):
    """Scene of the tile's yarns of ``systems``, replicated ``copies`` periods in each direction.

    The caps are dropped (as a tracer that replicates the tile does), so the copies join
    into continuous yarns and every surface crossing is a real entry or exit.
    """
    shapes = {"type": "scene"}
    for a in range(-copies, copies + 1):
        for b in range(-copies, copies + 1):
            shift = np.array([a * tile.period[0], b * tile.period[1], 0.0])
            for k, yarn in enumerate(tile.yarns):
                if yarn.system in systems:
                    sides = np.delete(yarn.mesh.faces, yarn.cap_faces, axis=0)
                    shapes[f"y{k}_{a}_{b}"] = _mitsuba_mesh(mi, f"y{k}_{a}_{b}", yarn.mesh.vertices + shift, sides)
    return mi.load_dict(shapes)


def _rays(mi, tile: Tile, direction, seed=1, n=RAYS):
    """``n x n`` rays along ``direction`` crossing the mid-plane on a jittered grid over one period."""
    rng = np.random.default_rng(seed)
    g = (np.arange(n)[:, None] + rng.random((n, n))) / n
    h = (np.arange(n)[None, :] + rng.random((n, n))) / n
    mid = np.stack([g.ravel() * tile.period[0], h.ravel() * tile.period[1],
                    np.full(n * n, tile.z_range.mean())], axis=1)
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    back = (tile.z_range[1] - tile.z_range[0]) + 1.0
    o = mid - back * d
    return mi.Ray3f(mi.Point3f(o[:, 0], o[:, 1], o[:, 2]), mi.Vector3f(*map(float, d))), o, d


def unobstructed_fraction(mi, tile: Tile, direction) -> float:
    scene = _scene(mi, tile)
    ray, _, _ = _rays(mi, tile, direction)
    return 1.0 - float(np.mean(np.asarray(scene.ray_intersect(ray).is_valid())))


def _intervals(mi, scene, ray, o, d, max_hits=16):
    """(rays, max_hits) distances along each ray of its surface crossings, and entering flags."""
    n = o.shape[0]
    dist = np.full((n, max_hits), np.inf)
    enter = np.zeros((n, max_hits), dtype=bool)
    alive = np.ones(n, dtype=bool)  # a lane that missed once has left the scene for good
    for k in range(max_hits):
        si = scene.ray_intersect(ray)
        alive &= np.asarray(si.is_valid())
        if not alive.any():
            break
        p = np.stack([np.asarray(c) for c in (si.p.x, si.p.y, si.p.z)], axis=1)
        nrm = np.stack([np.asarray(c) for c in (si.n.x, si.n.y, si.n.z)], axis=1)
        dist[alive, k] = (p[alive] - o[alive]) @ d
        enter[alive, k] = nrm[alive] @ d < 0.0
        ray = si.spawn_ray(mi.Vector3f(*map(float, d)))
    return dist, enter


def _inside(dist, enter, s):
    """Whether parameter ``s`` ((rays, m)) lies inside a closed mesh, from the crossings before it."""
    before = dist[:, None, :] < s[:, :, None]
    # Last crossing before s: entering means inside.
    last = np.where(before, dist[:, None, :], -np.inf).argmax(axis=2)
    any_before = before.any(axis=2)
    return any_before & np.take_along_axis(enter, last, axis=1)


def shared_depth_fraction(mi, tile: Tile, direction) -> float:
    """Fraction of rays along which some point is inside both a warp and a weft mesh."""
    ray, o, d = _rays(mi, tile, direction, seed=2, n=RAYS // 2)
    hits = {}
    for system in ("warp", "weft"):
        ray_s = mi.Ray3f(ray)
        hits[system] = _intervals(mi, _scene(mi, tile, (system,)), ray_s, o, d)
    # Points to test: midpoints between consecutive crossings of either system.
    dist = np.sort(np.concatenate([hits["warp"][0], hits["weft"][0]], axis=1), axis=1)
    finite = np.isfinite(dist)
    mids = np.where(finite[:, 1:] & finite[:, :-1], 0.5 * (dist[:, 1:] + dist[:, :-1]), -np.inf)
    both = _inside(*hits["warp"], mids) & _inside(*hits["weft"], mids)
    return float(both.any(axis=1).mean())


@pytest.fixture(scope="module")
def cylinders():
    """Round, uncrimped yarns: warp d/s = 0.4, weft d/s = 0.3 (different, so the planes differ)."""
    inter = np.array([[True, False], [False, True]])
    return build_tile(inter, [0.4, 0.4], [1.0, 1.0], [0.36, 0.36], [1.2, 1.2], TileOptions(crimp=False, flatten=False))


@pytest.mark.parametrize("theta_deg, plane", [(0.0, "x"), (45.0, "x"), (45.0, "y")])
def test01_crossed_cylinders_unobstructed_fraction(mi, cylinders, theta_deg, plane):
    """docs/formats.md: ((s - d)/s)^2-type product at normal incidence, (1 - d/s)(1 - d/(s cos θ)) at 45°:
    the yarns across the plane of incidence widen by 1/cos θ, those in it do not."""
    th = np.radians(theta_deg)
    across_x = 0.4 / 1.0  # warp (runs along y): across a plane of incidence containing x
    across_y = 0.36 / 1.2  # weft (runs along x)
    if plane == "x":
        direction = [np.sin(th), 0.0, -np.cos(th)]
        expected = (1 - across_x / np.cos(th)) * (1 - across_y)
    else:
        direction = [0.0, np.sin(th), -np.cos(th)]
        expected = (1 - across_x) * (1 - across_y / np.cos(th))
    measured = unobstructed_fraction(mi, cylinders, direction)
    assert abs(measured - expected) < 0.02, (measured, expected)


@pytest.mark.parametrize("pattern", ["plain", pytest.param("twill", marks=pytest.mark.validate)])
def test02_warp_and_weft_meshes_share_no_space(mi, pattern):
    """Along vertical and oblique rays no point is inside both a warp and a weft mesh."""
    if pattern == "plain":
        inter = np.array([[True, False], [False, True]])
    else:
        inter = np.array([[(i + j) % 4 < 2 for i in range(4)] for j in range(4)])
    n = inter.shape[0]
    tile = build_tile(inter, [0.45] * n, [0.5] * n, [0.45] * n, [0.5] * n, TileOptions(weft_cv=0.15, seed=3))
    for direction in ([0.0, 0.0, -1.0], [0.5, 0.3, -1.0]):
        assert shared_depth_fraction(mi, tile, direction) == 0.0


def test03_shared_space_check_catches_an_overlapping_tile(mi):
    """The same ray test on a tile whose picks are lifted into the warp's layer must fail."""
    inter = np.array([[True, False], [False, True]])
    tile = build_tile(inter, [0.45] * 2, [0.5] * 2, [0.45] * 2, [0.5] * 2)
    lift = 0.5 * (tile.z_range[1] - tile.z_range[0])
    for yarn in tile.yarns:
        if yarn.system == "weft":
            yarn.mesh.vertices = yarn.mesh.vertices + [0.0, 0.0, lift]
    assert shared_depth_fraction(mi, tile, [0.0, 0.0, -1.0]) > 0.1
