"""The tile's meshes: closed, outward, periodic, identified, within tolerance, no bigger than needed."""

from __future__ import annotations

import numpy as np
import pytest

from weave.geometry import TileOptions, build_tile, build_tile_report

PLAIN = np.array([[True, False], [False, True]])
TWILL = np.array([[(i + j) % 4 < 2 for i in range(4)] for j in range(4)])
SATIN5 = np.array([[(2 * j - i) % 5 == 0 for i in range(5)] for j in range(5)])


def _tile(inter, d=0.3, s=0.5, **kw):
    picks, ends = inter.shape
    return build_tile(inter, [d] * ends, [s] * ends, [d * 1.1] * picks, [s * 1.2] * picks, TileOptions(**kw))


CASES = {
    "plain": dict(inter=PLAIN),
    "twill": dict(inter=TWILL),
    "satin5-dense": dict(inter=SATIN5, d=0.5, s=0.5),
    "plain-uneven": dict(inter=PLAIN, warp_cv=0.1, weft_cv=0.2, correlation_length_mm=0.4, seed=5),
    "cylinders": dict(inter=PLAIN, crimp=False, flatten=False),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def tile(request):
    return _tile(**CASES[request.param])


def test01_every_yarn_is_closed_and_outward(tile):
    for yarn in tile.yarns:
        m = yarn.mesh
        assert m.is_watertight and m.is_winding_consistent
        assert m.volume > 0.0  # outward: the divergence theorem gives a positive volume
        # Each side face's normal points away from the yarn's lateral axis: on a section symmetric
        # about its axis (ellipse: (a cos φ)(cos φ / a) = cos² φ) the product is never negative.
        side = np.delete(np.arange(len(m.faces)), yarn.cap_faces)
        axis = 0 if yarn.system == "warp" else 1
        centre_lateral = m.vertices[:, axis].mean()
        c = m.triangles_center[side]
        outward = (c[:, axis] - centre_lateral) * m.face_normals[side, axis]
        assert np.all(outward >= -1e-12), np.mean(outward >= -1e-12)  # turned inside out: 8 % at most


def test02_caps_lie_in_the_tile_edge_planes_and_match_across(tile):
    lx, ly = tile.period
    for yarn in tile.yarns:
        axis, length = (1, ly) if yarn.system == "warp" else (0, lx)
        caps = yarn.mesh.triangles[yarn.cap_faces]  # (k, 3, 3)
        coord = caps[..., axis]
        at0 = np.all(coord == 0.0, axis=1)
        atl = np.all(coord == length, axis=1)
        assert np.all(at0 | atl) and at0.sum() == atl.sum() > 0
        v0 = np.unique(caps[at0].reshape(-1, 3), axis=0)
        v1 = np.unique(caps[atl].reshape(-1, 3), axis=0)
        v1[:, axis] -= length
        np.testing.assert_array_equal(v0, v1)  # exactly periodic: bitwise equal after the shift
        # Nothing of the yarn reaches past its edge planes.
        assert yarn.mesh.vertices[:, axis].min() == 0.0 and yarn.mesh.vertices[:, axis].max() == length


def test03_yarns_stay_in_their_cells_and_carry_identity(tile):
    picks, ends = tile.interlacement.shape
    assert [(y.system, y.thread) for y in tile.yarns] == \
        [("warp", i) for i in range(ends)] + [("weft", j) for j in range(picks)]
    lx, ly = tile.period
    for yarn in tile.yarns:
        axis, width, n = (0, lx, ends) if yarn.system == "warp" else (1, ly, picks)
        lo, hi = yarn.thread * width / n, (yarn.thread + 1) * width / n
        v = yarn.mesh.vertices[:, axis]
        assert lo < v.min() and v.max() < hi
    z = np.concatenate([y.mesh.vertices[:, 2] for y in tile.yarns])
    np.testing.assert_allclose(tile.z_range, [z.min(), z.max()])


def test04_crimp_follows_the_interlacement():
    """At each crossing the yarn on the face is above the other (centre heights from the mesh)."""
    tile = _tile(TWILL)
    lx, ly = tile.period
    ends = tile.interlacement.shape[1]
    picks = tile.interlacement.shape[0]
    for j in range(picks):
        for i in range(ends):
            x, y = (i + 0.5) * lx / ends, (j + 0.5) * ly / picks
            warp = tile.yarns[i].mesh.vertices
            weft = tile.yarns[ends + j].mesh.vertices
            zw = warp[np.abs(warp[:, 1] - y) < 0.2 * ly / picks, 2].mean()  # plateau sections
            zf = weft[np.abs(weft[:, 0] - x) < 0.2 * lx / ends, 2].mean()
            assert (zw > zf) == tile.interlacement[j, i]


def test05_round_uncrimped_yarns_are_cylinders_within_tolerance():
    """Independent of the tessellation code: every mesh point (vertices, centroids, edge
    midpoints) lies within tol of radius r from the cylinder's axis, and the sections have
    the circle's area (area-preserving rings: an inscribed polygon would make the yarns thinner)."""
    d, tol = 0.3, 0.004
    tile = _tile(PLAIN, d=d, crimp=False, flatten=False, tolerance_mm=tol)
    for yarn in tile.yarns:
        m = yarn.mesh
        side = np.delete(m.faces, yarn.cap_faces, axis=0)
        tri = m.vertices[side]
        pts = np.concatenate([tri.reshape(-1, 3), tri.mean(axis=1), 0.5 * (tri + np.roll(tri, 1, axis=1)).reshape(-1, 3)])
        lateral = 0 if yarn.system == "warp" else 1
        r0 = d / 2 if yarn.system == "warp" else 1.1 * d / 2
        centre = np.array([pts[:, lateral].mean(), pts[:, 2].mean()])
        r = np.hypot(pts[:, lateral] - centre[0], pts[:, 2] - centre[1])
        assert r.max() <= r0 + tol and r.min() >= r0 - tol
        assert r.max() > r0 > r.min()  # vertices outside, chord midpoints inside
        assert len(m.faces) < 100  # straight even yarn: two sections and the caps only
        # cross-section area = volume / length, against the circle's
        length = tile.period[1] if yarn.system == "warp" else tile.period[0]
        assert m.volume / length == pytest.approx(np.pi * r0 ** 2, rel=1e-9)


@pytest.mark.parametrize("inter", [PLAIN, TWILL], ids=["plain", "twill"])
def test06_tolerance_is_reached_and_drives_the_triangle_count(inter):
    counts = []
    n = inter.shape[0]
    for tol in (0.012, 0.003):
        tile, report = build_tile_report(inter, [0.3] * n, [0.5] * n, [0.3] * n, [0.5] * n,
                                         TileOptions(tolerance_mm=tol))
        assert report.tolerance_reached_mm <= tol
        assert report.overlap_depth_mm < 0.0
        counts.append(tile.triangle_count)
    # Chord error ~ h^2 in both directions: a quarter of the tolerance needs about 4x the triangles.
    assert 2.5 < counts[1] / counts[0] < 6.0


def test07_default_tolerance_is_two_percent_and_a_plain_tile_is_small():
    tile, report = build_tile_report(PLAIN, [0.3, 0.3], [0.5, 0.5], [0.36, 0.36], [0.6, 0.6])
    assert report.tolerance_mm == pytest.approx(0.006)
    assert report.tolerance_reached_mm <= 0.006
    assert 2000 <= tile.triangle_count <= 25000
    assert tile.tolerance_mm == report.tolerance_mm
