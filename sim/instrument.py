r"""The instrument model: how a gonioreflectometer sees the ballistic delta, and its exposure.

Light that crosses the cloth without a collision leaves in exactly the straight-through
direction s: its BSSTDF is the delta :math:`T_b\,\delta(\omega_o - s)/|\cos(\mathrm{polar}_o)|`,
polar_o the camera's polar angle from the normal (so that its projected integral is the
ballistic transmittance :math:`T_b`). A real instrument sees it as a finite peak because

* the source is a uniform disc of angular radius β (the incident radiance is spread
  uniformly over that cone around the nominal light direction), and
* the camera averages radiance uniformly over its aperture, a cone of half-angle α
  around its nominal direction.

The peak is therefore :math:`T_b\,K(\psi)/|\cos(\mathrm{polar}_o)|`, ψ the angle between the
camera direction and s, with K the convolution of the two normalised uniform discs. In
the small-angle (flat) approximation

.. math::

    K(\psi) = \frac{A(\psi; \alpha, \beta)}{\pi\alpha^2\,\pi\beta^2}\ \mathrm{sr}^{-1},

where A is the overlap area of two discs of radii α and β whose centres are ψ apart
(the lens formula; :math:`A = \pi\min(\alpha,\beta)^2` for :math:`\psi \le |\alpha-\beta|`,
0 for :math:`\psi \ge \alpha+\beta`). Since :math:`\int A\,d^2\psi = \pi\alpha^2\,\pi\beta^2`,
:math:`\int K\,d\omega = 1`; on the sphere the error of the flat approximation is
:math:`O((\alpha+\beta)^2)`, about 1e-4 for the default 1° + 1°. When one radius is 0, K is
the uniform disc of the other. The scattered part is smooth on the scale of a degree
and is reported unsmeared.

Exposure emulation (:class:`Exposure`): a single exposure records values between a
saturation level and a floor ``dynamic_range_db`` below it (20·log10 of the ratio, the
camera convention: 48 dB is a factor of about 251). Values above saturation read as the
saturation level and are flagged ``clipped`` (the true value is at least the reading,
a censored point); values below the floor read as the floor and are flagged
``below_floor`` (the true value is at most the reading). By default the exposure is
metered on the scattered light: the saturation level is the sweep's peak scattered
value, so that the straight-through peak saturates as in the paper's Fig. 5.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from weave.errors import InputError


@dataclass(frozen=True)
class Exposure:
    """A single exposure of the camera.

    Parameters
    ----------
    dynamic_range_db : float, > 0
        Saturation level over floor, ``20 log10(saturation / floor)``.
    saturation : float or None, sr^-1
        Saturation level; None meters it on the sweep's peak scattered value.
    """

    dynamic_range_db: float
    saturation: float | None = None

    def __post_init__(self):
        if not (np.isfinite(self.dynamic_range_db) and self.dynamic_range_db > 0):
            raise InputError(f"the dynamic range must be a positive number of dB, not {self.dynamic_range_db!r}",
                             section="--dynamic-range-db")
        if self.saturation is not None and not (np.isfinite(self.saturation) and self.saturation > 0):
            raise InputError(f"the saturation level must be a positive number of sr^-1, not {self.saturation!r}",
                             section="exposure")

    def apply(self, total: np.ndarray, scattered: np.ndarray):
        """Read ``total`` through this exposure.

        Parameters
        ----------
        total : (n,) float, sr^-1
            What the instrument would see with unlimited range.
        scattered : (n,) float, sr^-1
            The scattered part (meters the exposure when ``saturation`` is None).

        Returns
        -------
        reading : (n,) float, sr^-1
        clipped : (n,) bool
            Saturated: the true value is at least ``reading``.
        below_floor : (n,) bool
            Under the floor: the true value is at most ``reading``.
        saturation : float, sr^-1
            The saturation level used.
        """
        total = np.asarray(total, dtype=float)
        saturation = self.saturation if self.saturation is not None else float(np.max(scattered))
        if not saturation > 0:  # nothing scattered to meter on: no exposure can be set
            raise InputError("cannot meter the exposure on a sweep without scattered light; give a saturation level",
                             section="--dynamic-range-db")
        floor = saturation * 10.0 ** (-self.dynamic_range_db / 20.0)
        clipped = total > saturation
        below_floor = total < floor
        return np.clip(total, floor, saturation), clipped, below_floor, saturation


@dataclass(frozen=True)
class Instrument:
    """Camera aperture, source size and (optionally) exposure of the virtual instrument.

    Parameters
    ----------
    aperture_deg : float, default 1.0
        Camera aperture half-angle α, degrees.
    source_radius_deg : float, default 1.0
        Angular radius β of the light source, degrees. α + β must be positive.
    exposure : Exposure or None, default None
        None: unlimited dynamic range (no clipping).
    """

    aperture_deg: float = 1.0
    source_radius_deg: float = 1.0
    exposure: Exposure | None = None

    def __post_init__(self):
        for name, option in (("aperture_deg", "--aperture-deg"), ("source_radius_deg", "--source-radius-deg")):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value < 30):
                raise InputError(f"{name} must lie in [0, 30) degrees, not {value!r}", section=option)
        if self.aperture_deg + self.source_radius_deg <= 0:
            raise InputError("the camera aperture and the source radius cannot both be 0: the ballistic peak "
                             "would stay a delta", section="--aperture-deg/--source-radius-deg")

    def kernel(self, psi_rad) -> np.ndarray:
        """The peak's angular kernel K(ψ), sr^-1 (module docstring); ∫ K dω = 1.

        Parameters
        ----------
        psi_rad : array of float, radians
            Angle between the camera direction and the straight-through direction.
        """
        psi = np.abs(np.asarray(psi_rad, dtype=float))
        a, b = np.radians(self.aperture_deg), np.radians(self.source_radius_deg)
        if min(a, b) == 0:  # a point source or a pinhole camera: the other disc's uniform density
            r = max(a, b)
            return np.where(psi <= r, 1.0 / (np.pi * r**2), 0.0)
        return disc_overlap_area(psi, a, b) / ((np.pi * a**2) * (np.pi * b**2))

    def ballistic_peak(self, t_ballistic, light_dirs, camera_dirs) -> np.ndarray:
        """The instrument's view of the ballistic delta on a grid of light and camera directions, sr^-1.

        Parameters
        ----------
        t_ballistic : (L,) float
            Ballistic transmittance T_b per light direction.
        light_dirs : (L, 3) float
            Unit vectors towards the lights (front).
        camera_dirs : (C, 3) float
            Unit vectors towards the cameras; only back-side ones (z < 0) see the peak.

        Returns
        -------
        (L, C) float, sr^-1 : :math:`T_b K(\\psi)/|\\cos(\\mathrm{polar}_o)|`, 0 on the front side.
        """
        s = -np.asarray(light_dirs, dtype=float)  # straight-through directions (docs/formats.md)
        cams = np.asarray(camera_dirs, dtype=float)
        return self._peak(np.asarray(t_ballistic, dtype=float)[:, None], s @ cams.T, cams[None, :, 2])

    def ballistic_peak_at(self, t_ballistic, incident, outgoing) -> np.ndarray:
        """:meth:`ballistic_peak` point by point: (n,) sr^-1 for T_b (n,) at direction pairs.

        Parameters
        ----------
        t_ballistic : (n,) float
        incident : (n, 3) float
            Unit vectors towards the light (front).
        outgoing : (n, 3) float
            Unit vectors towards the camera; only back-side ones (z < 0) see the peak.
        """
        s = -np.asarray(incident, dtype=float)
        out = np.asarray(outgoing, dtype=float)
        return self._peak(np.asarray(t_ballistic, dtype=float), np.einsum("ij,ij->i", s, out), out[:, 2])

    def _peak(self, t_ballistic, cos_psi, camera_z) -> np.ndarray:
        """T_b K(ψ) / |cos(polar_o)| on the back side (camera_z < 0), 0 on the front; broadcasting."""
        psi = np.arccos(np.clip(cos_psi, -1.0, 1.0))
        back = camera_z < 0
        cos_o = np.where(back, np.abs(camera_z), 1.0)
        return t_ballistic * self.kernel(psi) * (back / cos_o)

    def to_dict(self) -> dict:
        """JSON-ready description (for sidecar files)."""
        out = asdict(self)
        out["kernel"] = "uniform source disc convolved with uniform camera aperture (small-angle)"
        return out


def disc_overlap_area(d, r1: float, r2: float) -> np.ndarray:
    """Area of the intersection of two discs of radii r1, r2 (> 0) whose centres are d apart.

    Vectorised over ``d`` (same units as the radii).
    """
    d = np.abs(np.asarray(d, dtype=float))
    lo, hi = min(r1, r2), max(r1, r2)
    area = np.zeros_like(d)
    area[d <= hi - lo] = np.pi * lo**2  # the smaller disc lies inside the larger
    lens = (d > hi - lo) & (d < hi + lo)
    dl = d[lens]
    # circular-segment (lens) formula, cosines clipped against rounding at the ends
    c1 = np.clip((dl**2 + r1**2 - r2**2) / (2 * dl * r1), -1.0, 1.0)
    c2 = np.clip((dl**2 + r2**2 - r1**2) / (2 * dl * r2), -1.0, 1.0)
    tri = (-dl + r1 + r2) * (dl + r1 - r2) * (dl - r1 + r2) * (dl + r1 + r2)
    area[lens] = r1**2 * np.arccos(c1) + r2**2 * np.arccos(c2) - 0.5 * np.sqrt(np.maximum(tri, 0.0))
    return area
