"""The Klems angle basis of LBNL BSDF files: patches, their solid angles and quadrature.

A Klems basis divides a hemisphere into bands of polar angle ϑ (from the surface
normal); band k spans [ϑ_lo, ϑ_hi] and is cut into n_φ equal azimuth sectors, the first
centred on φ = 0, so sector m covers φ ∈ [2π(m − ½)/n_φ, 2π(m + ½)/n_φ] and its centre
is at φ = 2πm/n_φ. Patches are numbered band by band from the normal outwards, and by
increasing φ within a band. The full basis (``LBNL/Klems Full``) has 9 bands and 145
patches:

=========  ====  =====  =====  =====  =====  =====  =====  =====  =====
ϑ centre   0     10     20     30     40     50     60     70     82.5
ϑ bounds   0–5   5–15   15–25  25–35  35–45  45–55  55–65  65–75  75–90
n_φ        1     8      16     20     24     24     24     16     12
=========  ====  =====  =====  =====  =====  =====  =====  =====  =====

Per patch: solid angle Ω = (2π / n_φ)(cos ϑ_lo − cos ϑ_hi) and projected solid angle
Λ = (π / n_φ)(sin² ϑ_hi − sin² ϑ_lo); Σ Λ = π over the hemisphere. A Klems matrix value
is the BSDF averaged over its patches with the projected solid angle as the weight
(that is how ``bsdf2klems`` and WINDOW build them, and how Σ_o f Λ_o gives the
hemispherical transmittance), so :meth:`KlemsBasis.quadrature` places its points on a
midpoint grid that is uniform in (sin² ϑ, φ), where every point carries the same
projected solid angle.

Angles here are the basis's own (ϑ polar, φ azimuth, radians or degrees as named);
the map to the sample frame of docs/formats.md lives in :mod:`fit.klems`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FULL_NAME = "LBNL/Klems Full"
FULL_POLAR_CENTRE_DEG = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 82.5)
FULL_POLAR_BOUNDS_DEG = (0.0, 5.0, 15.0, 25.0, 35.0, 45.0, 55.0, 65.0, 75.0, 90.0)
FULL_N_PHI = (1, 8, 16, 20, 24, 24, 24, 16, 12)


@dataclass(frozen=True)
class KlemsBasis:
    """A Klems-type angle basis.

    Parameters
    ----------
    name : str
        The file's ``AngleBasisName``.
    polar_centre_deg : (b,) float, degrees
        Nominal polar angle of each band (the file's ``Theta``).
    polar_bounds_deg : (b + 1,) float, degrees
        Band edges, 0 first and 90 last.
    n_phi : (b,) int
        Azimuth sectors per band.

    Attributes (per patch, length :attr:`size`)
    ---------------------------------------------
    band, sector : int
        Band index and azimuth sector within it.
    polar_deg, phi_deg : float, degrees
        Patch centre: the band's nominal ϑ and φ = 360 m / n_φ.
    solid_angle, projected_solid_angle : float, sr
    """

    name: str
    polar_centre_deg: tuple[float, ...]
    polar_bounds_deg: tuple[float, ...]
    n_phi: tuple[int, ...]
    band: np.ndarray = field(init=False, repr=False, compare=False)
    sector: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if len(self.polar_bounds_deg) != len(self.polar_centre_deg) + 1 or len(self.n_phi) != len(self.polar_centre_deg):
            raise ValueError("a Klems basis needs one more ϑ bound than bands and one n_φ per band")
        bounds = np.asarray(self.polar_bounds_deg, dtype=float)
        if bounds[0] != 0.0 or bounds[-1] != 90.0 or np.any(np.diff(bounds) <= 0):
            raise ValueError(f"ϑ bounds must rise from 0 to 90 degrees, got {list(bounds)}")
        if min(self.n_phi) < 1 or self.n_phi[0] != 1:
            raise ValueError(f"n_φ must be ≥ 1 with a single polar cap first, got {list(self.n_phi)}")
        counts = np.asarray(self.n_phi)
        band = np.repeat(np.arange(len(counts)), counts)
        sector = np.arange(band.size) - np.repeat(np.cumsum(counts) - counts, counts)
        object.__setattr__(self, "band", band)
        object.__setattr__(self, "sector", sector)

    # -- per-patch geometry -----------------------------------------------------------
    @property
    def size(self) -> int:
        """Number of patches (145 for the full basis)."""
        return int(self.band.size)

    @property
    def polar_deg(self) -> np.ndarray:
        return np.asarray(self.polar_centre_deg, dtype=float)[self.band]

    @property
    def phi_deg(self) -> np.ndarray:
        return 360.0 * self.sector / np.asarray(self.n_phi)[self.band]

    def _edges(self):
        bounds = np.radians(np.asarray(self.polar_bounds_deg, dtype=float))
        return bounds[self.band], bounds[self.band + 1], np.asarray(self.n_phi, dtype=float)[self.band]

    @staticmethod
    def _sin2_grid(lo, hi, t) -> np.ndarray:
        """sin² ϑ at the fractions ``t`` of each band's projected solid angle, which is linear in
        sin² ϑ (Λ ∝ sin² ϑ_hi − sin² ϑ_lo), (bands, len(t))."""
        return np.sin(lo)[:, None] ** 2 + (np.sin(hi) ** 2 - np.sin(lo) ** 2)[:, None] * t[None, :]

    @property
    def solid_angle(self) -> np.ndarray:
        lo, hi, n = self._edges()
        return 2.0 * np.pi / n * (np.cos(lo) - np.cos(hi))

    @property
    def projected_solid_angle(self) -> np.ndarray:
        lo, hi, n = self._edges()
        return np.pi / n * (np.sin(hi) ** 2 - np.sin(lo) ** 2)

    # -- lookup and quadrature --------------------------------------------------------
    def patch_index(self, polar_deg, phi_deg) -> np.ndarray:
        """Patch containing each direction (ϑ from the normal, φ azimuth, degrees), int array.

        ϑ ≥ 90° falls into the last band; φ is taken modulo 360°.
        """
        polar = np.asarray(polar_deg, dtype=float)
        bounds = np.asarray(self.polar_bounds_deg, dtype=float)
        band = np.clip(np.searchsorted(bounds, polar, side="right") - 1, 0, len(self.n_phi) - 1)
        n = np.asarray(self.n_phi)[band]
        sector = np.floor((np.asarray(phi_deg, dtype=float) % 360.0) * n / 360.0 + 0.5).astype(int) % n
        first = np.concatenate([[0], np.cumsum(self.n_phi)[:-1]])
        return first[band] + sector

    def quadrature(self, n_polar: int = 3, n_phi: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points spread evenly in projected solid angle over every patch.

        A midpoint grid of ``n_polar`` × ``n_phi`` cells in (sin² ϑ, φ) per patch: each
        cell carries the same projected solid angle, so the mean over a patch's points
        approximates the projected-solid-angle-weighted patch average, the quantity a
        Klems matrix stores.

        Returns
        -------
        polar, phi : (size, n_polar * n_phi) float, radians
        weights : (size, n_polar * n_phi) float
            Equal, summing to 1 per patch.
        """
        if n_polar < 1 or n_phi < 1:
            raise ValueError("quadrature needs at least one point per axis")
        lo, hi, n = self._edges()
        t = (np.arange(n_polar) + 0.5) / n_polar
        p = (np.arange(n_phi) + 0.5) / n_phi - 0.5
        s2 = self._sin2_grid(lo, hi, t)
        polar = np.arcsin(np.sqrt(s2))
        phi = np.radians(self.phi_deg)[:, None] + 2.0 * np.pi / n[:, None] * p[None, :]
        polar = np.repeat(polar, n_phi, axis=1)
        phi = np.tile(phi, (1, n_polar))
        q = n_polar * n_phi
        return polar, phi, np.full((self.size, q), 1.0 / q)

    def centre_vectors(self) -> np.ndarray:
        """Patch centres as unit vectors (sin ϑ cos φ, sin ϑ sin φ, cos ϑ) in the basis's own frame, (size, 3)."""
        polar, phi = np.radians(self.polar_deg), np.radians(self.phi_deg)
        return np.stack([np.sin(polar) * np.cos(phi), np.sin(polar) * np.sin(phi), np.cos(polar)], axis=-1)

    def peak_quadrature(self, n: int = 9, r_min_deg: float = 0.02,
                        grid: int = 160) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points on rings about each patch centre, for integrands peaked there.

        A lobe much narrower than a patch (the straight-through lobe of an open weave,
        g → 0.999) is missed by :meth:`quadrature`'s even grid. Here node k sits on a
        ring about the centre whose radii grow geometrically from ``r_min_deg`` to the
        patch's farthest corner, one node per ring (azimuths turned by the golden
        angle), weighted by the projected solid angle of ring ∩ patch: analytic,
        π sin²b cos ϑ_c, for a disc of radius b inside the patch, counted on a
        ``grid`` × ``grid`` equal-projected-solid-angle sub-grid beyond.

        Limitations: the outer rings, which the patch boundary cuts, are represented by
        one node each, which may lie just outside the patch; the rule is meant for the
        peaked integrand, where they carry little (a smooth integrand is integrated to
        a few per cent).

        Returns
        -------
        polar, phi : (size, n) float, radians
        weights : (size, n) float
            Summing to 1 per patch.
        """
        if n < 2:
            raise ValueError("peak quadrature needs at least two rings")
        lo, hi, n_phi = self._edges()
        centre = self.centre_vectors()
        polar_c, phi_c = np.radians(self.polar_deg), np.radians(self.phi_deg)
        # sub-grid of equal projected solid angle: angular distance of each cell to the centre
        t = (np.arange(grid) + 0.5) / grid
        s2 = self._sin2_grid(lo, hi, t)
        st, ct = np.sqrt(s2), np.sqrt(1.0 - s2)
        dphi = 2.0 * np.pi / n_phi[:, None] * (t[None, :] - 0.5)
        cos_d = (ct[:, :, None] * centre[:, 2, None, None]
                 + st[:, :, None] * np.sin(polar_c)[:, None, None] * np.cos(dphi)[:, None, :])
        dist = np.arccos(np.clip(cos_d, -1.0, 1.0)).reshape(self.size, -1)
        r_max = dist.max(axis=1) * (1.0 + 1e-9)
        r_min = np.radians(r_min_deg)
        ratio = (r_max / r_min) ** (1.0 / (n - 1))
        bounds = np.concatenate([np.zeros((self.size, 1)), r_min * ratio[:, None] ** np.arange(n)[None, :]], axis=1)
        lam = self.projected_solid_angle
        counted = (dist[:, None, :] < bounds[:, :, None]).mean(axis=2) * lam[:, None]
        analytic = np.pi * np.sin(bounds) ** 2 * centre[:, 2, None]
        inscribed = np.where(n_phi > 1, np.minimum.reduce([polar_c - lo, hi - polar_c,
                                                           np.arcsin(np.sin(polar_c) * np.sin(np.pi / n_phi))]),
                             hi)  # the polar cap is a disc about its centre
        cumulative = np.where(bounds <= inscribed[:, None], analytic, counted)
        cumulative[:, -1] = lam
        weights = np.clip(np.diff(np.maximum.accumulate(cumulative, axis=1), axis=1), 0.0, None)
        weights /= weights.sum(axis=1, keepdims=True)
        radius = np.sqrt(np.maximum(bounds[:, :-1], 0.5 * r_min) * bounds[:, 1:])
        psi = np.arange(n) * np.pi * (3.0 - np.sqrt(5.0))  # golden angle
        e_polar = np.stack([centre[:, 2] * np.cos(phi_c), centre[:, 2] * np.sin(phi_c), -np.sin(polar_c)], -1)
        e_phi = np.cross(centre, e_polar)
        e_polar[0], e_phi[0] = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)  # the polar cap: any tangent frame
        v = (np.cos(radius)[..., None] * centre[:, None, :]
             + np.sin(radius)[..., None] * (np.cos(psi)[None, :, None] * e_polar[:, None, :]
                                            + np.sin(psi)[None, :, None] * e_phi[:, None, :]))
        return np.arccos(np.clip(v[..., 2], -1.0, 1.0)), np.arctan2(v[..., 1], v[..., 0]), weights

FULL = KlemsBasis(FULL_NAME, FULL_POLAR_CENTRE_DEG, FULL_POLAR_BOUNDS_DEG, FULL_N_PHI)
"""The LBNL/Klems Full basis: 145 patches."""
