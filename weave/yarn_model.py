"""The ideal (analytic) surface of every yarn of one system: centreline height and section size.

A yarn ``k`` of a system is the set of points whose *vertical section* (the plane of
constant length coordinate ``t``) lies inside the power ellipse of exponent ``n``
(:mod:`weave.section`; ``n = 2``, the default, is the ellipse)

    |(lateral - c_k) / A_k(t)|^n + |(z - Z_k(t)) / B_k(t)|^n <= 1,

with lateral = x, t = y for a warp end and lateral = y, t = x for a pick. ``Z_k(t) =
amplitude * u_k(t)`` is the crimped centreline (:mod:`weave.centerline`); the semi-axes
``A_k, B_k`` come from :mod:`weave.section`.

The sections are *vertical* (a sheared sweep), not perpendicular to the centreline.
By Cavalieri's principle a yarn then keeps the volume per unit tile length of the
uncrimped yarn, and its perpendicular thickness is ``2 B cos(beta)`` where the
centreline climbs at angle ``beta`` (a yarn drawn thinner over its crimp). In exchange
the surface can never fold onto itself however steep the crimp, every vertical plane
across a yarn meets it in exactly one section, and the implicit description above is
exact: it is what the overlap check and the tessellation error estimate use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from weave.centerline import CrimpProfile
from weave.section import FLATTENING, SECTION_EXPONENT, RadiusField, semi_axes


@dataclass
class YarnSystem:
    """All yarns of one system (warp or weft).

    Attributes
    ----------
    name : str
        ``"warp"`` (runs along y) or ``"weft"`` (runs along x).
    lateral : (n,) float, mm
        Lateral centre of each yarn (x for warp, y for weft).
    cell_edges : (n + 1,) float, mm
        Edges of the threads' cells across the system (``0 ... `` tile width); a yarn
        never leaves its cell.
    length : float, mm
        Tile length along the yarns (Ly for warp, Lx for weft).
    thickness : (n,) float, mm
        Nominal diameter of each yarn.
    half_room : (n,) float, mm
        Largest lateral semi-axis its neighbours allow.
    flatten : bool
        Flattened (True) or round (False) sections.
    flattening : float, >= 1
        Width-to-height ratio of a free span (:data:`weave.section.FLATTENING`; used when flattened).
    section_exponent : float, >= 2
        Power-ellipse exponent of the sections (:data:`weave.section.SECTION_EXPONENT`: 2 = ellipse).
    profile : CrimpProfile
        Crimp shape along each yarn.
    amplitude : float, mm
        Height of the centreline over (``u = +1``) or under (``u = -1``) a crossing.
    radius : RadiusField or None
        Unevenness along each yarn; None for even yarns.
    """

    name: str
    lateral: np.ndarray
    cell_edges: np.ndarray
    length: float
    thickness: np.ndarray
    half_room: np.ndarray
    flatten: bool
    profile: CrimpProfile
    amplitude: float = 0.0
    radius: RadiusField | None = None
    flattening: float = FLATTENING
    section_exponent: float = SECTION_EXPONENT

    @property
    def count(self) -> int:
        return len(self.lateral)

    def radius_factor(self, yarn, t) -> np.ndarray:
        """Local radius factor ``r`` (1 for even yarns)."""
        if self.radius is None:
            return np.ones(np.shape(t))
        return self.radius.evaluate(yarn, t)

    def sections(self, yarn, t):
        """Crimp shape ``u``, its slope (1/mm), and semi-axes ``a, b`` (mm) at (yarn, t), all (m,)."""
        yarn = np.asarray(yarn)
        u, du = self.profile.evaluate(yarn, t)
        a, b = semi_axes(self.thickness[yarn], self.radius_factor(yarn, t), self.half_room[yarn], self.flatten,
                         self.profile.contact(t), self.flattening, self.section_exponent)
        return u, du, a, b

    def evaluate(self, yarn, t):
        """Centreline and vertical-section semi-axes of yarns ``yarn`` at ``t``.

        Parameters
        ----------
        yarn : (m,) int
        t : (m,) float, mm

        Returns
        -------
        z, dz_dt, a, b : (m,) float
            Centre height (mm), its slope, lateral and vertical semi-axes (mm).
        """
        u, du, a, b = self.sections(yarn, t)
        z = self.amplitude * u
        dz = self.amplitude * du
        return z, dz, a, b

    def max_half_width(self) -> np.ndarray:
        """Per-yarn upper bound of the lateral semi-axis ``A`` over the whole yarn, mm (full contact)."""
        r = np.ones(self.count) if self.radius is None else self.radius.maximum()
        a, _ = semi_axes(self.thickness, r, self.half_room, self.flatten, contact=1.0, flattening=self.flattening,
                          exponent=self.section_exponent)
        return a

    def max_half_height(self) -> np.ndarray:
        """Per-yarn upper bound of the vertical semi-axis ``B`` over the whole yarn, mm."""
        r = np.ones(self.count) if self.radius is None else self.radius.maximum()
        # Flattened, b = radius^2 / a grows with r (a grows more slowly than r) and is largest
        # where the yarn is free (contact 0, the narrowest section).
        _, b = semi_axes(self.thickness, r, self.half_room, self.flatten, contact=0.0, flattening=self.flattening,
                          exponent=self.section_exponent)
        return b
