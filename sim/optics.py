"""Optical properties of a yarn: a homogeneous participating medium.

Each yarn is a homogeneous medium with extinction coefficient σ_t (1/mm),
single-scattering albedo (scattering / extinction) and a Henyey–Greenstein phase
function of asymmetry g. Yarn boundaries are *index-matched*: the refractive index
inside equals the surrounding air (n = 1), so a ray crosses a yarn surface without
refraction or Fresnel reflection; only the medium it travels through changes.
Gaps between yarns are empty (σ_t = 0) unless the cloth has *fuzz* (:class:`Fuzz`): loose
fibres (hairiness) that fill the space between the yarns with a dilute medium and reach a given
height beyond the yarns' envelope on each face.
"""

from __future__ import annotations

import dataclasses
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


@dataclass(frozen=True)
class Fuzz:
    """The cloth's fibre fuzz: one homogeneous medium in the space between the yarns and in a
    layer of ``height_mm`` over each face (the tracer scene's z range grows by it on both sides).

    Real yarns shed loose and protruding fibres; seen from a distance they are a haze around the
    yarns. It scatters light that would pass a gap straight (so it lowers the openness), and it
    lifts the light that leaves at grazing angles, where a layer's optical depth along the path
    is ``tau / cos``. Fibre fuzz of this kind is what cloth-appearance models add around their
    yarn cores (the "fly-away" fibres of fibre-level cloth models). The tracer (:mod:`sim.tracer`)
    and what it feeds (sweeps, Klems exports, calibrations) see it; the Mitsuba yarn-level renders of
    :mod:`render.yarn_level` draw the bare yarns.

    Parameters
    ----------
    sigma_t_per_mm : float
        Extinction coefficient, 1/mm, finite and >= 0 (0: no fuzz; the height is then ignored).
    height_mm : float
        Height of the layer beyond the yarns on each face, mm, finite and >= 0.
    albedo : float
        Single-scattering albedo in [0, 1].
    g : float
        Henyey–Greenstein asymmetry in (-1, 1).
    """

    sigma_t_per_mm: float = 0.0
    height_mm: float = 0.0
    albedo: float = 0.9
    g: float = 0.0

    def __post_init__(self):
        YarnOptics(self.sigma_t_per_mm, self.albedo, self.g)  # the same checks as a yarn's medium
        if not (math.isfinite(self.height_mm) and self.height_mm >= 0.0):
            raise InputError(f"fuzz height must be finite and >= 0 (mm), got {self.height_mm!r}", section="optics")

    @property
    def present(self) -> bool:
        """Whether there is any fuzz (σ_t > 0)."""
        return self.sigma_t_per_mm > 0.0


def fuzz_from_settings(config) -> Fuzz | None:
    """The :class:`Fuzz` of :class:`weave.private_settings.WeaveSimSettings`, or None where it has none."""
    fuzz = Fuzz(**dataclasses.asdict(config.fuzz))
    return fuzz if fuzz.present else None


def optics_from_settings(config) -> dict:
    """``{"warp": YarnOptics, "weft": YarnOptics}`` from :class:`weave.private_settings.WeaveSimSettings`."""
    return {system: YarnOptics(getattr(config, system).sigma_t_per_mm, getattr(config, system).albedo,
                               getattr(config, system).g) for system in ("warp", "weft")}
