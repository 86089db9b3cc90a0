"""One ray segment in the periodic tile, and wrapping points into the central tile.

A segment starts at a point inside the central tile ``[0, Lx] × [0, Ly]`` and ends at
the first of: a yarn surface, the escape planes just outside the cloth
(``z_range`` widened by a small margin; with fuzz, whose layers already keep the yarns off them,
by a few ulps only) or the edge of the replicated region of
:class:`sim.scene.TracerScene` (with one tile, the default, the tile's own edges). End
points are wrapped back into the central tile by modulo, which keeps every lateral
coordinate in [0, L] (no signed distances that could turn into a negative optical depth),
and pushed a few float32 ulps off the surface they hit, to the side the ray goes; with one
tile, an end point on an edge it leaves through is put on the opposite edge exactly (the
modulo alone maps x = Lx to 0, where a ray going -x would end at once, for ever).

Medium tracking: the segment's medium is the carried state, except when it ends on
a face that it *leaves*: that face names the medium authoritatively, which repairs
the state after an entry missed through a crack between triangles. A face that it
enters sets the state for the next segment. Yarn surfaces may touch along lines or
points, but must not *share faces*: of two coincident faces the ray tracer reports
one, and the transition through the other is lost (a test stand-in with yarns 1 µm
apart behaves as a closed slab; the geometry of :mod:`weave.geometry` keeps yarns
apart by its clearance).

Float32 resolution: the push off a surface is 32 ulps of the largest lateral coordinate
of the replicated region (or of |z| where that is larger), so a photon entering a yarn
starts that far inside it. The free path 1/σ_t must be long against it:
:meth:`PeriodicGeometry.check_free_paths` (called by :func:`sim.tracer.trace`) refuses σ_t above
:meth:`PeriodicGeometry.max_sigma_t`, where the skipped optical depth would exceed
:data:`MAX_SKIPPED_DEPTH`, and warns above :data:`WARN_SKIPPED_DEPTH`. Large repeats have
large coordinates and so a lower limit (about 120/mm for a 110 mm × 80 mm repeat, 2.2/mm
for a 6 m one); the homogeneous slab of
:mod:`sim.slab` keeps σ_t <= 1/mm and puts its optical depth in its thickness instead.
"""

from __future__ import annotations

from sim.variant import prepare_llvm

prepare_llvm()  # before Dr.Jit loads: it must pick libLLVM >= 16

import drjit as dr
import mitsuba as mi
import numpy as np

from sim.optics import crimped_axis, helix_axis
from sim.sggx import fibre_matrix, sigma_t

#: Largest optical depth a photon may skip where it enters a yarn (σ_t × the surface offset):
#: above it :meth:`PeriodicGeometry.check_free_paths` refuses the media, above
#: :data:`WARN_SKIPPED_DEPTH` it warns. Measured on a semi-infinite slab (albedo 0.999, g 0.9,
#: 100 000 photons, against adding–doubling) with the skip set by σ_t in a 1 mm slab: skips of
#: 0.009 / 0.03 / 0.09 lowered R by 0.004 / 0.009 / 0.018 (± 0.0006) at 89.9° incidence and by
#: at most 0.002 at 0° and 60°. So 0.1 bounds the bias near 2 % at grazing entry (a default
#: sweep's error) and well below it at moderate angles.
MAX_SKIPPED_DEPTH = 0.1
#: Skipped optical depth above which the media are traced with a warning (bias near 1 % at grazing entry).
WARN_SKIPPED_DEPTH = 0.03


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
        self.period = (lx, ly)
        self.single = half == 0
        if self.single:
            # One tile: segments end on its edges, where advance() moves the end point to the
            # opposite edge exactly (a modulo could leave it on the edge it leaves through)
            self.lo, self.hi = (0.0, 0.0), (lx, ly)
            self.edge_snap = tuple(4 * float(np.finfo(np.float32).eps) * v for v in (lx, ly))
        else:
            lateral_margin = 1e-4 * min(lx, ly)
            self.lo = (-half * lx + lateral_margin, -half * ly + lateral_margin)
            self.hi = ((half + 1) * lx - lateral_margin, (half + 1) * ly - lateral_margin)
        eps32 = float(np.finfo(np.float32).eps)
        # Escape planes just outside the cloth: a margin on the scale of the tile (capped by its
        # lateral size, so that a very thick slab does not put them far above its surface, where
        # grazing escapes would wrap for ever), and at least a few ulps of the coordinate there.
        z_margin = 1e-4 * max(min(z1 - z0, max(lx, ly)), min(lx, ly))
        if getattr(scene, "fuzz", None) is not None:
            # the z range already ends a fuzz layer beyond the yarns, and the margin would be fuzz too
            # (its optical depth added to every path): only the ulps
            z_margin = 0.0
        self.z_bot = z0 - max(z_margin, 64 * eps32 * abs(z0))
        self.z_top = z1 + max(z_margin, 64 * eps32 * abs(z1))
        extent = max(abs(self.lo[0]), abs(self.lo[1]), self.hi[0], self.hi[1], 1.0)
        self.extent = extent
        # Offset off a surface: a few float32 ulps at the largest lateral coordinate; :meth:`advance`
        # raises it to a few ulps of |z| where that is larger (deep in a thick slab), so that near
        # z = 0 the offset stays small however thick the cloth is.
        self.surface_eps = float(32 * eps32 * extent)
        self._z_eps = 32 * eps32
        self.empty = scene.empty
        # the coating's film index and gloss (sim.optics.Coating), None where the yarn surfaces are
        # index-matched: the kernels reflect rays and weight shadow rays only where they are set
        coating = getattr(scene, "coating", None)
        self.coating_index = None if coating is None else float(coating.index)
        self.coating_gloss = None if coating is None else float(coating.gloss)
        # the yarns' rough dielectric surface (sim.optics.Surface), None where there is none: the kernels
        # scatter at every yarn boundary and stop shadow rays there only where they are set
        surface = getattr(scene, "surface", None)
        self.surface_index = None if surface is None else float(surface.index)
        # the values as the kernels take them: opaque (kernel inputs, not literals compiled into the code), so
        # that fabrics differing only in them (a calibration's evaluations) run one compiled kernel
        self.coating_kernel = None if coating is None else tuple(
            dr.opaque(mi.Float, v) for v in (self.coating_index, self.coating_gloss))
        self.surface_kernel = None if surface is None else tuple(
            dr.opaque(mi.Float, float(v)) for v in (surface.index, surface.roughness))
        self.sigma_t, self.albedo, self.g = scene.sigma_t, scene.albedo, scene.g
        # per colour channel albedo tables (one channel: the albedo itself; sim.tracer's weights)
        self.albedo_channels = tuple(getattr(scene, "albedo_channels", None) or (scene.albedo,))
        # SGGX fibre media (sim.scene.TracerScene.fibres), None where every medium is HG: the kernels
        # then read σ_t as a plain table and evaluate HG only
        self.fibres = getattr(scene, "fibres", None)
        # SGGX media whose axis follows the crimp (sim.scene.TracerScene.fibre_crimp), None where every
        # fibre axis is fixed: the kernels then draw flights and transmittances in closed form
        self.crimp = getattr(scene, "fibre_crimp", None)
        if self.crimp is not None:
            count, length = (np.asarray(t.numpy(), dtype=float) for t in (self.crimp[3], self.crimp[5]))
            crimped = self.crimp[0].numpy() != 0
            # the quadrature's step along the yarn: the slope table's spacing (quadrature_depth)
            self.quadrature_step = float(np.min((length / count)[crimped]))
        # SGGX media whose fibres wind on helices (sim.scene.TracerScene.fibre_helix, flagged in crimp too),
        # None where there are none: the axis then depends on the point only through s along the yarn
        self.helix = getattr(scene, "fibre_helix", None)
        # per medium the fraction of diffuse flakes (sim.scene.TracerScene.fibre_diffuse), None where every
        # SGGX medium's flakes are specular: the kernels then draw and evaluate the specular lobe only
        self.diffuse = getattr(scene, "fibre_diffuse", None)

    def crimped(self, medium, active):
        """Whether the media ``medium`` are SGGX fibres whose axis varies with the point: it follows the
        crimp, or the fibres wind on helices (only with :attr:`crimp`)."""
        return dr.gather(mi.UInt32, self.crimp[0], medium, active) != 0

    def _samples(self, medium, p, active):
        """Where the points ``p`` (central tile) fall in the yarns' ``medium`` tables along s (the slope's,
        :attr:`sim.scene.TracerScene.fibre_crimp`, and the sections' laid out as it): ``(lerp, warp)``,
        ``lerp(table)`` a table interpolated linearly there, periodic along the yarn, and whether s is y."""
        _, warp, offset, count, _, length = self.crimp
        warp = dr.gather(mi.UInt32, warp, medium, active) != 0
        s = dr.select(warp, p.y, p.x)
        n = dr.gather(mi.UInt32, count, medium, active)
        f = s * dr.rcp(dr.gather(mi.Float, length, medium, active)) * mi.Float(n)
        i = mi.UInt32(dr.clip(dr.floor(f), 0.0, mi.Float(n - 1)))
        frac = dr.clip(f - mi.Float(i), 0.0, 1.0)
        j = dr.select(i + 1 >= n, 0, i + 1)
        start = dr.gather(mi.UInt32, offset, medium, active)
        return (lambda table: dr.lerp(dr.gather(mi.Float, table, start + i, active),
                                      dr.gather(mi.Float, table, start + j, active), frac)), warp

    def slope(self, medium, p, active):
        """The centreline slope dz/ds of the yarns ``medium`` at the points ``p`` (central tile): its
        table (:attr:`sim.scene.TracerScene.fibre_crimp`) interpolated linearly, periodic along the yarn."""
        return self._samples(medium, p, active)[0](self.crimp[4])

    def helix_axis(self, medium, p, active):
        """The fibre axes at the points ``p`` (central tile) of the yarns ``medium`` whose fibres wind on
        helices (:attr:`helix`): :func:`sim.optics.helix_axis` with the point's offset from the centreline
        in its vertical section (the sections' tables interpolated as the slope is, the lateral offset to
        the nearest copy of the centre) and the centreline's tangent, the yarn's direction tilted by the
        slope table (zeros where the axis does not follow the crimp)."""
        h = self.helix
        lerp, warp = self._samples(medium, p, active)
        lx, ly = self.period
        lateral = dr.select(warp, p.x, p.y)
        width = dr.select(warp, lx, ly)  # the tile's period across the yarn
        offset = lateral - lerp(h.centre)
        offset -= width * dr.round(offset * dr.rcp(width))
        a, b = lerp(h.half_width), lerp(h.half_height)
        one, zero = mi.Float(1.0), mi.Float(0.0)
        along = mi.Vector3f(dr.select(warp, zero, one), dr.select(warp, one, zero), zero)
        tangent = dr.normalize(along + mi.Vector3f(0.0, 0.0, 1.0) * lerp(self.crimp[4]))
        gather = lambda table: dr.gather(mi.Float, table, medium, active)  # noqa: E731
        return helix_axis(tangent, mi.Vector3f(along.y, along.x, 0.0), offset * dr.rcp(a),
                          (p.z - lerp(h.height)) * dr.rcp(b), a, b, gather(h.exponent), gather(h.cos_twist),
                          gather(h.sin_twist))

    def fibre_media(self, medium, active, p=None):
        """``(is_fibre, S)`` of the media ``medium``: whether each is SGGX fibres and its matrix
        S (:func:`sim.sggx.fibre_matrix`; the identity for the others). Only with :attr:`fibres`.
        With :attr:`crimp` and the points ``p``: in a medium that follows the crimp, the axis there
        (:func:`sim.optics.crimped_axis`)."""
        is_fibre, _, roughness = self.fibres
        fibre = dr.gather(mi.UInt32, is_fibre, medium, active) != 0
        S = fibre_matrix(self.fibre_axis(medium, active, p), dr.gather(mi.Float, roughness, medium, active))
        return fibre, S

    def fibre_axis(self, medium, active, p=None):
        """The fibre axes of the media ``medium`` (:attr:`fibres`): the yarn's, or with :attr:`crimp`
        and the points ``p``, in a medium that follows the crimp the axis there (:func:`sim.optics.crimped_axis`),
        in one whose fibres wind on helices (:attr:`helix`) the helix's there (:meth:`helix_axis`)."""
        a = dr.gather(mi.Vector3f, self.fibres[1], medium, active)
        if self.crimp is not None and p is not None:
            crimped = self.crimped(medium, active)
            a = dr.select(crimped, crimped_axis(a, self.slope(medium, p, active & crimped)), a)
            if self.helix is not None:
                helical = active & (dr.gather(mi.UInt32, self.helix.is_helix, medium, active) != 0)
                a = dr.select(helical, self.helix_axis(medium, p, helical), a)
        return a

    def extinction(self, medium, d, active, p=None):
        """σ_t (1/mm) of the media ``medium`` along the unit directions ``d``: the table's, times the
        fibres' projected area σ(d) ≤ 1 in SGGX fibre media (:func:`sim.sggx.sigma_t`). Where the
        axis is fixed (one per yarn) σ_t is constant along a straight segment; where it follows the
        crimp (:attr:`crimp`) it is σ_t at the points ``p``, and the table's σ_t its majorant."""
        sigma = dr.gather(mi.Float, self.sigma_t, medium, active)
        if self.fibres is None:
            return sigma
        fibre, S = self.fibre_media(medium, active, p)
        return dr.select(fibre, sigma_t(sigma, S, d), sigma)

    def majorant(self, medium, active):
        """The table's σ_t of the media ``medium``: ≥ σ_t(ω) in every direction (σ(ω) ≤ 1, :mod:`sim.sggx`)."""
        return dr.gather(mi.Float, self.sigma_t, medium, active)

    @dr.syntax
    def quadrature_depth(self, o, d, t_end, medium, active):
        """∫₀^t_end σ_t(d, o + t d) dt in media whose axis varies with the point, by the composite midpoint rule.

        Where the axis follows the crimp only, σ_t depends on the point only through its position s along
        the yarn, s(t) = s₀ + (d·e) t (e the yarn's direction), so the rule takes m = max(1, ⌈|d·e| t_end / h⌉)
        equal steps, h (:attr:`quadrature_step`) the slope table's spacing along the yarn: the steps are at
        most h long in s. Its error is at most t_end h² max|∂²σ_t/∂s²| / 24 per segment (σ_t's curvature
        along the yarn; where the ramps are resolved by the table, far below the walks' noise).

        Where the fibres wind on helices (:attr:`helix`) σ_t varies across the yarn as well, over its
        semi-axes a and b: m then also reaches ⌈|d·e_lat| t_end / h_a⌉ and ⌈|d_z| t_end / h_b⌉ (e_lat the
        lateral direction, h_a and h_b the smallest a and b along the yarn over
        :data:`sim.scene.HELIX_STEPS_PER_SEMI_AXIS`), so that a step spans at most h along the yarn, h_a
        across it and h_b up it. The step along the ray, k = t_end / m, then has |k d_i| ≤ h_i in each of
        those three directions i, so the rule's error, at most t_end k² max|d²σ_t/dt²| / 24, is at most
        t_end Σ_ij h_i h_j max|∂_i ∂_j σ_t| / 24: σ_t's curvature in the section's normalised coordinates
        over 24 · 16². On a flattened or squarer section the contour's normal turns at the centreline (σ_t
        has a kink there; none on a round one), which adds to the one step across it at most k² times the
        change of σ_t's slope along the ray (tests/test_fibre_helix.py measures the total against a fine
        numpy integral). Deterministic (no random numbers): the exact T_b (:mod:`sim.ballistic`) and the
        shared lights' first-collision densities (:func:`sim.tracer._first_vertex`), which divide by it, use it.
        """
        warp = dr.gather(mi.UInt32, self.crimp[1], medium, active) != 0
        along = dr.abs(dr.select(warp, d.y, d.x))
        steps = along * t_end * (1.0 / self.quadrature_step)
        if self.helix is not None:  # steps across the yarn and up it (0 in media without a helix)
            across = dr.abs(dr.select(warp, d.x, d.y)) * dr.gather(mi.Float, self.helix.across_steps, medium, active)
            up = dr.abs(d.z) * dr.gather(mi.Float, self.helix.up_steps, medium, active)
            steps = dr.maximum(steps, dr.maximum(across, up) * t_end)
        m = dr.select(active, dr.maximum(dr.ceil(steps), 1.0), 0.0)
        step = t_end * dr.rcp(dr.maximum(m, 1.0))
        depth = mi.Float(0.0)
        i = mi.Float(0.0)
        while dr.hint(i < m, label="crimp quadrature"):
            x = self.wrap(o + d * ((i + 0.5) * step))
            depth += self.extinction(medium, d, i < m, x) * step
            i += 1.0
        return depth

    def max_sigma_t(self) -> float:
        """Largest σ_t (1/mm) the walk resolves here: :data:`MAX_SKIPPED_DEPTH` / the surface offset.

        A ray crossing a surface is pushed :attr:`surface_eps` off it (along the normal), so a
        photon entering a yarn skips ``σ_t × surface_eps`` of optical depth; the free path
        1/σ_t must be long against that offset, which grows with the tile's coordinates
        (32 float32 ulps of the replicated region's extent).
        """
        return MAX_SKIPPED_DEPTH / self.surface_eps

    def check_free_paths(self) -> None:
        """Refuse media whose free path float32 cannot resolve at this tile's coordinates.

        Warns (:func:`warnings.warn`) where the skipped optical depth exceeds
        :data:`WARN_SKIPPED_DEPTH`.

        Raises
        ------
        InputError
            A medium with σ_t above :meth:`max_sigma_t`: its walk would skip more than
            :data:`MAX_SKIPPED_DEPTH` of optical depth at every entry (a bias of up to a few
            per cent in R and T) or not move at all; the message gives the largest usable σ_t.
        """
        import warnings

        from weave.errors import InputError

        sigma = np.asarray(self.sigma_t.numpy(), dtype=float)  # the yarns' media, then the gap's (fuzz or 0)
        if not sigma.size or sigma.max() <= 0.0:  # transparent media skip nothing
            return
        k = int(np.argmax(sigma))
        medium = "the fibre fuzz" if k == self.empty else f"the {self.scene.media[k][0]} yarns"
        skip = float(sigma[k]) * self.surface_eps
        why = (f"a ray is pushed {self.surface_eps:.2g} mm off each surface it crosses at these float32 "
               f"coordinates (the tile's copies reach {self.extent:.4g} mm), so each entry into {medium} "
               f"(σ_t = {sigma[k]:.4g}/mm, free path {1 / sigma[k]:.2g} mm) skips {skip:.2g} optical depths")
        if skip > MAX_SKIPPED_DEPTH:
            raise InputError(f"σ_t too large for this tile: {why}, more than {MAX_SKIPPED_DEPTH:g}; the largest "
                             f"usable σ_t here is {self.max_sigma_t():.4g}/mm (--sigma-t; a smaller repeat "
                             "raises it)", section="optics")
        if skip > WARN_SKIPPED_DEPTH:
            warnings.warn(f"{why} (above {WARN_SKIPPED_DEPTH:g}: R and T may be off by about 1 % where light "
                          f"enters yarns at grazing angles; below {WARN_SKIPPED_DEPTH / self.surface_eps:.4g}/mm "
                          "they are not)", stacklevel=2)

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

    def cross(self, p, normal):
        """``p``, a point pushed off a surface to the side of ``normal`` (:meth:`advance`), pushed through it
        to the same offset on the other side, wrapped: where a photon refracted there goes on from."""
        eps = dr.maximum(self.surface_eps, self._z_eps * dr.abs(p.z))
        return self.wrap(p - normal * (2.0 * eps))

    def advance(self, o, d, t_end, hit, n_hit, towards=None):
        """End point of a segment, pushed off the surface it hit (to the side ``towards`` points
        to: by default ``d``; for a ray reflected there, the surface normal on its own side), wrapped."""
        p = o + d * t_end
        side = dr.select(dr.dot(d if towards is None else towards, n_hit) > 0, 1.0, -1.0)
        eps = dr.maximum(self.surface_eps, self._z_eps * dr.abs(p.z))
        p = dr.select(hit, p + n_hit * (side * eps), p)
        p = self.wrap(p)
        if self.single:
            # an end on a tile edge, going out through it: continue from the opposite edge (after
            # the modulo, which maps the edge x = Lx to 0, where a ray going -x would stop at once)
            lx, ly = self.period
            ex, ey = self.edge_snap
            x = dr.select(~hit & (d.x > 0) & (p.x >= lx - ex), 0.0,
                          dr.select(~hit & (d.x < 0) & (p.x <= ex), lx, p.x))
            y = dr.select(~hit & (d.y > 0) & (p.y >= ly - ey), 0.0,
                          dr.select(~hit & (d.y < 0) & (p.y <= ey), ly, p.y))
            p = mi.Point3f(x, y, p.z)
        return p
