"""``auto`` model selection and patch-averaged (quadrature) data."""

from __future__ import annotations

import numpy as np
import pytest

from fit.fitting import fit_sweep
from fit.lobes import lobe_frame
from fit.models import get_model
from fit.prediction import predict
from fit.synthetic import synthetic_sweep


@pytest.mark.parametrize("truth_model, truth, expected", [
    ("two-lobe", [0.3, 0.2, 0.4, 0.9], "two-lobe"),
    ("two-lobe-aniso", [0.3, 0.2, 0.4, 0.9, 0.3], "two-lobe-aniso"),
])
def test_auto_picks_the_model_the_data_need(truth_model, truth, expected):
    result = fit_sweep(synthetic_sweep(truth_model, truth, 0.03, 11), "auto")
    doc = result.to_dict()
    assert doc["model"] == expected
    assert {c["model"] for c in doc["candidates"]} == {"two-lobe", "two-lobe-path", "two-lobe-aniso", "two-lobe-streak"}
    for c in doc["candidates"]:
        assert {"parameters", "log10_rms", "cv_log10_rms", "bic", "folds"} <= set(c) and c["folds"] == 48
    assert expected in doc["selection"]["reason"]
    if expected == "two-lobe":  # bigger models may tie, never win
        assert "smallest" in doc["selection"]["rule"]


def _patch_quadrature(data, radius_deg=6.0, rings=2, per_ring=6):
    """Outgoing nodes in a cone of ``radius_deg`` about each camera direction, weighted by solid angle."""
    e1, e2 = lobe_frame(data.outgoing)
    nodes, weights = [data.outgoing], [np.full(len(data), 1.0)]
    for k in range(1, rings + 1):
        a = np.radians(radius_deg) * k / rings
        for j in range(per_ring * k):
            phi = 2 * np.pi * (j + 0.5 * k) / (per_ring * k)
            d = np.cos(a) * data.outgoing + np.sin(a) * (np.cos(phi) * e1 + np.sin(phi) * e2)
            nodes.append(d)
            weights.append(np.full(len(data), np.sin(a) / (per_ring * k) * per_ring))
    q = np.stack(nodes, axis=1)
    w = np.stack(weights, axis=1)
    return q, w / w.sum(axis=1, keepdims=True)


def test_patch_averaged_data_are_fitted_through_the_quadrature():
    truth = np.array([0.3, 0.2, 0.4, 0.95])
    model = get_model("two-lobe")
    data = synthetic_sweep("two-lobe", truth, 0.0)
    q, w = _patch_quadrature(data)
    data.outgoing_quadrature, data.quadrature_weights = q, w
    manual = np.einsum("nq,nq->n", w, model.evaluate(truth, np.repeat(data.incident, q.shape[1], 0),
                                                       q.reshape(-1, 3)).reshape(q.shape[:2]))
    data.value = manual * (1 + 0.01 * np.random.default_rng(0).standard_normal(len(data)))
    assert np.allclose(predict(model, truth, data), manual)
    averaged = fit_sweep(data, "two-lobe")
    assert np.all(np.abs(averaged.theta - truth) < 3 * averaged.stderr)
    data.outgoing_quadrature = data.quadrature_weights = None  # the same values read as point samples
    at_centres = fit_sweep(data, "two-lobe")
    assert abs(at_centres.theta[3] - truth[3]) > 5 * abs(averaged.theta[3] - truth[3])
