"""Yarn centrelines: where threads sit in the tile and how they crimp over and under each other.

Frame (docs/formats.md): warp ends run along y and are placed side by side along x; picks run
along x and are stacked along y; the front is +z. Lengths in millimetres.

A yarn is described by its *lateral* position (x for a warp end, y for a pick) and by a
height profile along its *length coordinate* t (y for warp, x for weft),
``z(t) = amplitude * u(t)``, where the dimensionless crimp shape ``u`` is

* ``+1`` over a crossing where the yarn passes over the crossing thread, ``-1`` where
  it passes under, held flat over a *plateau* of half-length ``plateau[j]`` around the
  crossing thread's centre ``centres[j]``;
* between two crossings on opposite sides, a cosine ramp
  ``u = s0 + (s1 - s0) (1 - cos(pi tau)) / 2``, ``tau`` in [0, 1] across the ramp.

The profile is periodic with the tile length and C1 (the tangent is continuous: the
ramp starts and ends with zero slope); its curvature jumps at the ramp ends, which the
tessellation accounts for. An uncrimped yarn is the same with all states equal.

:meth:`CrimpProfile.contact` says how hard a yarn is pressed at ``t``: 1 at the centre of
every crossing thread, falling as ``cos^2`` to 0 half-way to the next one (C1, periodic);
:mod:`weave.section` flattens the yarn by it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Shortest ramp, as a fraction of the distance between the two crossings it joins.
MIN_RAMP_FRACTION = 0.2


def thread_centres(spacing_mm) -> tuple[np.ndarray, float]:
    """Centres of threads laid side by side with the given centre-to-centre spacings.

    Thread ``k`` occupies ``[sum(s[:k]), sum(s[:k+1]))``; its centre is the middle of
    that cell, so the first thread starts at 0 and the tile length is ``sum(s)``.

    Parameters
    ----------
    spacing_mm : (n,) float, mm

    Returns
    -------
    centres : (n,) float, mm
    period : float, mm
    """
    s = np.asarray(spacing_mm, dtype=float)
    edges = np.concatenate([[0.0], np.cumsum(s)])
    return 0.5 * (edges[:-1] + edges[1:]), float(edges[-1])


def neighbour_pitches(centres, period) -> tuple[np.ndarray, np.ndarray]:
    """Distances from each thread centre to the previous and the next one (periodic), mm."""
    c = np.asarray(centres, dtype=float)
    nxt = np.roll(c, -1)
    nxt[-1] += period
    ahead = nxt - c
    return np.roll(ahead, 1), ahead


@dataclass(frozen=True)
class CrimpProfile:
    """Periodic crimp shapes ``u_k(t)`` of all yarns of one system.

    Attributes
    ----------
    states : (n_yarns, n_cross) float
        ``+1`` where yarn ``k`` passes over crossing thread ``j``, ``-1`` under.
    centres : (n_cross,) float, mm
        Positions of the crossing threads along the yarn, increasing, in ``[0, period)``.
    plateau : (n_cross,) float, mm
        Half-length of the flat part of the profile around each crossing.
    period : float, mm
        Tile length along the yarn.
    """

    states: np.ndarray
    centres: np.ndarray
    plateau: np.ndarray
    period: float

    @classmethod
    def build(cls, states, centres, period, plateau_wish) -> "CrimpProfile":
        """Profile with plateaus as close to ``plateau_wish`` (mm, per crossing) as the ramps allow.

        Each plateau is cut so that every ramp keeps at least :data:`MIN_RAMP_FRACTION`
        of the distance between its two crossings.
        """
        centres = np.asarray(centres, dtype=float)
        before, after = neighbour_pitches(centres, period)
        limit = 0.5 * (1.0 - MIN_RAMP_FRACTION) * np.minimum(before, after)
        plateau = np.minimum(np.asarray(plateau_wish, dtype=float), limit)
        return cls(np.asarray(states, dtype=float), centres, plateau, float(period))

    def _interval(self, t):
        """Index (into the crossings extended by one periodic image each side) of the interval holding t."""
        ext = np.concatenate([[self.centres[-1] - self.period], self.centres, [self.centres[0] + self.period]])
        idx = np.clip(np.searchsorted(ext, t, side="right") - 1, 0, len(self.centres))
        return ext, idx

    def contact(self, t) -> np.ndarray:
        """Contact weight in [0, 1] at positions ``t`` (mm): ``cos^2`` of the phase between crossings."""
        t = np.mod(np.asarray(t, dtype=float), self.period)
        ext, idx = self._interval(t)
        tau = (t - ext[idx]) / (ext[idx + 1] - ext[idx])
        return np.cos(np.pi * tau) ** 2

    def evaluate(self, yarn, t) -> tuple[np.ndarray, np.ndarray]:
        """Shape ``u`` and slope ``du/dt`` (1/mm) of yarns ``yarn`` at positions ``t``.

        Parameters
        ----------
        yarn : (m,) int
            Yarn index of each query.
        t : (m,) float, mm
            Position along the yarn (any real number: the profile is periodic).
        """
        yarn = np.asarray(yarn)
        t = np.mod(np.asarray(t, dtype=float), self.period)
        n = len(self.centres)
        # Crossings extended by one periodic image on each side, so that every t in
        # [0, period) lies between ext[idx] and ext[idx + 1].
        ext, idx = self._interval(t)
        plat = np.concatenate([[self.plateau[-1]], self.plateau, [self.plateau[0]]])
        cross = np.array([n - 1, *range(n), 0])  # crossing index of each extended entry
        s0 = self.states[yarn, cross[idx]]
        s1 = self.states[yarn, cross[idx + 1]]
        start = ext[idx] + plat[idx]
        length = ext[idx + 1] - plat[idx + 1] - start
        tau = np.clip((t - start) / length, 0.0, 1.0)
        u = s0 + (s1 - s0) * 0.5 * (1.0 - np.cos(np.pi * tau))
        inside = (tau > 0.0) & (tau < 1.0)
        du = np.where(inside, (s1 - s0) * 0.5 * np.pi * np.sin(np.pi * tau) / length, 0.0)
        return u, du
