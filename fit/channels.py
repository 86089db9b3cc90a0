"""Per-channel amplitudes of a colour sweep: the shape from the channel mean, one scale per channel.

A colour sweep (:mod:`sim.sweepfile`: ``bsstdf_r``, ``bsstdf_g``, ``bsstdf_b`` beside the
channel mean ``bsstdf``) is fitted in two steps:

1. every parameter of the model on the channel mean, exactly as a monochrome sweep
   (:func:`fit.fitting.fit_sweep`): the lobes' shapes (asymmetries, depths, stretches) are
   set by the weave's geometry, which every channel shares;
2. per channel c, one factor s_c on all amplitude parameters (:attr:`fit.models.Parameter.amplitude`;
   every model is linear in them, so the scattered prediction becomes s_c f), fitted by the
   same weighted log₁₀ objective (:class:`fit.objective.Objective`: the channel's own standard
   errors, noise floor, censoring) with the shape held. The ballistic peak is added unscaled:
   light that crosses unscattered has no colour. The minimisation is one-dimensional in
   t = ln s_c (bounded Brent); its standard error is the Gauss–Newton one,
   σ_t² = χ²_red / Σ (∂r_i/∂t)².

PARAMS.json then carries ``channels``::

    "channels": {"order": ["r", "g", "b"], "scale": [s_r, s_g, s_b], "scale_stderr": [...],
                 "log10_rms": [...], "amplitudes": {"A_d": [r, g, b], ...}, "method": "..."}

``amplitudes`` are the fitted amplitudes times each channel's scale (what the model evaluates
to in that channel); ``parameters`` stay those of the channel mean. A reader without colour
uses ``parameters`` alone (the channel-mean fit); the render plugin multiplies its f by
``scale`` in an RGB variant (:mod:`weave_sim.render.model_terms`).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from fit.metrics import metrics
from fit.objective import LN10, TINY, Objective, ObjectiveOptions, log10_residual
from fit.prediction import predict_points
from fit.result import FittedModel
from fit.sweep_data import SweepData

#: Range of ln s_c searched (the amplitudes' own bounds span 1e-10 .. 1e4).
LOG_SCALE_BOUNDS = (np.log(1e-6), np.log(1e3))
METHOD = ("every parameter fitted on the channel mean (bsstdf); per channel one factor on all amplitude parameters, "
          "fitted by the same weighted log10 objective with the shape held; ballistic peak unscaled")


def fit_channel_scale(fitted: FittedModel, data: SweepData, options: ObjectiveOptions | None = None) -> dict:
    """The factor on every amplitude of ``fitted`` that best fits one channel's ``data``.

    Parameters
    ----------
    fitted : FittedModel
        The fit to the channel mean (its shape is held).
    data : SweepData
        One channel of the same sweep (:func:`fit.sweep_csv.sweep_data` with ``channel``).
    options : ObjectiveOptions, optional
        The objective's settings (those of the fit).

    Returns
    -------
    dict
        ``scale``, ``scale_stderr``, ``log10_rms`` (of the scaled model on this channel).
    """
    options = options or ObjectiveOptions()
    model, params = fitted.model, np.asarray(fitted.params, dtype=float)
    objective = Objective(model, data, dict(zip(model.param_names, params)), options)  # nothing free: its points
    predicted, _ = predict_points(model, params, objective.points)
    offset = objective.points.offset
    scattered, offset_used = (predicted - offset)[objective.use], offset[objective.use]

    def residuals(t):
        pred = np.exp(t) * scattered + offset_used
        r = log10_residual(pred, objective.value) / objective.sigma
        active = (~objective.censored | (r < 0)) & (~objective.floored | (r > 0))
        return np.where(active, r, 0.0), pred, active

    best = minimize_scalar(lambda t: 0.5 * float(np.sum(residuals(t)[0] ** 2)), bounds=LOG_SCALE_BOUNDS,
                           method="bounded", options={"xatol": 1e-10})
    t = float(best.x)
    r, pred, active = residuals(t)
    jac = np.where(active, np.exp(t) * scattered / (np.maximum(pred, TINY) * LN10 * objective.sigma), 0.0)
    dof = max(int(active.sum()) - 1, 1)
    information = float(np.sum(jac ** 2))
    sd_t = float(np.sqrt(np.sum(r ** 2) / dof / information)) if information > 0 else float("inf")
    scaled = np.exp(t) * (predicted - offset) + offset
    return {"scale": float(np.exp(t)), "scale_stderr": float(np.exp(t) * sd_t),
            "log10_rms": metrics(scaled, data, options)["log10_rms"]}


def channel_record(fitted: FittedModel, channels: dict, options: ObjectiveOptions | None = None) -> dict:
    """PARAMS.json's ``channels`` (module docstring) for ``channels``: name -> that channel's SweepData."""
    fits = {name: fit_channel_scale(fitted, data, options) for name, data in channels.items()}
    order = list(channels)
    scale = [fits[c]["scale"] for c in order]
    amplitudes = {p.name: [float(v * s) for s in scale]
                  for p, v in zip(fitted.model.parameters, fitted.params) if p.amplitude}
    return {"order": order, "scale": scale, "scale_stderr": [fits[c]["scale_stderr"] for c in order],
            "log10_rms": [fits[c]["log10_rms"] for c in order], "amplitudes": amplitudes, "method": METHOD}
