"""Transmittance along a straight ray from a point in the cloth to outside it.

Exp(−optical depth) along the ray, which crosses yarns and empty gaps and wraps across
tile edges (:mod:`sim.periodic_geometry`), until it leaves through the front or back escape
plane. Used by next-event estimation (shadow rays to each camera) and by the
exact ballistic transmittance. The transmittance is a product of exp(−σ_t × segment length),
each factor in [0, 1], so it lies in [0, 1]. With a coating (:class:`sim.optics.Coating`) each
yarn surface the ray crosses multiplies it by the film's transmission 1 − R(cos) as well: the
straight path is the one that was reflected nowhere. With a dielectric surface
(:class:`sim.optics.Surface`) a ray that reaches a yarn surface carries 0: light crossing it is bent.

Where an SGGX medium's fibre axis follows the crimp (:attr:`sim.scene.TracerScene.fibre_crimp`) or
its fibres wind on helices (:attr:`sim.scene.TracerScene.fibre_helix`, flagged in the crimp's tables),
σ_t(d, x) varies along a segment. With random numbers (``rng``: shadow rays) the segment's factor
is then estimated by ratio tracking: tentative collisions drawn from the majorant σ̄ (the medium's
table σ_t ≥ σ_t(d, x)), each multiplying by 1 − σ_t(d, x)/σ̄, an unbiased estimate in [0, 1]. Without
(the exact T_b, the shared lights' first-collision densities) the optical depth is integrated by
the midpoint quadrature :meth:`sim.periodic_geometry.PeriodicGeometry.quadrature_depth`.
"""

from __future__ import annotations

from sim.variant import prepare_llvm

prepare_llvm()  # before Dr.Jit loads: it must pick libLLVM >= 16

import drjit as dr
import mitsuba as mi
import numpy as np

from sim.optics import film_reflectance

#: Without roulette, rays stop once their transmittance falls below this (optical depth 40):
#: far below any tally's resolution.
TR_CUTOFF = float(np.exp(-40.0))


@dr.syntax
def transmittance(geo, p, d, medium, active, rng=None, roulette_below: float = 0.0, cutoff: float = TR_CUTOFF):
    """Transmittance from ``p`` (in ``medium``) along unit ``d`` to outside the cloth.

    Parameters
    ----------
    geo : sim.periodic_geometry.PeriodicGeometry
    p : Point3f, mm
        Start points in the central tile.
    d : Vector3f
        Unit directions.
    medium : UInt32
        Medium index at ``p``.
    active : Bool
        Lanes to trace.
    rng : mitsuba.PCG32, optional
        In media whose fibre axis follows the crimp: ratio tracking (module docstring; without
        it, the quadrature). With ``roulette_below > 0``: Russian roulette on the ray. Once its
        transmittance falls below ``roulette_below`` it goes on with probability
        ``tr / roulette_below`` carrying ``roulette_below`` (else 0): unbiased, and
        rays deep in the cloth stop early. Without it the result is deterministic.
    roulette_below : float
        Threshold of the roulette (fixed while the kernel is traced).
    cutoff : float
        Without roulette, a ray stops (transmittance 0) once its transmittance falls below
        this (default :data:`TR_CUTOFF`): the result is low by less than ``cutoff``.

    Returns
    -------
    tr : Float
        Transmittance in [0, 1] (0 for inactive lanes); with roulette an unbiased
        estimate of it, in [0, 1] as well.
    segments : UInt32
        Ray segments traced per lane.
    """
    tr = dr.select(mi.Bool(active), mi.Float(1.0), mi.Float(0.0))  # transmittance so far
    segments = mi.UInt32(0)           # ray-scene intersections
    alive = mi.Bool(active)           # still inside the cloth and not yet opaque
    while alive:
        t_end, seg_medium, next_medium, hit, escaped, n_hit = geo.segment(p, d, medium, alive)
        depth = geo.extinction(seg_medium, d, alive) * t_end
        tentative = mi.Bool(False)
        t_next = mi.Float(0.0)
        if dr.hint(geo.crimp is not None and rng is not None, mode="scalar"):
            # ratio tracking where the fibre axis follows the crimp: at each tentative collision of the
            # majorant's, the factor 1 − σ_t(d, x) / majorant, and the ray goes on from there
            crimped = alive & geo.crimped(seg_medium, alive)
            majorant = geo.majorant(seg_medium, crimped)
            u = rng.next_float32(crimped)
            t_next = dr.select(majorant > 0, -dr.log(1.0 - u) * dr.rcp(majorant), dr.inf)
            tentative = crimped & (t_next < t_end)
            x = geo.wrap(p + d * t_next)
            ratio = 1.0 - geo.extinction(seg_medium, d, tentative, x) * dr.rcp(majorant)
            depth = dr.select(crimped, 0.0, depth)
            tr *= dr.select(tentative, dr.maximum(ratio, 0.0), 1.0)
            hit &= ~tentative
            escaped &= ~tentative
        elif dr.hint(geo.crimp is not None, mode="scalar"):
            # deterministic: the optical depth by quadrature (PeriodicGeometry.quadrature_depth)
            crimped = alive & geo.crimped(seg_medium, alive)
            depth = dr.select(crimped, geo.quadrature_depth(p, d, t_end, seg_medium, crimped), depth)
        tr *= dr.exp(-depth)
        if dr.hint(geo.coating_index is not None, mode="scalar"):
            # the straight path crosses the film where it is not reflected
            tr *= dr.select(hit, 1.0 - film_reflectance(dr.abs(dr.dot(d, n_hit)), geo.coating_kernel[0], dr.sqrt),
                            1.0)
        if dr.hint(geo.surface_index is not None, mode="scalar"):
            # a dielectric surface bends the light crossing it: no straight path goes through (the walk
            # carries that light, and its surface events' estimates count it)
            tr = dr.select(hit, 0.0, tr)
            alive &= ~hit
        segments += 1
        p_next = geo.advance(p, d, t_end, hit, n_hit)
        if dr.hint(geo.crimp is not None and rng is not None, mode="scalar"):
            p_next = dr.select(tentative, x, p_next)  # a tentative collision: on from there, in the medium
        p = p_next
        medium = dr.select(tentative, seg_medium, next_medium)
        alive &= ~escaped
        if dr.hint(rng is not None and roulette_below > 0, mode="scalar"):
            # Russian roulette: E[tr] is unchanged, the ray rarely goes deep
            roulette = alive & (tr < roulette_below)
            survive = rng.next_float32(roulette) * roulette_below < tr
            tr = dr.select(roulette, dr.select(survive, roulette_below, 0.0), tr)
            alive &= ~roulette | survive
        else:
            opaque = tr < cutoff
            tr = dr.select(opaque, 0.0, tr)
            alive &= ~opaque
    return tr, segments
