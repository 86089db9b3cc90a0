"""The gaps along the straight-through valley: for each optical depth of the yarns, the gaps that fit the
straight-through points with the light the yarns themselves pass unscattered.

The straight-through points fix the unscattered transmittance T_b(θ) = (open fraction)(θ) + (yarn
fraction)(θ) · e^(−τ · path(θ)), and that alone does not separate the gaps from the yarns' optical depth τ:
thinner, more opaque yarns and thicker, more transparent ones give the same T_b at every incidence to within
the noise (the plain sample with covers 0.5 / 0.4 and σ_t 10 mm⁻¹: covers 0.36 / 0.46 at σ_t 14.6, or
0.39 / 0.33 at 38, fit its straight-through points as well as the truth). The geometry stage fits the gaps
with opaque yarns, the upper end of that valley; where the yarns pass light the truth lies further down it.
So while the optics are searched with the gaps held (:attr:`CalibrationSettings.hold_geometry`), the gaps
ride the valley: :class:`GapValley` holds, for one gap geometry the geometry stage carried on, the gaps
fitted at :data:`VALLEY_NODES` optical depths spread over the optical depth's box, and gives the gaps at any
optical depth between them. The scattered light and the reflection, which the full loss sees, choose where on
the valley the twin lies.

The stage that builds them: :func:`valley_stage`. The calibration's stages: :mod:`weave_sim.twin.calibrate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: the calibration imports this module
    from weave_sim.twin.calibrate import CalibrationContext

#: Optical depths (unit coordinates of σ_t's box, evenly spaced: log-spaced depths) at which the gaps are fitted.
VALLEY_NODES = 11
#: The valley ends where the straight-through points' log₁₀ RMS exceeds the most opaque node's by this (decades).
VALLEY_END_LOG10 = 0.02
#: BOBYQA's first step at each node, in the unit box: each starts from its neighbour's gaps, a short way off.
VALLEY_STEP = 0.1


@dataclass
class GapValley:
    """The gaps of one gap geometry along the straight-through valley.

    Attributes
    ----------
    depth : int
        Position of σ_t's unit coordinate (the optical depth) among the free parameters.
    gaps : list of int
        Positions of the gap coordinates that ride the valley (the free gap parameters but the
        flattening, which the geometry stage chose per carried geometry: its basins).
    nodes : (K,) float
        The optical depths' unit coordinates, increasing.
    values : (K, len(gaps)) float
        The gaps' unit coordinates fitted at each node.
    geometry : (k,) float
        The carried gap geometry it was fitted from (unit coordinates of every free parameter).
    """

    depth: int
    gaps: list
    nodes: np.ndarray
    values: np.ndarray
    geometry: np.ndarray

    def ride(self, x) -> np.ndarray:
        """``x`` (unit coordinates) with its gaps those of the valley at its optical depth, interpolated
        linearly between the nodes (a copy)."""
        out = np.array(x, dtype=float)
        u = float(np.clip(out[self.depth], self.nodes[0], self.nodes[-1]))
        for j, k in enumerate(self.gaps):
            out[k] = float(np.interp(u, self.nodes, self.values[:, j]))
        return out

    def table(self, coords) -> dict:
        """The valley in physical values (``coords``: the calibration's
        :class:`~weave_sim.twin.parameters.Coordinates`): name -> one value per node, the optical depth, σ_t
        (mm⁻¹) and the riding gap parameters; the report's ``search.valleys``."""
        rows = []
        for u in self.nodes:
            x = np.array(self.geometry, dtype=float)
            x[self.depth] = u
            rows.append(coords.values(self.ride(x)))
        names = [coords.params[k].name for k in self.gaps]
        return {"optical_depth": [float(coords.depth.from_unit(u)) for u in self.nodes],
                **{name: [float(r[name]) for r in rows] for name in ["sigma_t"] + names}}


def valley_stage(ctx: CalibrationContext, geometries: list, geometric: list) -> list:
    """One :class:`GapValley` per gap geometry of ``geometries`` (unit points the geometry stage carried on;
    ``geometric`` the positions of the free gap parameters), or an empty list where σ_t is not free (the
    yarns' optical depth is then the draft's, and nothing moves along the valley).

    At each of :data:`VALLEY_NODES` optical depths, from the most opaque down, BOBYQA fits the gaps to the
    straight-through points (the geometry loss with the yarns' own transmittance: ``through_yarns``),
    starting from the gaps of the node above (the first from the carried geometry's own, fitted with opaque
    yarns). The valley ends above the first depth where the gaps can no longer fit those points, their
    log₁₀ RMS more than :data:`VALLEY_END_LOG10` above the most opaque node's (yarns so clear that no gaps
    keep the straight-through low enough); below it the gaps stay the last node's. The flattening stays at
    each geometry's value. Deterministic, as the geometry stage is; its evaluations are logged as the
    stage ``valley``.
    """
    depth = next(iter(ctx.indices(("sigma_t",))), None)
    if depth is None or not geometric:
        return []
    gaps = [k for k in geometric if k not in ctx.indices(("flattening",))]
    if not gaps:
        return []
    stage = ctx.new_stage("valley", 0)
    per_node = max(4 * len(gaps) + 4, int(ctx.settings.geometry_evaluations) // (2 * VALLEY_NODES))
    nodes = np.linspace(0.0, 1.0, VALLEY_NODES)
    valleys = []
    for geometry in geometries:
        x = np.array(geometry, dtype=float)
        fitted, top = [], None
        for u in nodes[::-1]:
            x[depth] = u
            run, x = ctx.search(stage, x, gaps, per_node, VALLEY_STEP, geometry=True, through_yarns=True)
            rms = math.sqrt(2.0 * run.loss)
            top = rms if top is None else top
            if rms > top + VALLEY_END_LOG10:
                break
            fitted.append((u, x[gaps]))
        fitted.reverse()
        valleys.append(GapValley(depth, gaps, np.array([u for u, _ in fitted]), np.array([g for _, g in fitted]),
                                 np.array(geometry, dtype=float)))
    stage.stopped = (f"gaps fitted at {', '.join(str(v.nodes.size) for v in valleys)} of {VALLEY_NODES} optical "
                     f"depths, from the most opaque down, for the {len(geometries)} gap "
                     f"geometr{'y' if len(geometries) == 1 else 'ies'} carried on")
    return valleys
