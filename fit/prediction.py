"""What a model predicts for each point of a sweep: patch averages and the ballistic peak included.

Where a :class:`SweepData` carries quadratures (Klems patches), the prediction for point i
is the weighted average Σ_pq w_ip v_iq f(ω_i^p, ω_o^q) over its incident (p) and outgoing
(q) nodes; otherwise it is f at the point's own directions. Where the data carry a
ballistic transmittance per light direction, its instrument-smeared peak
(:func:`fit.ballistic.ballistic_peak`, evaluated at the point's directions) is added as a
known offset: the model describes the scattered part only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fit.ballistic import ballistic_peak
from fit.data import SweepData
from fit.models import Model


@dataclass
class EvaluationPoints:
    """The directions a model is evaluated at for one sweep, and how they combine.

    Attributes
    ----------
    incident, outgoing : (n·k, 3) float
        Flattened node directions, k nodes per data point (k = 1 without quadrature).
    weights : (n, k) float or None
        Averaging weights per data point (rows sum to 1); None when k = 1.
    offset : (n,) float, sr⁻¹
        Known additive part (ballistic peak), zeros when the data carry none.
    """

    incident: np.ndarray
    outgoing: np.ndarray
    weights: np.ndarray | None
    offset: np.ndarray

    @property
    def n(self) -> int:
        return len(self.offset)


def ballistic_offset(data: SweepData) -> np.ndarray:
    """Instrument-smeared ballistic BSSTDF (n,), sr⁻¹, from ``data.ballistic``; zeros when absent or for R."""
    b = data.ballistic
    if not b or data.side != "T":
        return np.zeros(len(data))
    elev = np.asarray(b["light_elevation_deg"], dtype=float)
    az = np.asarray(b["light_azimuth_deg"], dtype=float) % 360.0
    # each point takes the T_b of its light direction (nearest tabulated one, within 0.01°)
    d_el = np.abs(data.light_elevation_deg[:, None] - elev[None, :])
    d_az = np.abs((data.light_azimuth_deg[:, None] - az[None, :] + 180.0) % 360.0 - 180.0)
    dist = d_el + d_az
    k = np.argmin(dist, axis=1)
    t_b = np.where(dist[np.arange(len(k)), k] < 1e-2, np.asarray(b["T_b"], dtype=float)[k], 0.0)
    return ballistic_peak(t_b, data.incident, data.outgoing, b.get("aperture_deg", 1.0), b.get("source_deg", 1.0))


def evaluation_points(data: SweepData) -> EvaluationPoints:
    """Flatten the data's quadratures (if any) into one list of node pairs."""
    n = len(data)
    inc_q = data.incident_quadrature if data.incident_quadrature is not None else data.incident[:, None, :]
    inc_w = data.incident_weights if data.incident_weights is not None else np.ones((n, 1))
    out_q = data.outgoing_quadrature if data.outgoing_quadrature is not None else data.outgoing[:, None, :]
    out_w = data.quadrature_weights if data.quadrature_weights is not None else np.ones((n, 1))
    p, q = inc_q.shape[1], out_q.shape[1]
    offset = ballistic_offset(data)
    if p == 1 and q == 1:
        return EvaluationPoints(data.incident, data.outgoing, None, offset)
    inc = np.broadcast_to(inc_q[:, :, None, :], (n, p, q, 3)).reshape(-1, 3)
    out = np.broadcast_to(out_q[:, None, :, :], (n, p, q, 3)).reshape(-1, 3)
    w = (inc_w[:, :, None] * out_w[:, None, :]).reshape(n, p * q)
    return EvaluationPoints(inc, out, w / w.sum(axis=1, keepdims=True), offset)


def predict_points(model: Model, theta, points: EvaluationPoints, jacobian: bool = False):
    """(prediction (n,) sr⁻¹, ∂prediction/∂θ (n, p) or None) at prepared points."""
    f, jac = model.evaluate_with_jacobian(theta, points.incident, points.outgoing, jacobian=jacobian)
    if points.weights is not None:
        k = points.weights.shape[1]
        f = np.einsum("nk,nk->n", points.weights, f.reshape(points.n, k))
        if jac is not None:
            jac = np.einsum("nk,nkp->np", points.weights, jac.reshape(points.n, k, -1))
    return f + points.offset, jac


def predict(model: Model, theta, data: SweepData) -> np.ndarray:
    """What ``model`` at physical ``theta`` predicts for every point of ``data``, sr⁻¹."""
    return predict_points(model, theta, evaluation_points(data))[0]
