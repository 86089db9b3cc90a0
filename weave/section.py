"""Yarn cross-sections: size from thickness and spacing, flattening, and unevenness along a yarn.

Cross-section model
-------------------
A yarn of thickness (diameter) ``d`` has a *power-ellipse* (superellipse, Lamé curve)
cross-section ``|x / a|^n + |z / b|^n <= 1`` with lateral semi-axis ``a`` (in the cloth
plane, across the yarn) and vertical semi-axis ``b`` (along z), both scaled by the local
radius factor ``r(t)`` of an uneven yarn. The exponent ``n`` (:data:`SECTION_EXPONENT`,
>= 2) is the section's squareness: 2 is the ellipse, larger values square the section's
shoulders towards a rectangle, as coated and heat-set screen yarns are (the power-ellipse
sections of textile modellers such as TexGen). Its area is ``kappa(n) a b`` with
``kappa(n) = 4 Gamma(1 + 1/n)^2 / Gamma(1 + 2/n)`` (pi for the ellipse, 4 for the
rectangle: :func:`area_factor`). What the shoulders change is how the openness falls
with incidence: a sight-line tilted by theta past an elliptical edge is blocked by a
width that grows as theta^2 at first, past a square edge in proportion to tan(theta).

* round (``flatten=False``): ``a = b = r d / 2`` for the ellipse, shrunk by
  ``sqrt(pi / kappa(n))`` for a squarer section so that the area is the round yarn's;
* flattened (``flatten=True``): a yarn pressed by the crossing system spreads in the
  cloth plane. The section keeps the area of the round yarn, ``kappa(n) a b = pi (r d / 2)^2``,
  with the free aspect ratio ``a / b = F (1 + (FLATTENING_RATIO - 1) w(t))``, where the
  contact weight ``w`` (:meth:`weave.centerline.CrimpProfile.contact`) is 1 on each
  crossing thread and 0 half-way between two: flattest where the yarns press on each
  other, relaxed to the yarn's own aspect ratio ``F`` (its *flattening*, 1 = round, the
  default: a spun yarn; a flat multifilament or tape yarn is several times wider than high)
  where a long free span lets it relax. Where the
  neighbours leave less room than that, the width is limited to
  ``half_room = FILL * min(spacing, pitch to either neighbour) / 2`` by a smooth
  minimum (so the surface stays smooth) and the height grows to keep the area.
  Neighbouring yarns of one system therefore never touch, and a yarn never
  reaches past its own cell, so it is never cut by the tile edges along its length.

Unevenness
----------
``r(t) = max(1 + cv * g(t), R_MIN)``, with ``g`` a zero-mean, unit-variance,
stationary Gaussian process on the circle of circumference ``L`` (the tile length
along the yarn), covariance ``C(dt) = sum_m exp(-(dt + m L)^2 / (2 l^2))`` normalised
(the squared-exponential kernel of correlation length ``l``, wrapped so the yarn stays
exactly periodic over the tile). It is drawn as the Fourier series
``g(t) = sum_k w_k (a_k cos(2 pi k t / L) + b_k sin(2 pi k t / L))`` with standard
normal ``a_k, b_k`` and ``w_k^2`` proportional to the kernel's spectrum
``exp(-(2 pi k l / L)^2 / 2)`` (doubled for ``k > 0``), sampled on a grid of spacing
``<= l / 8`` and interpolated by a periodic cubic spline. Each yarn has its own stream
``numpy.random.default_rng((seed, system, thread))``, so a yarn's unevenness does not
depend on how many other yarns the tile has.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

#: How much wider than high a crossing thread presses a yarn, relative to its free span.
FLATTENING_RATIO = 1.5
#: Width-to-height ratio of a yarn's free span (its own shape, ``F``): 1 = round.
FLATTENING = 1.0
#: Exponent ``n`` of the power-ellipse section (module docstring): 2 = the ellipse.
SECTION_EXPONENT = 2.0
#: Largest exponent a section may have (a rectangle with slightly rounded corners).
MAX_SECTION_EXPONENT = 20.0
#: Fraction of the room between neighbouring centres that a flattened yarn may fill.
FILL = 0.85
#: Exponent of the smooth minimum that limits a flattened yarn's width.
SMOOTH_MIN_POWER = 8.0
#: Smallest radius factor of an uneven yarn (guards against a vanishing section).
R_MIN = 0.2
#: Grid points per correlation length for the radius field.
GRID_PER_CORRELATION_LENGTH = 8
SYSTEM_CODES = {"warp": 0, "weft": 1}


def smooth_min(a, b, power: float = SMOOTH_MIN_POWER):
    """``(a^-p + b^-p)^(-1/p)``: below ``min(a, b)``, within ``2^(-1/p)`` of it, smooth."""
    a = np.asarray(a, dtype=float)
    return (a ** -power + np.asarray(b, dtype=float) ** -power) ** (-1.0 / power)


def area_factor(exponent: float = SECTION_EXPONENT) -> float:
    """``kappa(n)``: a power-ellipse section of semi-axes ``a, b`` has the area ``kappa(n) a b``."""
    if exponent == 2.0:
        return math.pi
    return 4.0 * math.gamma(1.0 + 1.0 / exponent) ** 2 / math.gamma(1.0 + 2.0 / exponent)


def half_height(lateral_fraction, exponent: float = SECTION_EXPONENT) -> np.ndarray:
    """Half-height of the unit section at ``x / a`` (``(1 - |x / a|^n)^(1/n)``; 0 outside ``|x / a| < 1``)."""
    q = np.asarray(lateral_fraction, dtype=float)
    if exponent == 2.0:
        return np.sqrt(np.maximum(1.0 - q * q, 0.0))
    return np.maximum(1.0 - np.abs(q) ** exponent, 0.0) ** (1.0 / exponent)


def outline(phi, exponent: float = SECTION_EXPONENT) -> tuple[np.ndarray, np.ndarray]:
    """Points of the unit section's boundary at polar angles ``phi``: ``rho (cos phi, sin phi)`` with
    ``rho = (|cos phi|^n + |sin phi|^n)^(-1/n)`` (the circle for the ellipse). The polar angle, unlike
    the superellipse's own ``(|cos|^(2/n), |sin|^(2/n))``, moves along the boundary at a bounded,
    smooth speed, so chords between equal steps of it stay close to the curve."""
    c, s = np.cos(phi), np.sin(phi)
    if exponent == 2.0:
        return c, s
    rho = (np.abs(c) ** exponent + np.abs(s) ** exponent) ** (-1.0 / exponent)
    return rho * c, rho * s


def semi_axes(thickness_mm, radius_factor, half_room_mm, flatten: bool,
              contact=1.0, flattening=FLATTENING, exponent=SECTION_EXPONENT) -> tuple[np.ndarray, np.ndarray]:
    """Lateral and vertical semi-axes (mm) of the cross-section (module docstring).

    Parameters
    ----------
    thickness_mm : array, mm
        Nominal yarn diameter ``d``.
    radius_factor : array
        Local radius factor ``r`` (1 for an even yarn).
    half_room_mm : array, mm
        Largest lateral semi-axis the neighbours allow (used when flattened).
    flatten : bool
    contact : array in [0, 1], default 1
        Contact weight (1 = pressed by a crossing thread: the free aspect ratio is
        :data:`FLATTENING_RATIO` times ``flattening``; 0 = free: ``flattening`` unless the room is short).
    flattening : float or array, >= 1, default :data:`FLATTENING`
        The free span's width-to-height ratio ``F`` (used when flattened).
    exponent : float, >= 2, default :data:`SECTION_EXPONENT`
        The power-ellipse exponent ``n`` (2 = ellipse).
    """
    # the semi-axes of the round (a = b) section with the round yarn's area: kappa(n) radius^2 = pi (r d / 2)^2
    radius = np.asarray(radius_factor, dtype=float) * 0.5 * np.asarray(thickness_mm, dtype=float)
    if exponent != 2.0:
        radius = radius * math.sqrt(math.pi / area_factor(exponent))
    if not flatten:
        return radius, radius
    aspect = np.asarray(flattening, dtype=float) * (1.0 + (FLATTENING_RATIO - 1.0) * np.asarray(contact, dtype=float))
    a = smooth_min(radius * np.sqrt(aspect), half_room_mm)
    return a, radius ** 2 / a


@dataclass(frozen=True)
class RadiusField:
    """Periodic radius factors ``r_k(t)`` of the yarns of one system (module docstring).

    Attributes
    ----------
    spline : scipy.interpolate.CubicSpline
        Periodic spline through the grid values, one column per yarn.
    period : float, mm
    """

    spline: CubicSpline
    period: float

    @classmethod
    def draw(cls, n_yarns: int, period: float, cv, correlation_length_mm: float,
             seed: int, system: str) -> "RadiusField":
        """Draw the fields of ``n_yarns`` yarns of ``system`` with per-yarn ``cv`` (array or scalar)."""
        ell = float(correlation_length_mm)
        n_grid = max(32, int(np.ceil(GRID_PER_CORRELATION_LENGTH * period / ell)))
        k = np.arange(n_grid // 2)
        spectrum = np.exp(-0.5 * (2.0 * np.pi * k * ell / period) ** 2)
        weight2 = np.where(k == 0, 1.0, 2.0) * spectrum
        w = np.sqrt(weight2 / weight2.sum())
        cv = np.broadcast_to(np.asarray(cv, dtype=float), (n_yarns,))
        values = np.empty((n_grid + 1, n_yarns))
        for thread in range(n_yarns):  # one independent stream per yarn (see module docstring)
            rng = np.random.default_rng((int(seed), SYSTEM_CODES[system], thread))
            a, b = rng.standard_normal((2, len(k)))
            coeff = np.zeros(n_grid // 2 + 1, dtype=complex)
            coeff[0] = n_grid * w[0] * a[0]
            coeff[1:len(k)] = 0.5 * n_grid * w[1:] * (a[1:] - 1j * b[1:])
            g = np.fft.irfft(coeff, n=n_grid)
            values[:-1, thread] = np.maximum(1.0 + cv[thread] * g, R_MIN)
        values[-1] = values[0]
        grid = np.linspace(0.0, period, n_grid + 1)
        return cls(CubicSpline(grid, values, bc_type="periodic", axis=0), float(period))

    def evaluate(self, yarn, t) -> np.ndarray:
        """Radius factor of yarns ``yarn`` ((m,) int) at positions ``t`` ((m,) float, mm)."""
        sp = self.spline
        t = np.mod(np.asarray(t, dtype=float), self.period)
        i = np.clip(np.searchsorted(sp.x, t, side="right") - 1, 0, len(sp.x) - 2)
        h = t - sp.x[i]
        c = sp.c[:, i, np.asarray(yarn)]  # (4, m): cubic coefficients, highest power first
        return ((c[0] * h + c[1]) * h + c[2]) * h + c[3]

    def maximum(self) -> np.ndarray:
        """Per-yarn upper bound of the radius factor (grid maximum plus spline overshoot margin)."""
        return self.spline(self.spline.x).max(axis=0) * 1.01
