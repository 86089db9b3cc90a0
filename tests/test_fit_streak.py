"""The yarn-streak model ``two-lobe-streak``: streak densities, fast patch evaluation, recovery.

Jacobian against finite differences and the hemispherical integral against brute-force
quadrature run for every model in ``tests/test_fit_models.py``; here the streak's own
normalisation, the coarse patch evaluation used while fitting, and the two-stage start
(nested lobes-only fit, then the streaks switched on). Recovery of known parameters from a
synthetic sweep runs for every model, this one included, in ``tests/test_fit_recovery.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import roots_legendre

from fit.direction_pairs import DirectionPairs
from fit.model_fit import fit_model
from fit.models import get_model
from fit.optimizer import FitSettings
from fit.prediction import evaluation_points, predict, predict_points
from fit.streaks import azimuth_cosine, hemispherical_streak, streak
from fit.synthetic import synthetic_sweep
from fit_helpers import STREAK_TRUTH as TRUTH, patch_quadrature, sphere_grid
from weave.frame import direction

#: The 2000-node Gauss-Legendre rule on [-1, 1], scipy's: a fraction of a second, where numpy's leggauss solves a
#: dense eigenproblem, seconds at every collection (the two rules agree to 3e-8 in the weights)
T_NODES, T_WEIGHTS = roots_legendre(2000)


@pytest.mark.parametrize("t0", [0.0, 0.5, -0.95])
@pytest.mark.parametrize("w", [0.02, 0.2, 1.5])
def test_streak_cone_profile_integrates_to_one(t0, w):
    """∫ h dt = 1 over [−1, 1] for any cone position and width (r = 0: N = 1/2π)."""
    value, _, _ = streak(T_NODES, np.full_like(T_NODES, t0), w, np.zeros_like(T_NODES), 0.0)
    assert np.sum(value * T_WEIGHTS) * 2 * np.pi == pytest.approx(1.0, rel=1e-6)
    # the hemispherical integral with power 0 is the back half's share: ½ by symmetry round the axis
    s = np.array([[0.0, np.sqrt(1 - t0 ** 2), 0.0]])
    s[0, 0] = t0
    assert hemispherical_streak("x", s, w, 0.0, power=1e-12)[0] == pytest.approx(0.5, rel=1e-6)


@pytest.mark.parametrize("r, axis", [(-0.5, "x"), (0.8, "y"), *(pytest.param(r, axis, marks=pytest.mark.validate)
                                                             for r, axis in ((-0.5, "y"), (0.0, "x"), (0.0, "y"),
                                                                             (0.8, "x")))])
def test_streak_integrates_to_one_over_the_sphere_and_matches_its_hemispherical_rule(axis, r):
    """Brute-force quadrature of S over the sphere (total 1) and over the back hemisphere
    with the |cos θ|^power weight (against :func:`hemispherical_streak`). A 200 x 400 grid: the worst of the six
    cases is 1.2e-4 off there and 1.0e-4 at 600 x 1200 (the rule's own error), far inside the 2e-3 checked."""
    dirs, weights = sphere_grid(200, 400)
    s = -direction(50.0, 30.0)[None]
    k = {"x": 0, "y": 1}[axis]
    straight = np.repeat(s, len(dirs), 0)
    value, _, _ = streak(dirs[:, k], straight[:, k], 0.2, azimuth_cosine(dirs, straight, k), r)
    assert np.sum(value * weights) == pytest.approx(1.0, rel=2e-3)
    back = dirs[:, 2] < 0
    for power in (1.0, 1.5):
        brute = np.sum((value * weights * np.abs(dirs[:, 2]) ** power)[back])
        assert hemispherical_streak(axis, s, 0.2, r, power=power)[0] == pytest.approx(brute, rel=2e-3)


def test_streak_derivatives_match_finite_differences():
    t = np.linspace(-1, 1, 41)
    t0 = np.full_like(t, 0.3)
    c = np.cos(np.linspace(0, np.pi, 41))
    _, d_w, d_r = streak(t, t0, 0.25, c, 0.4)
    h = 1e-6
    assert np.allclose(d_w, (streak(t, t0, 0.25 + h, c, 0.4)[0] - streak(t, t0, 0.25 - h, c, 0.4)[0]) / (2 * h),
                       rtol=1e-5, atol=1e-8)
    assert np.allclose(d_r, (streak(t, t0, 0.25, c, 0.4 + h)[0] - streak(t, t0, 0.25, c, 0.4 - h)[0]) / (2 * h),
                       rtol=1e-5, atol=1e-8)


def test_streak_lies_on_the_yarn_cone():
    """For light along −z through a weft yarn (x), the streak keeps ω_x = s_x = 0: cameras in the
    yz plane see it, cameras as far off in the xz plane (ω_x = 0.77, 2.6 widths) barely; the warp
    streak the other way round."""
    model = get_model("two-lobe-streak")
    theta = np.array(TRUTH)
    theta[[0, 3, 9]] = 1e-9  # weft streak only
    theta[[8, 11]] = 0.0  # evenly round the cone
    inc = np.repeat(direction(90.0, 0.0)[None], 2, 0)
    out = np.stack([direction(40.0, 90.0, back=True), direction(40.0, 0.0, back=True)])
    f_yz, f_xz = model.evaluate(theta, inc, out)
    assert f_yz > 10 * f_xz
    theta[[6, 9]] = theta[[9, 6]]  # warp streak only
    theta[7], theta[10] = theta[10], theta[7]
    f_yz, f_xz = model.evaluate(theta, inc, out)
    assert f_xz > 10 * f_yz


def test_geometry_is_reused_and_matches_direct_evaluation():
    model = get_model("two-lobe-streak")
    data = synthetic_sweep("two-lobe-streak", TRUTH)
    points = evaluation_points(data)
    geometry = points.geometry
    assert points.geometry is geometry  # computed once (a cached property), not per evaluation
    f, jac = predict_points(model, TRUTH, points, jacobian=True)
    f2, jac2 = model.evaluate_with_jacobian(TRUTH, data.incident, data.outgoing)
    assert np.allclose(f, f2) and np.allclose(jac, jac2)
    assert len(DirectionPairs(data.incident, data.outgoing)) == len(data)


def test_coarse_patch_evaluation_keeps_the_peak_and_approximates_the_rest():
    """Far from the peak the coarse rule takes patch centres; near it the full average."""
    model = get_model("two-lobe-streak")
    data = synthetic_sweep("two-lobe-streak", TRUTH)
    data.outgoing_quadrature, data.quadrature_weights = patch_quadrature(data)
    full, coarse = evaluation_points(data), evaluation_points(data, 20.0)
    assert len(coarse.incident) < 0.5 * len(full.incident)
    exact = predict_points(model, TRUTH, full)[0]
    approx, jac = predict_points(model, TRUTH, coarse, jacobian=True)
    near = coarse.averaged
    assert np.allclose(approx[near], exact[near], rtol=1e-12)
    assert np.allclose(approx[~near], model.evaluate(TRUTH, data.incident[~near], data.outgoing[~near]))
    error = np.log10(approx / exact)  # the narrow warp streak (w = 0.15) varies most across a patch
    assert np.max(np.abs(error)) < 0.05 and np.sqrt(np.mean(error ** 2)) < 0.01
    assert jac.shape == (len(data), len(TRUTH))
    assert np.allclose(predict(model, TRUTH, data), exact)


def test_streaks_are_switched_on_from_the_nested_lobes_fit_and_user_fixes_are_kept():
    """The nested model holds each streak off (amplitude at its bound, shape as started); the
    whole model starts with each streak at a tenth of the lobes' total; a fixed streak width
    stays what the user fixed through both stages."""
    model = get_model("two-lobe-streak")
    i = model.param_index
    held = model.nested_fixed(TRUTH)
    assert set(held) == {"A_x", "w_x", "r_x", "A_y", "w_y", "r_y"}
    assert held["A_x"] == held["A_y"] == 1e-10 and held["w_y"] == TRUTH[i["w_y"]]
    on = model.switch_on(TRUTH)
    assert on[i["A_x"]] == on[i["A_y"]] == pytest.approx(0.1 * (TRUTH[i["A_d"]] + TRUTH[i["A_s"]]))
    assert np.array_equal(np.delete(on, [i["A_x"], i["A_y"]]), np.delete(TRUTH, [i["A_x"], i["A_y"]]))
    data = synthetic_sweep("two-lobe-streak", TRUTH, 0.01, 2)
    result = fit_model(data, model, fixed={"w_x": 0.3}, settings=FitSettings(starts=3))
    assert result.params[i["w_x"]] == 0.3 and np.isnan(result.stderr[i["w_x"]])
    assert result.fit_info["starts_at_best"] == 3
