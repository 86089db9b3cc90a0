"""What a model predicts for each point of a sweep: patch averages and the ballistic peak included.

Where a :class:`SweepData` carries quadratures (Klems patches), the prediction for point i
is the weighted average Σ_pq w_ip v_iq f(ω_i^p, ω_o^q) over its incident (p) and outgoing
(q) nodes; otherwise it is f at the point's own directions. Where the data carry a
ballistic transmittance per light direction, its instrument-smeared peak
(:meth:`sim.sweepfile.BallisticTable.peak`, evaluated at the point's directions) is added as a
known offset: the model describes the scattered part only.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fit.sweep_data import SweepData
from fit.direction_pairs import DirectionPairs
from fit.models import Model


@dataclass
class EvaluationPoints:
    """The directions a model is evaluated at for one sweep, and how they combine.

    Attributes
    ----------
    incident, outgoing : (N, 3) float
        Node directions: first k nodes for each averaged point, then one node for each
        point evaluated at its own directions (N = n without quadrature).
    weights : (m, k) float or None
        Averaging weights of the m averaged points (rows sum to 1); None when every point
        is its own single node.
    offset : (n,) float, sr⁻¹
        Known additive part (ballistic peak), zeros when the data carry none.
    averaged : (n,) bool or None
        Which points are averaged over their k nodes (None: all, when ``weights`` is given).
    """

    incident: np.ndarray
    outgoing: np.ndarray
    weights: np.ndarray | None
    offset: np.ndarray
    averaged: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.offset)

    @cached_property
    def geometry(self) -> DirectionPairs:
        """The nodes' parameter-free geometry, computed on first use and kept for every evaluation."""
        return DirectionPairs(self.incident, self.outgoing)


def ballistic_offset(data: SweepData) -> np.ndarray:
    """Instrument-smeared ballistic BSSTDF (n,), sr⁻¹, from ``data.ballistic``; zeros when absent or for R."""
    if data.ballistic is None or data.side != "T":
        return np.zeros(len(data))
    return data.ballistic.peak(data.light_elevation_deg, data.light_azimuth_deg, data.incident, data.outgoing)


def peak_distance_deg(data: SweepData) -> np.ndarray:
    """Angle (n,), degrees, between each point's outgoing direction and where lobes peak:
    the straight-through direction (T) or the mirror direction (R)."""
    peak = -data.incident if data.side == "T" else data.incident * np.array([-1.0, -1.0, 1.0])
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", data.outgoing, peak), -1.0, 1.0)))


GRAZING_POLAR_DEG = 70.0
"""Cameras farther than this from the normal keep their full quadrature in a coarse evaluation
(an exit mask |cos ϑ_o|^κ, ϑ_o the camera's polar angle, varies fastest there)."""


def evaluation_points(data: SweepData, centre_beyond_deg: float | None = None) -> EvaluationPoints:
    """Flatten the data's quadratures (if any) into one list of node pairs.

    Parameters
    ----------
    data : SweepData
    centre_beyond_deg : float, optional
        Points farther than this from the peak direction (:func:`peak_distance_deg`) and
        with cameras within :data:`GRAZING_POLAR_DEG` of the normal are evaluated at their
        own (patch-centre) directions only, the others over their full quadrature. There a
        model varies little across a patch, so this approximates the patch averages closely
        at a fraction of the nodes; fits use it for their search and the full quadrature to
        finish (:mod:`fit.model_fit`). None: every point over its full quadrature.
    """
    n = len(data)
    inc_q = data.incident_quadrature if data.incident_quadrature is not None else data.incident[:, None, :]
    inc_w = data.incident_weights if data.incident_weights is not None else np.ones((n, 1))
    out_q = data.outgoing_quadrature if data.outgoing_quadrature is not None else data.outgoing[:, None, :]
    out_w = data.quadrature_weights if data.quadrature_weights is not None else np.ones((n, 1))
    p, q = inc_q.shape[1], out_q.shape[1]
    offset = ballistic_offset(data)
    if p == 1 and q == 1:
        return EvaluationPoints(data.incident, data.outgoing, None, offset)
    full = np.ones(n, dtype=bool)
    if centre_beyond_deg is not None:
        grazing = np.abs(data.outgoing[:, 2]) < np.cos(np.radians(GRAZING_POLAR_DEG))
        full = grazing | (peak_distance_deg(data) <= centre_beyond_deg)
    m = int(full.sum())
    inc = np.broadcast_to(inc_q[full][:, :, None, :], (m, p, q, 3)).reshape(-1, 3)
    out = np.broadcast_to(out_q[full][:, None, :, :], (m, p, q, 3)).reshape(-1, 3)
    w = (inc_w[full][:, :, None] * out_w[full][:, None, :]).reshape(m, p * q)
    w = w / w.sum(axis=1, keepdims=True)
    return EvaluationPoints(np.concatenate([inc, data.incident[~full]]), np.concatenate([out, data.outgoing[~full]]),
                            w, offset, None if m == n else full)


def _combine(points: EvaluationPoints, values: np.ndarray) -> np.ndarray:
    """Node values (N, ...) -> point values (n, ...): weighted means over averaged points' nodes."""
    m, k = points.weights.shape
    mean = np.einsum("nk,nk...->n...", points.weights, values[:m * k].reshape(m, k, *values.shape[1:]))
    if points.averaged is None:
        return mean
    out = np.empty((points.n, *values.shape[1:]))
    out[points.averaged] = mean
    out[~points.averaged] = values[m * k:]
    return out


def predict_points(model: Model, params, points: EvaluationPoints, jacobian: bool = False):
    """(prediction (n,) sr⁻¹, ∂prediction/∂params (n, p) or None) at prepared points."""
    f, jac = model.evaluate_geometry(params, points.geometry, jacobian=jacobian)
    if points.weights is not None:
        f = _combine(points, f)
        if jac is not None:
            jac = _combine(points, jac)
    return f + points.offset, jac


def predict(model: Model, params, data: SweepData) -> np.ndarray:
    """What ``model`` at physical ``params`` predicts for every point of ``data``, sr⁻¹."""
    return predict_points(model, params, evaluation_points(data))[0]
