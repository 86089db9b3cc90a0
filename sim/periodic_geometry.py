"""One ray segment in the periodic tile, and wrapping points into the central tile.

A segment starts at a point inside the central tile ``[0, Lx] × [0, Ly]`` and ends at
the first of: a yarn surface, the escape planes just outside the cloth
(``z_range`` widened by a small margin) or the edge of the replicated region of
:class:`sim.scene.TracerScene`. End points are wrapped back into the central tile
by modulo, which keeps every lateral coordinate in [0, L] (no signed distances that
could turn into a negative optical depth), and pushed a few float32 ulps off the
surface they hit, to the side the ray goes.

Medium tracking: the segment's medium is the carried state, except when it ends on
a face that it *leaves*: that face names the medium authoritatively, which repairs
the state after an entry missed through a crack between triangles. A face that it
enters sets the state for the next segment. Yarn surfaces may touch along lines or
points, but must not *share faces*: of two coincident faces the ray tracer reports
one, and the transition through the other is lost (a test stand-in with yarns 1 µm
apart behaves as a closed slab; the geometry of :mod:`weave.geometry` keeps yarns
apart by its clearance).
"""

from __future__ import annotations

from sim.variant import prepare_llvm

prepare_llvm()  # before Dr.Jit loads: it must pick libLLVM >= 16

import drjit as dr
import mitsuba as mi
import numpy as np


class PeriodicGeometry:
    """Constants of a :class:`~sim.scene.TracerScene` that the kernels bake in.

    Parameters
    ----------
    scene : sim.scene.TracerScene
    """

    def __init__(self, scene):
        self.scene = scene
        lx, ly = (float(v) for v in scene.period)
        z0, z1 = (float(v) for v in scene.z_range)
        half = (scene.replicas - 1) // 2
        lateral_margin = 1e-4 * min(lx, ly)
        self.period = (lx, ly)
        self.lo = (-half * lx + lateral_margin, -half * ly + lateral_margin)
        self.hi = ((half + 1) * lx - lateral_margin, (half + 1) * ly - lateral_margin)
        z_margin = 1e-4 * max(z1 - z0, min(lx, ly))
        self.z_bot, self.z_top = z0 - z_margin, z1 + z_margin
        extent = max(abs(self.lo[0]), abs(self.lo[1]), self.hi[0], self.hi[1], abs(z0), abs(z1), 1.0)
        # Offset off a surface: a few float32 ulps at the largest coordinate.
        self.surface_eps = float(32 * np.finfo(np.float32).eps * extent)
        self.empty = scene.empty
        self.sigma_t, self.albedo, self.g = scene.sigma_t, scene.albedo, scene.g

    @staticmethod
    def _dist_to(o, d, lo, hi):
        """Distance along d from o to the face of [lo, hi] it exits through (inf if d = 0)."""
        return dr.select(d > 0, (hi - o) * dr.rcp(d), dr.select(d < 0, (lo - o) * dr.rcp(d), dr.inf))

    def segment(self, o, d, medium, active):
        """Trace one segment from ``o`` (central tile) along unit ``d`` in carried ``medium``.

        Returns
        -------
        t_end : Float, mm
            Length of the segment.
        seg_medium : UInt32
            Medium the segment runs through.
        next_medium : UInt32
            Medium after its end.
        hit, escaped : Bool
            Ends on a yarn surface / on an escape plane (the ray leaves the cloth).
        n_hit : Vector3f
            Outward normal of the surface hit (undefined when not ``hit``).
        """
        scene = self.scene
        t_z = self._dist_to(o.z, d.z, self.z_bot, self.z_top)
        t_box = dr.minimum(self._dist_to(o.x, d.x, self.lo[0], self.hi[0]),
                           self._dist_to(o.y, d.y, self.lo[1], self.hi[1]))
        maxt = dr.minimum(t_z, t_box)
        ray = mi.Ray3f(o, d)
        ray.maxt = maxt
        pi = scene.mi_scene.ray_intersect_preliminary(ray, coherent=False, active=active)
        hit = active & pi.is_valid()
        n_hit = dr.gather(mi.Vector3f, scene.face_normal, pi.prim_index, hit)
        face_medium = dr.gather(mi.UInt32, scene.face_medium, pi.prim_index, hit)
        leaving = dr.dot(d, n_hit) > 0
        seg_medium = dr.select(hit & leaving, face_medium, medium)
        next_medium = dr.select(hit, dr.select(leaving, self.empty, face_medium), medium)
        t_end = dr.select(hit, pi.t, maxt)
        escaped = active & ~hit & (t_z <= t_box)
        return t_end, seg_medium, next_medium, hit, escaped, n_hit

    def wrap(self, p):
        """``p`` with x, y wrapped by modulo into [0, Lx] × [0, Ly]."""
        lx, ly = self.period
        x = dr.clip(p.x - lx * dr.floor(p.x * (1.0 / lx)), 0.0, lx)
        y = dr.clip(p.y - ly * dr.floor(p.y * (1.0 / ly)), 0.0, ly)
        return mi.Point3f(x, y, p.z)

    def advance(self, o, d, t_end, hit, n_hit):
        """End point of a segment, pushed off the surface it hit (to the side ``d`` goes), wrapped."""
        p = o + d * t_end
        side = dr.select(dr.dot(d, n_hit) > 0, 1.0, -1.0)
        p = dr.select(hit, p + n_hit * (side * self.surface_eps), p)
        return self.wrap(p)
