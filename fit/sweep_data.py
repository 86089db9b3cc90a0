"""Sweep data as the fitters see it: directions as unit vectors, values in sr^-1.

Every source (simulated sweep CSV, measured CSV, Klems BSDF XML) is turned into a
:class:`SweepData`; models evaluate on its direction arrays, never on file angles.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from sim.sweepfile import BallisticTable


@dataclass
class SweepData:
    """One side (T or R) of a sweep.

    Attributes
    ----------
    incident : (n, 3) float
        Unit vectors from the sample towards the light (front hemisphere, z > 0).
    outgoing : (n, 3) float
        Unit vectors from the sample towards the camera (z < 0 for transmission).
    value : (n,) float, sr^-1
        The BSSTDF (or BSDF) the instrument saw.
    stderr : (n,) float or None, sr^-1
        Standard errors (Monte Carlo), None when the data carry none.
    clipped : (n,) bool
        Saturated points: the true value is at least ``value`` (censored).
    below_floor : (n,) bool or None
        Points read at the exposure's floor: the true value is at most ``value`` (censored
        from above); None when the source has no such flag.
    side : str
        ``"T"`` or ``"R"``.
    light_elevation_deg, light_azimuth_deg, camera_elevation_deg, camera_azimuth_deg : (n,) float
        The file's angles (docs/formats.md), kept for tables and figures.
    outgoing_quadrature, quadrature_weights : (n, q, 3), (n, q) float or None
        For patch-averaged data (Klems): directions and weights (summing to 1 per row)
        over which a model must be averaged to compare with ``value``.
    incident_quadrature, incident_weights : (n, p, 3), (n, p) float or None
        The same over the incident patch.
    ballistic : sim.sweepfile.BallisticTable or None
        Ballistic transmittance T_b per light direction and the instrument that smeared its
        peak, when the source carries them (a simulated sweep's sidecar).
    source : str
        The file it came from.
    meta : dict
        Anything else the reader learned (sidecar JSON, XML header).
    """

    incident: np.ndarray
    outgoing: np.ndarray
    value: np.ndarray
    stderr: np.ndarray | None
    clipped: np.ndarray
    side: str
    light_elevation_deg: np.ndarray
    light_azimuth_deg: np.ndarray
    camera_elevation_deg: np.ndarray
    camera_azimuth_deg: np.ndarray
    outgoing_quadrature: np.ndarray | None = None
    quadrature_weights: np.ndarray | None = None
    incident_quadrature: np.ndarray | None = None
    incident_weights: np.ndarray | None = None
    ballistic: BallisticTable | None = None
    source: str = ""
    below_floor: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.value)

    def subset(self, keep) -> "SweepData":
        """The points where ``keep`` ((n,) bool) is True; per-point arrays sliced, the rest shared."""
        keep = np.asarray(keep, dtype=bool)
        n = len(self)
        sliced = {f.name: getattr(self, f.name)[keep] for f in fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray) and len(getattr(self, f.name)) == n}
        return replace(self, **sliced)
