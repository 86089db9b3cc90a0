"""Keeping warp and weft apart: the crimp height that avoids overlap, and checks that it does.

Only near a crossing can warp end ``i`` and pick ``j`` share space: the warp never
reaches further than ``A_i,max`` from ``x_i`` and the pick never further than
``A_j,max`` from ``y_j`` (:mod:`weave.section` keeps yarns inside their cells), so they
can meet only over the rectangle ``|x - x_i| < A_i,max``, ``|y - y_j| < A_j,max``.
Over it, at a point ``(x, y)`` the warp fills ``z`` in ``Z_w(y) +- B_w(y) g_w`` with
``g_w = (1 - |(x - x_i) / A_w(y)|^n)^(1/n)`` (:func:`weave.section.half_height`; n = 2,
the ellipse, by default), the pick fills ``Z_f(x) +- B_f(x) g_f`` (:mod:`weave.yarn_model`).
With ``sigma = +1`` where the warp is on the face, they are apart wherever both are present iff

    gap = sigma (Z_w - Z_f) - (B_w g_w + B_f g_f) >= 0.

Both centrelines scale with one *separation* ``S`` (``Z_w = alpha S u_w``, ``Z_f =
(1 - alpha) S u_f``), so the smallest safe ``S`` is ``max (B_w g_w + B_f g_f) /
(sigma (alpha u_w - (1 - alpha) u_f))`` over the rectangle. The vertical semi-axes are
grown by the mesh tolerance so that the meshes, not only the ideal surfaces, stay
apart: a mesh lies inside its convex sections around a yarn (chords), and departs from
the ideal surface along it mostly vertically (chords of the crimp).

The rectangle is sampled on an ``n x n`` grid of interior points; crossings with the
same local configuration (identical samples) are evaluated once, which makes large
repeats of even yarns cheap. :func:`mesh_overlap_depth` is the independent a-posteriori
check: points of one system's meshes against the other system's implicit volume.
"""

from __future__ import annotations

import numpy as np

from weave.errors import InputError
from weave.section import half_height
from weave.yarn_model import YarnSystem

#: Samples per side of each crossing rectangle.
SAMPLES_PER_SIDE = 13


class CrossingSamples:
    """The samples of every distinct crossing configuration (module docstring).

    Attributes
    ----------
    sigma : (c,) float
        +1 where the warp is on the face.
    warp, weft : tuple of (c, n) arrays
        ``(u, du, a, b)`` of the warp at ``dy`` and of the pick at ``dx``.
    dx, dy : (c, n) float, mm
        Sample offsets from the crossing centre across the warp and across the pick.
    """

    def __init__(self, warp: YarnSystem, weft: YarnSystem, inflate_mm: float, n: int = SAMPLES_PER_SIDE):
        ends, picks = warp.count, weft.count
        i, j = np.meshgrid(np.arange(ends), np.arange(picks), indexing="ij")
        i, j = i.ravel(), j.ravel()
        q = (2.0 * np.arange(n) + 1.0 - n) / n  # interior points of [-1, 1]
        dx = warp.max_half_width()[i][:, None] * q
        dy = weft.max_half_width()[j][:, None] * q
        yarn_w = np.repeat(i, n)
        yarn_f = np.repeat(j, n)
        w = warp.sections(yarn_w, (weft.lateral[j][:, None] + dy).ravel())
        f = weft.sections(yarn_f, (warp.lateral[i][:, None] + dx).ravel())
        sigma = warp.profile.states[i, j]
        rows = np.column_stack([sigma, dx, dy, *(v.reshape(-1, n) for v in (*w, *f))])
        # Identical local configurations (up to rounding) need evaluating only once.
        scale = max(float(np.abs(rows).max()), 1.0)
        _, first = np.unique(np.round(rows / scale, 11), axis=0, return_index=True)
        self.sigma = sigma[first]
        self.dx, self.dy = dx[first], dy[first]
        self.warp = tuple(v.reshape(-1, n)[first] for v in w)
        self.weft = tuple(v.reshape(-1, n)[first] for v in f)
        self.inflate_mm = inflate_mm
        self.exponents = (warp.section_exponent, weft.section_exponent)

    def _thickness_terms(self):
        """``B_w g_w + B_f g_f`` on the (c, n_y, n_x) grid, and where both yarns are present."""
        _, _, a_w, b_w = self.warp  # (c, n_y): warp sampled along y
        _, _, a_f, b_f = self.weft  # (c, n_x): pick sampled along x
        e = self.inflate_mm
        qw = self.dx[:, None, :] / a_w[:, :, None]
        qf = self.dy[:, :, None] / a_f[:, None, :]
        both = (np.abs(qw) < 1.0) & (np.abs(qf) < 1.0)
        thick = ((b_w + e)[:, :, None] * half_height(qw, self.exponents[0])
                 + (b_f + e)[:, None, :] * half_height(qf, self.exponents[1]))
        return thick, both

    def gap(self, amp_w: float, amp_f: float) -> np.ndarray:
        """Vertical gap (mm) between the (inflated) yarns on the grid; +inf where one is absent."""
        thick, both = self._thickness_terms()
        dz = self.sigma[:, None, None] * (amp_w * self.warp[0][:, :, None] - amp_f * self.weft[0][:, None, :])
        return np.where(both, dz - thick, np.inf)

    def separation(self, alpha: float) -> float:
        """Smallest separation ``S`` (mm) with ``gap >= 0`` everywhere (module docstring)."""
        lever = self.sigma[:, None, None] * (alpha * self.warp[0][:, :, None]
                                             - (1.0 - alpha) * self.weft[0][:, None, :])
        thick, both = self._thickness_terms()
        need = both & (thick > 0.0)
        if np.any(need & (lever <= 0.0)):
            raise InputError("warp and weft cannot be kept apart: the yarns are too thick for their "
                             "spacing at this crimp (try thinner yarns or wider spacing)")
        return float(np.max(np.where(need, thick / np.where(need, lever, 1.0), 0.0)))


def mesh_overlap_depth(points, other: YarnSystem) -> float:
    """Deepest penetration (mm) of ``points`` into the ideal volume of ``other``'s yarns; <= 0 if none.

    Parameters
    ----------
    points : (m, 3) float, mm
        Points of the meshes of the other system (vertices, edge midpoints, centroids).
    other : YarnSystem
        The system whose volume they must stay out of.

    Returns
    -------
    float
        ``max(B g - |z - Z|)`` over the points that lie within a yarn's lateral extent:
        positive values are the depth (mm, measured vertically) of an overlap.
    """
    p = np.asarray(points, dtype=float)
    lateral, along = (p[:, 0], p[:, 1]) if other.name == "warp" else (p[:, 1], p[:, 0])
    # Sections never leave their thread's cell, so the cell's yarn is the only one
    # that can contain a point.
    yarn = np.clip(np.searchsorted(other.cell_edges, lateral, side="right") - 1, 0, other.count - 1)
    z, _, a, b = other.evaluate(yarn, along)
    q = (lateral - other.lateral[yarn]) / a
    depth = np.where(np.abs(q) < 1.0, b * half_height(q, other.section_exponent) - np.abs(p[:, 2] - z), -np.inf)
    return float(depth.max()) if len(depth) else -np.inf
