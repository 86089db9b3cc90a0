"""The measured Mecho shade fabric (Klems XML), front transmission to 50° incidence: the accuracy
goal for fits of measured data (log₁₀ RMS 0.12).

A plain two-lobe fit at patch centres reaches log₁₀ RMS 0.200;
the yarn-streak model with patch averaging reaches 0.1183 (two-lobe-aniso: 0.1865). Every
model's figure: ``fit_sweep(read_klems_sweep(path, "T", incidence_max_deg=50), model=NAME)``
(patch averaging is the reader's default; ``averaging="centre"`` for patch centres).
"""

from __future__ import annotations

import numpy as np
import pytest

from fit.fitting import fit_sweep
from fit.klems import read_klems_sweep
from helpers import MECHO

INCIDENCE_MAX_DEG = 50.0
TWO_LOBE_CENTRE_LOG10_RMS = 0.2000005
"""Reached by ``two-lobe`` at patch centres. Measured over optimiser seeds 0-9 × 2, 4 and 12 starts:
all 30 fits find the same optimum, their log₁₀ RMS spread below 1e-15. The test allows 1e-4 (other
BLAS and nlopt builds, optimiser tolerances): well inside the 0.0017 by which patch averaging
moves the figure (0.20166), so a reader that averaged when told ``centre`` would fail."""
STREAK_PATCH_LOG10_RMS = 0.118316
"""Reached by ``two-lobe-streak`` with patch averaging. Measured over optimiser seeds 0-3 (12 starts,
9-11 of them reaching the best optimum): the same optimum every time, spread 1e-13. The test allows
1e-4, as for the two-lobe figure; the old slack of 0.003 would have passed 0.121, short of the
goal of 0.12."""


@pytest.fixture(scope="module")
def mecho_path(shared_data):
    return shared_data / MECHO


def test_plain_two_lobe_at_patch_centres_is_about_0_20(mecho_path):
    data = read_klems_sweep(mecho_path, "T", incidence_max_deg=INCIDENCE_MAX_DEG, averaging="centre")
    result = fit_sweep(data, model="two-lobe")
    assert result.metrics["log10_rms"] == pytest.approx(TWO_LOBE_CENTRE_LOG10_RMS, abs=1e-4)
    assert result.metrics["points"] == 93 * 145  # incident patches to 50°, every outgoing patch


@pytest.mark.validate
def test_streak_model_with_patch_averaging_reaches_the_goal_region(mecho_path):
    data = read_klems_sweep(mecho_path, "T", incidence_max_deg=INCIDENCE_MAX_DEG)
    result = fit_sweep(data, model="two-lobe-streak")
    rms = result.metrics["log10_rms"]
    assert rms == pytest.approx(STREAK_PATCH_LOG10_RMS, abs=1e-4)  # the goal: 0.12; two-lobe-aniso: 0.186
    assert result.success
    values = result.values
    # the physical reading: a near-specular lobe through the gaps, the warp streak narrower than the weft's
    assert values["g_s"] > 0.98 and values["w_y"] < values["w_x"]
    # energy: the fitted model transmits no more than the file says (front T at normal incidence 0.0179)
    t_normal = result.model.hemispherical(result.params, np.array([[0.0, 0.0, 1.0]]))[0]
    assert 0.005 < t_normal < 0.0179 * 1.1
