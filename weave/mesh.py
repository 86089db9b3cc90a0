"""Tessellating yarns by tolerance: rings of vertices on vertical sections, closed by flat caps.

Each yarn is meshed on its vertical sections (planes of constant length coordinate t,
:mod:`weave.yarn_model`): ``M`` points per section at parameter angles ``phi_m = 2 pi m /
M``, ``(c + A X(phi), t, Z + B Y(phi))`` in the yarn's (lateral, along, z) frame, with
``(X, Y) = (cos phi, sin phi)`` for an ellipse and the polar-angle points of a power ellipse
(:func:`weave.section.outline`), on
stations ``t_0 = 0 < ... < t_n = L`` along it; neighbouring sections are joined by two
triangles per quad and the two end sections, which lie exactly in the tile-edge planes,
are closed by fans (the caps of :class:`weave.tile.Yarn`). :data:`TOLERANCE_SHARE` of the
tolerance goes to each direction (the rest covers the twist of the quads, which the
two one-dimensional bounds do not see):

* around: a chord of a curve ``p(phi)`` deviates from it by at most ``dphi^2 / 8 *
  max |p''|``, and ``|p''| <= max(A, B)`` on an ellipse, which fixes ``M`` per system; for a
  power ellipse the deviation of the unit section's (area-scaled) chords is measured and
  scaled by ``max(A, B)``, which bounds what the affine stretch to ``A, B`` does to it;
* along: the same bound with ``|d^2 p / dt^2| <= |Z''| + |A''| + |B''|``, estimated by
  second differences on a fine grid (windowed maximum, so curvature jumps at ramp ends
  are caught); stations equidistribute ``integral sqrt(M(t) / (8 tol))``, so a straight
  stretch gets no stations at all and an even uncrimped yarn just its two end sections.

Area-preserving rings: the ``M`` vertices of a section sit at ``k(M) = sqrt(2 pi / (M sin(2 pi /
M)))`` times the ellipse's semi-axes (:func:`ring_scale`; for a power ellipse the square root of
the ratio of the areas of the unit section and its polygon), so that the polygon has the
section's area (a polygon inscribed in the ellipse has less: at 1 % of the yarn's thickness
its yarns would be about 1.2 % thinner in cross-section, which opens the gaps and moves the
sweep by more than its error; bench/bench_tolerance.py). Vertices then lie about 2/3 of a
chord's sagitta outside the ideal surface and chord midpoints 1/3 inside it: the
deviation from the surface is smaller than an inscribed polygon's, and within the
clearance that keeps warp and weft apart (:mod:`weave.clearance` inflates by the whole
tolerance).

:func:`tessellation_error` measures the result a posteriori: the distance between the
ideal surface at the vertices and at the parameter midpoints of edges and quads and the
mesh point there (the quad's centre is compared with the middle of its diagonal, which
lies on the mesh).
"""

from __future__ import annotations

import numpy as np

from weave.centerline import neighbour_pitches
from weave.section import SECTION_EXPONENT, area_factor, outline
from weave.yarn_model import YarnSystem

#: Share of the tolerance given to the chords around and to the chords along a yarn.
TOLERANCE_SHARE = 0.45
#: How often a system is meshed again when the measured error exceeds the tolerance.
MAX_REFINEMENTS = 3
#: Fewest points around a section.
MIN_SEGMENTS_AROUND = 6
#: Fine-grid points per crossing pitch used to estimate the curvature along a yarn.
FINE_PER_PITCH = 32


def ring_scale(m: int, exponent: float = SECTION_EXPONENT) -> float:
    """Factor on a section's semi-axes that gives its ``m``-gon of vertices the section's area."""
    x = 2.0 * np.pi / m
    if exponent == 2.0:
        return float(np.sqrt(x / np.sin(x)))
    px, py = outline(x * np.arange(m), exponent)
    polygon = 0.5 * float(np.sum(px * np.roll(py, -1) - np.roll(px, -1) * py))
    return float(np.sqrt(area_factor(exponent) / polygon))


def _chord_deviation(m: int, exponent: float) -> float:
    """Largest distance between the unit section at the parameter midpoints of an ``m``-gon's edges
    and the midpoints of its area-scaled edges (what :func:`tessellation_error` compares)."""
    phi = 2.0 * np.pi * np.arange(m + 1) / m
    vx, vy = (ring_scale(m, exponent) * v for v in outline(phi, exponent))
    ix, iy = outline(0.5 * (phi[1:] + phi[:-1]), exponent)
    return float(np.hypot(ix - 0.5 * (vx[1:] + vx[:-1]), iy - 0.5 * (vy[1:] + vy[:-1])).max())


def segments_around(max_semi_axis_mm: float, tol_mm: float, exponent: float = SECTION_EXPONENT) -> int:
    """Points around a section so that chords stay within ``tol_mm`` of a section of that size."""
    step = np.sqrt(8.0 * tol_mm / max_semi_axis_mm)
    m = max(MIN_SEGMENTS_AROUND, int(np.ceil(2.0 * np.pi / step)))
    if exponent == 2.0:
        return m
    while max_semi_axis_mm * _chord_deviation(m, exponent) > tol_mm:
        m = int(np.ceil(1.05 * m))
    return m


def _fine_grid(system: YarnSystem) -> np.ndarray:
    """Uniform grid over [0, L) fine enough to resolve every ramp, mm."""
    _, pitch = neighbour_pitches(system.profile.centres, system.length)
    n = max(64, int(np.ceil(FINE_PER_PITCH * system.length / pitch.min())))
    return np.linspace(0.0, system.length, n, endpoint=False)


def curvature_bound(system: YarnSystem) -> tuple[np.ndarray, np.ndarray, float]:
    """Bound of ``|d^2 p / dt^2|`` along every yarn on a fine grid, and the largest semi-axis.

    Returns
    -------
    t : (N,) float, mm
        The fine grid.
    bound : (n_yarns, N) float, 1/mm
        ``|Z''| + |A''| + |B''|``, maximum over each grid point and its two neighbours.
    max_axis : float, mm
        Largest lateral or vertical semi-axis any section reaches.
    """
    t = _fine_grid(system)
    n_yarns, n = system.count, len(t)
    yarn = np.repeat(np.arange(n_yarns), n)
    z, _, a, b = (v.reshape(n_yarns, n) for v in system.evaluate(yarn, np.tile(t, n_yarns)))
    h = t[1] - t[0]
    bound = np.zeros((n_yarns, n))
    for f in (z, a, b):
        bound += np.abs(np.roll(f, -1, axis=1) - 2.0 * f + np.roll(f, 1, axis=1)) / (h * h)
    bound = np.maximum(bound, np.maximum(np.roll(bound, 1, axis=1), np.roll(bound, -1, axis=1)))
    return t, bound, float(max(a.max(), b.max()))


def stations(t: np.ndarray, bound: np.ndarray, length: float, tol_mm: float) -> list:
    """Stations along each yarn that keep chords within ``tol_mm`` (module docstring).

    Parameters
    ----------
    t : (N,) float, mm
        Fine grid on [0, L).
    bound : (n_yarns, N) float, 1/mm
        Curvature bound on the grid (:func:`curvature_bound`).
    length : float, mm
    tol_mm : float

    Returns
    -------
    list of (n_k + 1,) float arrays, mm, from 0 to ``length`` inclusive.
    """
    density = np.sqrt(bound / (8.0 * tol_mm))  # intervals per mm
    cell = np.maximum(density, np.roll(density, -1, axis=1))  # worst end of each grid cell
    grid = np.append(t, length)
    h = np.diff(grid)
    # A tiny floor keeps the cumulative count strictly increasing, so it can be inverted.
    counts = np.concatenate([np.zeros((len(bound), 1)), np.cumsum(cell * h + 1e-9 * h, axis=1)], axis=1)
    out = []
    for c in counts:
        n_int = max(1, int(np.ceil(c[-1] - 1e-6)))
        s = np.interp(np.linspace(0.0, c[-1], n_int + 1), c, grid)
        s[0], s[-1] = 0.0, length
        out.append(s)
    return out


def _rings(system: YarnSystem, yarn: np.ndarray, t: np.ndarray, phi: np.ndarray, scale: float = 1.0):
    """Ideal-surface rings ``(lateral, along, z)`` at stations ``(yarn, t)`` and angles ``phi``.

    The yarn model is evaluated once per station (its height and semi-axes do not depend
    on the angle). ``t`` may reach L: the model is evaluated at ``t mod L`` (the same
    numbers as t = 0, so opposite caps match exactly) while the along-coordinate keeps ``t``;
    for 0 <= t < L the modulo is exact.

    Returns
    -------
    rings : (stations, len(phi), 3) float, mm
    z : (stations,) float, mm
        Centreline heights (for cap centres).
    """
    z, _, a, b = system.evaluate(yarn, np.mod(t, system.length))
    around, up = outline(phi, system.section_exponent)
    rings = np.stack([system.lateral[yarn][:, None] + (scale * a)[:, None] * around,
                      np.broadcast_to(t[:, None], (len(t), len(phi))),
                      z[:, None] + (scale * b)[:, None] * up], axis=-1)
    return rings, z


def _to_tile_frame(system: YarnSystem, local: np.ndarray) -> np.ndarray:
    """(lateral, along, z) -> (x, y, z): identity for warp, swap of x and y for weft."""
    return local if system.name == "warp" else local[..., [1, 0, 2]]


def ring_faces(n_stations: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Faces of a tube of ``n_stations`` rings of ``m`` points plus two cap centres.

    Vertex ``k * m + j`` is point ``j`` of ring ``k``; the cap centres are vertices
    ``n_stations * m`` (at t = 0) and ``n_stations * m + 1`` (at t = L). Winding is
    outward in a right-handed (lateral, along, z) frame.

    Returns
    -------
    faces : (2 m (n_stations - 1) + 2 m, 3) int
    cap_faces : (2 m,) int
        Indices of the cap triangles (the last ``2 m`` faces).
    """
    k = np.arange(n_stations - 1)[:, None]
    j = np.arange(m)[None, :]
    v00 = k * m + j
    v01 = k * m + (j + 1) % m
    v10 = v00 + m
    v11 = v01 + m
    # d/dt x d/dphi points outward, so each quad is (00, 10, 11) and (00, 11, 01).
    side = np.concatenate([np.stack([v00, v10, v11], -1).reshape(-1, 3),
                           np.stack([v00, v11, v01], -1).reshape(-1, 3)])
    c0, c1 = n_stations * m, n_stations * m + 1
    jj = np.arange(m)
    last = (n_stations - 1) * m
    cap0 = np.stack([np.full(m, c0), jj, (jj + 1) % m], -1)  # normal along -t
    cap1 = np.stack([np.full(m, c1), last + (jj + 1) % m, last + jj], -1)  # normal along +t
    faces = np.concatenate([side, cap0, cap1])
    return faces, np.arange(len(side), len(faces))


def predict_triangles(system: YarnSystem, tol_mm: float) -> int:
    """Triangles :func:`tessellate` gives ``system`` at ``tol_mm`` before any refinement (caps included).

    The a-priori counts of the module docstring, without building a mesh: a refinement, where the
    quads' twist needs one, adds a few per cent.
    """
    t_fine, bound, max_axis = curvature_bound(system)
    m = segments_around(max_axis, TOLERANCE_SHARE * tol_mm, system.section_exponent)
    along = stations(t_fine, bound, system.length, TOLERANCE_SHARE * tol_mm)
    return int(sum(2 * m * (len(s) - 1) + 2 * m for s in along))


def tessellate(system: YarnSystem, tol_mm: float):
    """Meshes of every yarn of ``system`` within ``tol_mm`` of the ideal surface.

    The a-priori counts (module docstring) are checked with :func:`tessellation_error`;
    where the quads' twist pushes the error past ``tol_mm``, both shares shrink in
    proportion and the system is meshed again (at most :data:`MAX_REFINEMENTS` times).

    Returns
    -------
    meshes : list of (vertices (v, 3) float mm, faces (f, 3) int, cap_faces (k,) int)
        In the tile frame, one entry per yarn, outward-oriented.
    segments : int
        Points around each section.
    along : list of (n_k + 1,) float arrays, mm
        The stations of each yarn.
    error : float
        The measured tolerance reached, mm.
    """
    t_fine, bound, max_axis = curvature_bound(system)
    share = TOLERANCE_SHARE
    for _ in range(MAX_REFINEMENTS + 1):
        m = segments_around(max_axis, share * tol_mm, system.section_exponent)
        along = stations(t_fine, bound, system.length, share * tol_mm)
        error = tessellation_error(system, along, m)
        if error <= tol_mm:
            break
        share *= 0.9 * tol_mm / error
    return _meshes(system, along, m), m, along, error


def _meshes(system: YarnSystem, along: list, m: int) -> list:
    """Vertex and face arrays of every yarn for the given stations and points around."""
    phi = 2.0 * np.pi * np.arange(m) / m
    sizes = np.array([len(s) for s in along])
    yarn = np.repeat(np.arange(system.count), sizes)
    # (stations, m, 3)
    ring, z = _rings(system, yarn, np.concatenate(along), phi, ring_scale(m, system.section_exponent))
    flip = system.name != "warp"  # the x <-> y swap mirrors the frame
    out = []
    start = 0
    for k, n_st in enumerate(sizes):
        rings = ring[start:start + n_st].reshape(-1, 3)
        first, last = start, start + n_st - 1
        centres = np.array([[system.lateral[k], 0.0, z[first]], [system.lateral[k], system.length, z[last]]])
        verts = _to_tile_frame(system, np.concatenate([rings, centres]))
        faces, caps = ring_faces(n_st, m)
        if flip:
            faces = faces[:, ::-1]
        out.append((np.ascontiguousarray(verts), faces, caps))
        start += n_st
    return out


def tessellation_error(system: YarnSystem, along: list, m: int) -> float:
    """Largest distance (mm) between the ideal surface and the mesh at vertices and edge and quad midpoints.

    Parameters
    ----------
    along : list of (n_k + 1,) float arrays
        The stations of each yarn, as used for its mesh.
    m : int
        Points around each section.
    """
    phi = 2.0 * np.pi * np.arange(m + 1) / m
    worst = 0.0
    for k, s in enumerate(along):
        t_mid = 0.5 * (s[1:] + s[:-1])
        tt = np.concatenate([s, t_mid])
        ph = np.concatenate([phi, 0.5 * (phi[1:] + phi[:-1])])
        p, _ = _rings(system, np.full(len(tt), k), tt, ph)  # (len(tt), len(ph), 3)
        n = len(s)
        ideal_corner = p[:n, :m + 1]
        # mesh vertices (seam repeated)
        corner, _ = _rings(system, np.full(n, k), s, phi, ring_scale(m, system.section_exponent))
        ideal_around = p[:n, m + 1:]  # ideal points between vertices of a ring
        ideal_along = p[n:, :m]  # ideal points halfway between rings
        ideal_centre = p[n:, m + 1:]  # ideal quad centres
        mesh_around = 0.5 * (corner[:, 1:] + corner[:, :-1])
        mesh_along = 0.5 * (corner[1:, :m] + corner[:-1, :m])
        mesh_centre = 0.5 * (corner[:-1, :-1] + corner[1:, 1:])  # on the quad's diagonal
        for ideal, mesh in ((ideal_corner, corner), (ideal_around, mesh_around), (ideal_along, mesh_along),
                            (ideal_centre, mesh_centre)):
            worst = max(worst, float(np.linalg.norm(ideal - mesh, axis=-1).max()))
    return worst
