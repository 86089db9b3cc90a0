"""Optical properties of a yarn: a homogeneous participating medium.

Each yarn is a homogeneous medium with extinction coefficient σ_t (1/mm),
single-scattering albedo (scattering / extinction) and a Henyey–Greenstein phase
function of asymmetry g. Yarn boundaries are *index-matched*: the refractive index
inside equals the surrounding air (n = 1), so a ray crosses a yarn surface without
refraction or Fresnel reflection; only the medium it travels through changes.
Gaps between yarns are empty (σ_t = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from weave.errors import InputError


@dataclass(frozen=True)
class YarnOptics:
    """The medium inside one yarn.

    Parameters
    ----------
    sigma_t_per_mm : float
        Extinction coefficient σ_t, 1/mm; finite and >= 0 (0 = transparent yarn).
    albedo : float
        Single-scattering albedo in [0, 1].
    g : float
        Henyey–Greenstein asymmetry in the open interval (-1, 1); 0 is isotropic,
        g > 0 scatters forwards.
    """

    sigma_t_per_mm: float
    albedo: float
    g: float

    def __post_init__(self):
        if not (math.isfinite(self.sigma_t_per_mm) and self.sigma_t_per_mm >= 0.0):
            raise InputError(f"sigma_t_per_mm must be finite and >= 0, got {self.sigma_t_per_mm!r}",
                             section="optics")
        if not (0.0 <= self.albedo <= 1.0):
            raise InputError(f"albedo must lie in [0, 1], got {self.albedo!r}", section="optics")
        if not (-1.0 < self.g < 1.0):
            raise InputError(f"g must lie in the open interval (-1, 1), got {self.g!r}", section="optics")


def optics_from_settings(config) -> dict:
    """``{"warp": YarnOptics, "weft": YarnOptics}`` from :class:`weave.private_settings.WeaveSimSettings`."""
    return {system: YarnOptics(getattr(config, system).sigma_t_per_mm, getattr(config, system).albedo,
                               getattr(config, system).g) for system in ("warp", "weft")}
