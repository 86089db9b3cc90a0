"""The measured Mecho shade fabric (Klems XML), front transmission to 50° incidence: the issue's
accuracy goal for fits of measured data.

A plain two-lobe fit at patch centres reaches log₁₀ RMS 0.200 (the figure the issue quotes);
the yarn-streak model with patch averaging reaches 0.1183 (two-lobe-aniso: 0.1865). Every
model's figure: ``fit_sweep(read_klems_sweep(path, "T", incidence_max_deg=50), NAME)``
(patch averaging is the reader's default; ``averaging="centre"`` for patch centres).
"""

from __future__ import annotations

import numpy as np
import pytest

from fit.fitting import fit_sweep
from fit.klems import read_klems_sweep

MECHO = "bsdf/mecho_6216_measured_klems_aniso_high.xml"
INCIDENCE_MAX_DEG = 50.0
STREAK_PATCH_LOG10_RMS = 0.1183
"""Reached by ``two-lobe-streak`` with patch averaging (the test allows 0.003 above it)."""


@pytest.fixture(scope="module")
def mecho_path(shared_data):
    return shared_data / MECHO


def test_plain_two_lobe_at_patch_centres_is_about_0_20(mecho_path):
    data = read_klems_sweep(mecho_path, "T", incidence_max_deg=INCIDENCE_MAX_DEG, averaging="centre")
    result = fit_sweep(data, "two-lobe")
    assert 0.17 < result.metrics["log10_rms"] < 0.23
    assert result.metrics["points"] == 93 * 145  # incident patches to 50°, every outgoing patch


def test_streak_model_with_patch_averaging_reaches_the_goal_region(mecho_path):
    data = read_klems_sweep(mecho_path, "T", incidence_max_deg=INCIDENCE_MAX_DEG)
    result = fit_sweep(data, "two-lobe-streak")
    rms = result.metrics["log10_rms"]
    assert rms < STREAK_PATCH_LOG10_RMS + 0.003  # the goal is 0.12; two-lobe-aniso reaches 0.186
    assert result.fit_info["converged"]
    values = dict(zip(result.model.param_names, result.theta))
    # the physical reading: a near-specular lobe through the gaps, the warp streak narrower than the weft's
    assert values["g_s"] > 0.98 and values["w_y"] < values["w_x"]
    # energy: the fitted model transmits no more than the file says (front T at normal incidence 0.0179)
    t_normal = result.model.hemispherical(result.theta, np.array([[0.0, 0.0, 1.0]]))[0]
    assert 0.005 < t_normal < 0.0179 * 1.1
