"""The ballistic (unscattered) peak as the instrument sees it, point by point (SPEC.md).

Unscattered light leaves in the straight-through direction s only: a delta carrying the
ballistic transmittance T_b(ω_i). The instrument smears it into

    f_b(ω_o) = T_b · K(δ) / |cos θ_o|,

δ the angle between ω_o and s, K the small-angle convolution of the source disc and the
camera aperture (∫ K dω = 1). The kernel itself is the simulator's instrument model
(:class:`sim.instrument.Instrument`, numpy only), so simulation and fit share one
definition; this module evaluates it on the per-point direction arrays fitters use.
"""

from __future__ import annotations

import numpy as np

from sim.instrument import Instrument

DEFAULT_APERTURE_DEG = Instrument.aperture_deg
DEFAULT_SOURCE_DEG = Instrument.source_radius_deg


def instrument_kernel(outgoing, axis, aperture_deg: float = DEFAULT_APERTURE_DEG,
                      source_deg: float = DEFAULT_SOURCE_DEG) -> np.ndarray:
    """K(δ) in sr⁻¹ for unit ``outgoing`` (n, 3) about unit ``axis`` (n, 3)."""
    cos = np.clip(np.einsum("ij,ij->i", outgoing, axis), -1.0, 1.0)
    return Instrument(aperture_deg=aperture_deg, source_radius_deg=source_deg).kernel(np.arccos(cos))


def ballistic_peak(t_b, incident, outgoing, aperture_deg: float = DEFAULT_APERTURE_DEG,
                   source_deg: float = DEFAULT_SOURCE_DEG) -> np.ndarray:
    """f_b in sr⁻¹: ballistic transmittance ``t_b`` (n,) smeared by the instrument at (incident, outgoing)."""
    kernel = instrument_kernel(outgoing, -np.asarray(incident, dtype=float), aperture_deg, source_deg)
    return np.asarray(t_b, dtype=float) * kernel / np.clip(np.abs(outgoing[:, 2]), 1e-6, None)
