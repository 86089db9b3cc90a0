"""A picture of a yarn tile: a shaded top view and an oblique 3-D view (matplotlib, Agg).

Both views are orthographic projections drawn with the painter's algorithm (triangles
sorted far to near) and Lambert shading from a light above the front-left. Large tiles
are shown by a window of their first ``max_threads`` ends and picks, so the picture
stays legible and quick.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

from weave.atomic import atomic_path  # noqa: E402
from weave.frame import direction  # noqa: E402
from weave.tile import Tile  # noqa: E402

DEFAULT_COLORS = {"warp": (0.27, 0.43, 0.67), "weft": (0.78, 0.55, 0.24)}
#: Light direction (towards the light) for the shading.
LIGHT = np.array([-0.4, -0.5, 1.0]) / np.linalg.norm([-0.4, -0.5, 1.0])


def _view_basis(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    """Rows: screen right, screen up, towards the viewer, for a viewer at (elevation, azimuth)."""
    toward = direction(elevation_deg, azimuth_deg)
    up_hint = np.array([0.0, 1.0, 0.0]) if elevation_deg > 89.0 else np.array([0.0, 0.0, 1.0])
    right = np.cross(up_hint, toward)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(toward, right), toward])


def _clip(polygon: np.ndarray, axis: int, limit: float) -> np.ndarray:
    """The part of a convex polygon ((k, 3) corners) with coordinate ``axis`` <= ``limit``."""
    out = []
    for p, q in zip(polygon, np.roll(polygon, -1, axis=0)):
        p_in, q_in = p[axis] <= limit, q[axis] <= limit
        if p_in:
            out.append(p)
        if p_in != q_in:
            out.append(p + (q - p) * (limit - p[axis]) / (q[axis] - p[axis]))
    return np.array(out).reshape(-1, 3)


def _polygons(tile: Tile, max_threads: int, warp_colors, weft_colors):
    """Polygons (list of (k, 3) corners), unit normals (n, 3) and RGB (n, 3) inside the window.

    The window holds the first ``max_threads`` ends and picks; triangles that cross its
    edges are clipped there, so long triangles of floats do not stick out.
    """
    limits = []
    for system, axis, n in (("warp", 0, tile.interlacement.shape[1]), ("weft", 1, tile.interlacement.shape[0])):
        if n > max_threads:
            centres = [y.mesh.vertices[:, axis].mean() for y in tile.yarns if y.system == system]
            limits.append((axis, 0.5 * (centres[max_threads - 1] + centres[max_threads])))
    polygons, normals, colours = [], [], []
    for yarn in tile.yarns:
        if yarn.thread >= max_threads:
            continue
        tri = yarn.mesh.vertices[yarn.mesh.faces]
        inside = np.ones(len(tri), dtype=bool)
        crossing = np.zeros(len(tri), dtype=bool)
        for axis, limit in limits:
            inside &= tri[:, :, axis].max(axis=1) <= limit
            crossing |= (tri[:, :, axis].min(axis=1) < limit) & (tri[:, :, axis].max(axis=1) > limit)
        crossing &= ~inside
        keep = inside | crossing
        clipped = []
        for k in np.flatnonzero(keep):
            poly = tri[k]
            if crossing[k]:
                for axis, limit in limits:
                    poly = _clip(poly, axis, limit)
            clipped.append(poly)
        table = warp_colors if yarn.system == "warp" else weft_colors
        rgb = DEFAULT_COLORS[yarn.system] if table is None else table[yarn.thread % len(table)]
        polygons += [p for p in clipped if len(p) >= 3]
        normals.append(yarn.mesh.face_normals[keep][[len(p) >= 3 for p in clipped]])
        colours.append(np.broadcast_to(np.asarray(rgb, dtype=float), (len(normals[-1]), 3)))
    return polygons, np.concatenate(normals), np.concatenate(colours)


def _draw(ax, polygons, normals, colours, basis, title):
    """One orthographic, shaded, depth-sorted view on ``ax``."""
    facing = np.flatnonzero(normals @ basis[2] > 0.0)  # back faces are hidden by the closed meshes
    triangle = np.array([len(polygons[k]) == 3 for k in facing], dtype=bool)
    screen = [None] * len(facing)  # right, up, towards the viewer
    depth = np.empty(len(facing))
    if triangle.any():  # nearly every face: one batched product instead of one per face
        where = np.flatnonzero(triangle)
        stacked = np.stack([polygons[facing[j]] for j in where]) @ basis.T
        depth[where] = stacked[:, :, 2].mean(axis=1)
        for j, p in zip(where, stacked[:, :, :2]):
            screen[j] = p
    for j in np.flatnonzero(~triangle):  # faces clipped at the window's edges
        p = polygons[facing[j]] @ basis.T
        depth[j], screen[j] = p[:, 2].mean(), p[:, :2]
    order = np.argsort(depth)  # far to near
    shade = 0.3 + 0.7 * np.clip(normals[facing] @ LIGHT, 0.0, 1.0)
    rgb = np.clip(colours[facing] * shade[:, None], 0.0, 1.0)[order]
    polys = [screen[k] for k in order]
    ax.add_collection(PolyCollection(polys, facecolors=rgb, edgecolors=rgb, linewidths=0.2))
    corners = np.concatenate(polys)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    pad = 0.03 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_axis_off()


def render_tile(tile: Tile, png_path, *, warp_colors=None, weft_colors=None, max_threads: int = 8,
                dpi: int = 150) -> None:
    """Write a PNG with a top view and an oblique view of ``tile`` (atomically).

    Parameters
    ----------
    tile : Tile
    png_path : path
    warp_colors, weft_colors : (n, 3) float in [0, 1], optional
        Per-thread colours (e.g. the draft's); default one colour per system.
    max_threads : int, default 8
        Largest number of ends and of picks shown; bigger tiles are shown by that window.
    dpi : int, default 150
    """
    polygons, normals, colours = _polygons(tile, max_threads, warp_colors, weft_colors)
    ends, picks = tile.interlacement.shape[1], tile.interlacement.shape[0]
    shown = "" if max(ends, picks) <= max_threads else f", first {min(ends, max_threads)} × {min(picks, max_threads)}"
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    _draw(axes[0], polygons, normals, colours, _view_basis(90.0, -90.0), f"top view (front, +z){shown}")
    _draw(axes[1], polygons, normals, colours, _view_basis(35.0, -60.0), "oblique view")
    fig.suptitle(f"tile {tile.period[0]:.3g} × {tile.period[1]:.3g} mm, {ends} ends × {picks} picks, "
                 f"{tile.triangle_count} triangles", fontsize=10)
    fig.tight_layout()
    with atomic_path(png_path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
