"""``auto`` model selection and patch-averaged (quadrature) data."""

from __future__ import annotations

import numpy as np
import pytest

from fit.fitting import fit_sweep
from fit.models import get_model
from fit.prediction import predict
from fit.synthetic import synthetic_sweep
from fit_helpers import patch_quadrature


@pytest.mark.parametrize("truth_model, truth, expected", [
    pytest.param("two-lobe", [0.3, 0.2, 0.4, 0.9], "two-lobe", marks=pytest.mark.validate),
    ("two-lobe-aniso", [0.3, 0.2, 0.4, 0.9, 0.3], "two-lobe-aniso"),
])
def test_auto_picks_the_model_the_data_need(truth_model, truth, expected):
    result = fit_sweep(synthetic_sweep(truth_model, truth, 0.03, 11), model="auto")
    doc = result.to_dict()
    assert doc["model"] == expected
    assert {c["model"] for c in doc["candidates"]} == {"two-lobe", "two-lobe-path", "two-lobe-aniso", "two-lobe-streak"}
    for c in doc["candidates"]:
        assert {"parameters", "log10_rms", "cv_log10_rms", "bic", "folds"} <= set(c) and c["folds"] == 48
    assert expected in doc["selection"]["reason"]
    if expected == "two-lobe":  # bigger models may tie, never win
        assert "smallest" in doc["selection"]["rule"]


def test_patch_averaged_data_are_fitted_through_the_quadrature():
    truth = np.array([0.3, 0.2, 0.4, 0.95])
    model = get_model("two-lobe")
    data = synthetic_sweep("two-lobe", truth, 0.0)
    q, w = patch_quadrature(data)
    data.outgoing_quadrature, data.quadrature_weights = q, w
    manual = np.einsum("nq,nq->n", w, model.evaluate(truth, np.repeat(data.incident, q.shape[1], 0),
                                                       q.reshape(-1, 3)).reshape(q.shape[:2]))
    data.value = manual * (1 + 0.01 * np.random.default_rng(0).standard_normal(len(data)))
    assert np.allclose(predict(model, truth, data), manual)
    averaged = fit_sweep(data, model="two-lobe")
    assert np.all(np.abs(averaged.params - truth) < 3 * averaged.stderr)
    data.outgoing_quadrature = data.quadrature_weights = None  # the same values read as point samples
    at_centres = fit_sweep(data, model="two-lobe")
    assert abs(at_centres.params[3] - truth[3]) > 5 * abs(averaged.params[3] - truth[3])


@pytest.mark.validate
def test_candidates_fitted_in_worker_processes_give_the_same_result():
    """``workers=2`` (fresh processes, largest model first) chooses and reports exactly what one
    process does: every candidate's parameters, held-out errors and the selection reason."""
    data = synthetic_sweep("two-lobe-path", [0.3, 0.2, 0.4, 0.85, 0.5], 0.03, 5)
    one = fit_sweep(data, model="auto").to_dict()
    two = fit_sweep(data, model="auto", workers=2).to_dict()
    assert two["model"] == one["model"] and two["selection"] == one["selection"]
    for a, b in zip(one["candidates"], two["candidates"]):
        assert a["model"] == b["model"] and a["values"] == b["values"]
        assert a["cv_log10_rms"] == b["cv_log10_rms"] and a["bic"] == b["bic"]
    assert two["parameters"] == one["parameters"]
