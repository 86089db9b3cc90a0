"""The sweep's standard errors with the real tracer: per-photon errors pooled over batches are honest.

Two independent seeds of the same sweep differ by z = (f1 − f2) / hypot(e1, e2); when the
error bars are right, z over the points above the signal floor follows N(0, 1): about 95 %
within 2. Every camera of one light direction shares that light's photons, so their errors are
correlated; the layout therefore has many light directions (48, independent photons each) and
few cameras, which keeps the fraction itself steady from seed to seed. 512 photons per light
in the fewest batches a photon budget is split into (4 of 128): the per-photon errors need no
more (an error bar from the spread of 4 batch means would scatter by about 40 %).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import sim
from helpers import SAMPLES
from sim.presets import load_preset
from sim.sweep import SIGNAL_FRACTION, SPLIT_BATCHES, simulate_sweep

LAYOUT = {"name": "z-check", "light_elevation_deg": [40, 50, 60, 70],
          "light_azimuth_deg": {"start": 0, "stop": 330, "step": 30},
          "camera_elevation_deg": {"start": 10, "stop": 82, "step": 8}, "camera_azimuth_deg": [0]}
RUN = dict(side="both", photons=512, batch_photons=256, ballistic_rays=1024, progress=False)


@pytest.fixture(scope="module")
def layout(tmp_path_factory):
    path = tmp_path_factory.mktemp("preset") / "z.json"
    path.write_text(json.dumps(LAYOUT))
    return load_preset(path)


def z_scores(a, b) -> np.ndarray:
    """(f1 − f2) / hypot(e1, e2) over the points at or above the signal floor of either side."""
    fa, fb = a.columns["bsstdf_scattered"], b.columns["bsstdf_scattered"]
    keep = np.zeros(fa.shape, bool)
    for side in a.sides:
        mask = a.columns["side"] == side
        keep |= mask & (fa >= SIGNAL_FRACTION * fa[mask].max())
    return ((fa - fb) / np.hypot(a.columns["stderr"], b.columns["stderr"]))[keep]


@pytest.mark.parametrize("sample", ["plain", "satin_5"])
def test_seed_to_seed_z_scores_follow_the_unit_normal(mi, layout, sample):
    scene = sim.prepare_fabric(SAMPLES / f"{sample}.wif").scene
    a, b = (simulate_sweep(scene, layout, seed=seed, **RUN) for seed in (11, 12))
    assert a.batches == b.batches == SPLIT_BATCHES
    z = z_scores(a, b)
    assert z.size > 500
    within = float(np.mean(np.abs(z) < 2))
    assert 0.93 <= within <= 0.99, f"{sample}: {within:.3f} of {z.size} points within 2"
    assert 0.85 < float(np.std(z)) < 1.15 and abs(float(np.mean(z))) < 0.2
    # the batch means' own spread agrees with the per-photon errors (root-mean variance ratio)
    assert 0.8 < a.meta["stderr"]["batch_spread_ratio"] < 1.25
