"""Parameter-free geometry of (incident, outgoing) direction pairs, computed once per sweep.

A fit evaluates its model hundreds of times on the same directions; everything that does
not depend on the parameters — the straight-through axis s = −ω_i, the lobe frame about
it (:func:`fit.lobes.lobe_frame`) and the outgoing direction's components in that frame,
the cosines — is computed here on first use and kept. For patch-averaged Klems data
(≈ 5·10⁵ node pairs) the lobe frame alone was half of each evaluation's time.

Conventions as in :mod:`fit.models`: ``incident`` (n, 3) unit vectors towards the light,
``outgoing`` (n, 3) towards the camera.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from fit.lobes import lobe_frame
from fit.streaks import axis_normal_length, azimuth_cosine


class DirectionPairs:
    """Cached direction quantities of n (incident, outgoing) pairs.

    Parameters
    ----------
    incident, outgoing : (n, 3) float
        Unit vectors (copied as float arrays; later changes to the inputs are not seen).
    """

    def __init__(self, incident, outgoing):
        self.incident = np.array(incident, dtype=float, ndmin=2)
        self.outgoing = np.array(outgoing, dtype=float, ndmin=2)
        self._frames: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._yarn: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._factors = None  # (incident (p, 3), outgoing (m, 3)) of a product()

    @classmethod
    def product(cls, incident, outgoing) -> "DirectionPairs":
        """Every pair of ``incident`` (p, 3) with ``outgoing`` (m, 3), incident-major (pair k: incident
        k // m, outgoing k % m), as ``DirectionPairs(np.repeat(incident, m, 0), np.tile(outgoing, (p, 1)))``
        with the same numbers, but the lobe frames and the lengths off the yarn axes computed once per
        direction, not per pair (row-wise arithmetic: a row's result does not depend on its neighbours)."""
        incident = np.array(incident, dtype=float, ndmin=2)
        outgoing = np.array(outgoing, dtype=float, ndmin=2)
        pairs = cls(np.repeat(incident, len(outgoing), axis=0), np.tile(outgoing, (len(incident), 1)))
        pairs._factors = (incident, outgoing)
        return pairs

    def _expand(self, per_incident, per_outgoing):
        """Per-direction values (p,) and (m,) of a product() as per-pair ones (n,): repeated, tiled."""
        p, m = len(self._factors[0]), len(self._factors[1])
        return np.repeat(per_incident, m), np.tile(per_outgoing, p)

    def __len__(self) -> int:
        return len(self.outgoing)

    @cached_property
    def straight_through(self) -> np.ndarray:
        """s = −ω_i (n, 3), the unscattered propagation direction."""
        return -self.incident

    @cached_property
    def cos_incident(self) -> np.ndarray:
        """cos ϑ_i (n,) (ϑ_i: the light's polar angle), clipped to [10⁻⁶, 1]."""
        return np.clip(self.incident[:, 2], 1e-6, 1.0)

    @cached_property
    def cos_outgoing(self) -> np.ndarray:
        """|cos ϑ_o| (n,) (ϑ_o: the camera's polar angle), clipped to [10⁻⁶, 1] (grazing cameras stay finite)."""
        return np.clip(np.abs(self.outgoing[:, 2]), 1e-6, 1.0)

    @cached_property
    def log_cos_outgoing(self) -> np.ndarray:
        """ln |cos ϑ_o| (n,) of :attr:`cos_outgoing` (exit masks)."""
        return np.log(self.cos_outgoing)

    def yarn_coordinates(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ω_o[k], s[k], cos(ψ − ψ_s)), each (n,): outgoing and straight-through components
        along the coordinate axis k (0: weft x, 1: warp y) and the cosine of the azimuth
        between them about that axis (:func:`fit.streaks.azimuth_cosine`)."""
        if k not in self._yarn:
            norms = None
            if self._factors is not None:
                incident, outgoing = self._factors
                straight, out = self._expand(axis_normal_length(-incident, k), axis_normal_length(outgoing, k))
                norms = (out, straight)
            self._yarn[k] = (np.ascontiguousarray(self.outgoing[:, k]),
                             np.ascontiguousarray(self.straight_through[:, k]),
                             azimuth_cosine(self.outgoing, self.straight_through, k, norms))
        return self._yarn[k]

    def axis(self, name: str) -> np.ndarray:
        """Lobe axis (n, 3): ``"straight"`` (s = −ω_i) or ``"incident"`` (ω_i)."""
        if name == "straight":
            return self.straight_through
        if name == "incident":
            return self.incident
        raise ValueError(f"unknown lobe axis {name!r}")

    def frame_coordinates(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(a, b, c) = (ω_o·e₁, ω_o·e₂, ω_o·axis), each (n,), in the lobe frame of the named axis."""
        if name not in self._frames:
            axis = self.axis(name)
            if self._factors is None:
                e1, e2 = lobe_frame(axis)
            else:
                incident = self._factors[0]
                e1, e2 = (np.repeat(e, len(self._factors[1]), axis=0)
                          for e in lobe_frame(-incident if name == "straight" else incident))
            out = self.outgoing
            self._frames[name] = (np.einsum("ij,ij->i", out, e1), np.einsum("ij,ij->i", out, e2),
                                  np.einsum("ij,ij->i", out, axis))
        return self._frames[name]
