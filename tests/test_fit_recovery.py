"""Fitting: recovery of known parameters from synthetic OGM-3 sweeps, and where fits fail.

The fast suite uses 12 multi-start points per fit (the default); ``bench/bench_fit.py``
runs 50. Recovery is judged in units of the fit's own standard errors (3 SE).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from fit.sweep_data import SweepData
from fit.fitting import fit_sweep
from fit.models import get_model
from fit.objective import Objective, ObjectiveOptions
from fit.synthetic import synthetic_sweep
from fit_helpers import STREAK_TRUTH
from weave.errors import InputError
from weave.frame import direction

TRUTH = {
    "two-lobe": [0.3, 0.2, 0.4, 0.9],
    "two-lobe-path": [0.3, 0.2, 0.4, 0.9, 0.6],
    "two-lobe-aniso": [0.3, 0.2, 0.4, 0.9, 0.3],
    "paper": [0.6, 0.8, 0.9, 0.7, 0.2, 0.9],
    "reflect-lobe": [0.25, 0.08, 0.6],
    "two-lobe-streak": STREAK_TRUTH,
}
# Of the 12 starts, how many must reach the best optimum: all, save in the 13-parameter streak
# landscape, which has other basins (a streak taking over a lobe, or switched off). Fitting the
# nested lobes-only model first from each start leads all 12 there to the best one (started at
# once, 2 of 12 reached it); one start of slack for round-off elsewhere.
MIN_STARTS_AT_BEST = {"two-lobe-streak": 11}
PAPER_META = {"fabric": {"cover": 0.6, "optical_depth": 0.7}}  # where sim writes ρ and τ


def _sweep(name, noise, seed=1, **kw):
    data = synthetic_sweep(name, TRUTH[name], noise, seed, **kw)
    if name == "paper":
        data.meta.update(PAPER_META)
    return data


@pytest.mark.parametrize("noise", [0.01, 0.05])
@pytest.mark.parametrize("name", list(TRUTH))
def test_recovers_known_parameters_within_3_standard_errors(name, noise):
    result = fit_sweep(_sweep(name, noise), model=name)
    truth = np.array(TRUTH[name])
    free = [n not in result.fixed for n in result.model.param_names]
    z = (result.params - truth)[free] / result.stderr[free]
    assert np.all(np.abs(z) < 3.0), dict(zip(np.array(result.model.param_names)[free], z))
    assert result.success
    # the 12 low-discrepancy starts reach the same optimum
    assert result.fit_info["starts"] == 12
    assert result.fit_info["starts_at_best"] >= MIN_STARTS_AT_BEST.get(name, 12)
    # the residuals are the noise: its RMS over 1920 points within 4 of its standard errors (1/√(2·1920),
    # 6.5 %); fails for a systematic misfit of 0.4 of the noise on top (in quadrature)
    assert result.metrics["log10_rms"] == pytest.approx(noise / np.log(10), rel=4 / np.sqrt(2 * 1920))
    # the fitted model creates no energy (60° incidence)
    assert result.model.hemispherical(result.params, direction(60.0, 0.0)[None])[0] < 1.0


def test_paper_reports_fixed_and_derived_parameters():
    result = fit_sweep(_sweep("paper", 0.01), model="paper")
    table = result.to_dict()["parameters"]
    assert table["rho"]["fixed"] and table["rho"]["value"] == 0.6 and "cover" in table["rho"]["source"]
    assert table["tau"]["fixed"] and table["tau"]["stderr"] is None
    rho, k_d, tau = 0.6, 0.8, 0.7
    assert table["A_d"]["value"] == pytest.approx(rho * k_d * np.exp(-tau), rel=0.02)
    assert result.identifiability["full_model"]["rank"] == 4
    assert result.identifiability["full_model"]["free"] == 6


def test_thin_path_limit_flags_amplitude_and_depth_as_a_combination():
    """τ₀ → 0 in two-lobe-path: the directional lobe is A_s τ₀ / cos θ_i, so A_s and τ₀ trade off.

    The fit must say so (both flagged, their product recovered), not present A_s alone as a result;
    a well-conditioned two-lobe-path fit flags nothing.
    """
    a_d, g_d, a_s, g_s, tau0 = 0.3, 0.2, 4000.0, 0.9, 1e-4  # directional lobe ≈ 0.4 / cos θ_i
    data = synthetic_sweep("two-lobe-path", [a_d, g_d, a_s, g_s, tau0], 0.01, 3)
    doc = fit_sweep(data, model="two-lobe-path").to_dict()
    assert set(doc["identifiability"]["poorly_determined_parameters"]) == {"A_s", "tau0"}
    for name in ("A_s", "tau0"):
        assert doc["parameters"][name]["determined"] is False
    assert "determined" not in doc["parameters"]["A_d"]
    product = doc["parameters"]["A_s"]["value"] * doc["parameters"]["tau0"]["value"]
    assert product == pytest.approx(a_s * tau0, rel=0.05)
    assert fit_sweep(_sweep("two-lobe-path", 0.01), model="two-lobe-path").to_dict()[
        "identifiability"]["poorly_determined_parameters"] == []


def test_paper_without_geometry_says_what_is_undetermined():
    data = _sweep("paper", 0.01)
    data.meta.clear()
    doc = fit_sweep(data, model="paper").to_dict()
    assert doc["model"] == "paper" and doc["evaluation_model"] == "two-lobe"
    for name in ("rho", "k_d", "k_s", "tau"):
        assert doc["parameters"][name] == {"value": None, "stderr": None, "determined": False}
    rho, k_d, k_s, tau = TRUTH["paper"][:4]
    assert doc["parameters"]["A_s"]["value"] == pytest.approx(rho * k_s * (1 - np.exp(-tau)), rel=0.02)
    notes = " ".join(doc["notes"])  # what the sidecar lacks, and what is reported instead
    assert "cover and optical_depth" in notes and "undetermined" in notes
    assert doc["identifiability"]["full_model"]["rank"] == 4
    assert len(doc["identifiability"]["full_model"]["undetermined"]) == 2


@pytest.mark.parametrize("seed", [1, 2])
def test_other_start_sequences_reach_the_same_optimum(seed):
    data = _sweep("two-lobe", 0.05)
    reference = fit_sweep(data, model="two-lobe", seed=0)
    other = fit_sweep(data, model="two-lobe", seed=seed, starts=16)
    assert other.fit_info["starts_at_best"] == 16
    assert np.allclose(other.params, reference.params, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("truth", [[0.3, 0.2, 0.05, 0.999], [0.3, -0.4, 0.4, 0.9], [0.2, -0.9, 0.3, 0.6]])
def test_extreme_asymmetries_fit_without_nan_or_overflow(truth):
    data = synthetic_sweep("two-lobe", truth, 0.01, 4)
    with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise", divide="raise"):
        warnings.simplefilter("error", RuntimeWarning)
        result = fit_sweep(data, model="two-lobe")
    assert np.all(np.isfinite(result.params))
    assert result.metrics["log10_rms"] < 0.01
    assert result.params[3] == pytest.approx(truth[3], abs=0.01)


def test_grazing_cameras():
    data = synthetic_sweep("two-lobe", TRUTH["two-lobe"], 0.01, 5, camera_elevations=np.linspace(0.5, 12.0, 24))
    result = fit_sweep(data, model="two-lobe")
    assert np.all(np.isfinite(result.params)) and np.all(np.isfinite(result.stderr))
    assert result.metrics["log10_rms"] < 0.01
    # far from the peak the lobes are seen only in their tails: less precise, still unbiased
    assert np.all(np.abs(result.params - TRUTH["two-lobe"]) < 3 * result.stderr)


@pytest.mark.parametrize("clip_db, truth", [
    (20.0, [0.3, 0.2, 0.4, 0.9]),
    # 40 dB, a factor 100: the whole directional core is clipped; a weak diffuse lobe keeps the
    # lobe's tails visible below the clip (with diffuse light near the clip level the tails are
    # hidden too and A_s is undetermined, which its standard error then shows)
    (40.0, [0.05, 0.2, 0.4, 0.9]),
])
def test_clipped_peak_recovered_through_censoring(clip_db, truth):
    """Detector saturated ``clip_db`` below the peak (camera convention, 20·log10: 20 dB = ×10)."""
    data = synthetic_sweep("two-lobe", truth, 0.01, 6, clip_db=clip_db)
    assert 20 < data.clipped.sum() < 0.5 * len(data)
    censored = fit_sweep(data, model="two-lobe")
    assert censored.params[2] == pytest.approx(truth[2], rel=0.10)
    assert censored.fit_info["objective"]["censored_points"] == int(data.clipped.sum())
    # the same data taken at face value underestimate the directional lobe
    data.clipped[:] = False
    naive = fit_sweep(data, model="two-lobe")
    assert abs(naive.params[2] - truth[2]) > 0.2 * truth[2]


def test_points_at_the_exposure_floor_are_upper_bounds():
    truth = [0.3, 0.2, 0.4, 0.9]
    data = synthetic_sweep("two-lobe", truth, 0.01, 9)
    floor = np.quantile(data.value, 0.3)
    data.below_floor = data.value <= floor
    data.value = np.maximum(data.value, floor)
    result = fit_sweep(data, model="two-lobe")
    assert np.all(np.abs(result.params - truth) < 3 * result.stderr)
    assert result.metrics["points_at_exposure_floor"] == int(data.below_floor.sum())


def test_robust_loss_resists_outliers():
    truth = TRUTH["two-lobe"]
    data = synthetic_sweep("two-lobe", truth, 0.01, 7, with_stderr=False)
    rng = np.random.default_rng(7)
    bad = rng.choice(len(data), size=len(data) // 20, replace=False)
    data.value[bad] *= 5.0
    plain = fit_sweep(data, model="two-lobe")
    robust = fit_sweep(data, model="two-lobe", robust=True)
    err = lambda r: np.max(np.abs(r.params - truth) / np.abs(truth))  # noqa: E731
    assert err(robust) < 0.5 * err(plain)
    assert err(robust) < 0.05


@pytest.mark.parametrize("robust", [None, "soft_l1", "cauchy"])
def test_objective_gradient_matches_finite_differences(robust):
    data = synthetic_sweep("two-lobe-path", TRUTH["two-lobe-path"], 0.05, 8, clip_db=20.0)
    objective = Objective(get_model("two-lobe-path"), data, {}, ObjectiveOptions(robust=robust))
    x = objective.x_free(np.array([0.25, 0.3, 0.5, 0.85, 0.4]))
    grad = np.empty_like(x)
    objective.loss(x, grad)
    numeric = np.array([(objective.loss(x + h) - objective.loss(x - h)) / 2e-6
                        for h in np.eye(len(x)) * 1e-6])
    assert np.allclose(grad, numeric, rtol=1e-5, atol=1e-6 * np.abs(numeric).max())


def _bad(data: SweepData, **changes) -> SweepData:
    for key, value in changes.items():
        setattr(data, key, value)
    return data


@pytest.mark.parametrize("case, message", [
    ("zero", "zero"),
    ("constant", "constant"),
    ("single_light", "single light"),
    ("few", "points above the noise floor"),
    ("side", "side"),
])
def test_unfittable_sweeps_are_input_errors(case, message):
    data = synthetic_sweep("two-lobe", TRUTH["two-lobe"], 0.0)
    if case == "zero":
        data.value[:] = 0.0
    elif case == "constant":
        data.value[:] = 0.05
    elif case == "single_light":
        data.incident[:] = data.incident[0]
    elif case == "few":
        data.value[10:] = 0.0
    elif case == "side":
        data.side = "R"
    with pytest.raises(InputError, match=message):
        fit_sweep(data, model="two-lobe")
