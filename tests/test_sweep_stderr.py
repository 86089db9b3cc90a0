"""The sweep's standard errors with the real tracer: per-photon errors pooled over batches are honest.

Two independent seeds of the same sweep differ by z = (f1 − f2) / hypot(e1, e2); when the
error bars are right, z over the points above the signal floor follows N(0, 1): about 95 %
within 2. Every camera of one light direction shares that light's photons, so their errors are
correlated; the layout therefore has many light directions (48) and few cameras, which keeps the
fraction itself steady from seed to seed. Separate lights (independent photons each): 512 photons
per light in the fewest batches a photon budget is split into (4 of 128): the per-photon errors
need no more (an error bar from the spread of 4 batch means would scatter by about 40 %). Shared
lights (each walk serves every light, with weights up to the number of lights): 8192 walks in
4 batches, as many as a small sweep traces, for the heavier-tailed weighted samples.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import sim
from helpers import SAMPLES
from sim.presets import load_preset
from sim.sweep import SIGNAL_FRACTION, SPLIT_BATCHES, SweepOptions, simulate_sweep

LAYOUT = {"name": "z-check", "light_elevation_deg": [40, 50, 60, 70],
          "light_azimuth_deg": {"start": 0, "stop": 330, "step": 30},
          "camera_elevation_deg": {"start": 10, "stop": 82, "step": 8}, "camera_azimuth_deg": [0]}
RUN = dict(side="both", ballistic_rays=1024)
BUDGETS = {"separate": dict(photons=512, batch_photons=128), "shared": dict(photons=8192, batch_photons=2048)}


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
    a, b = (simulate_sweep(scene, layout, SweepOptions(seed=seed, lights="separate", **RUN, **BUDGETS["separate"]))
            for seed in (11, 12))
    assert a.batches == b.batches == SPLIT_BATCHES
    z = z_scores(a, b)
    assert z.size > 500
    within = float(np.mean(np.abs(z) < 2))
    assert 0.93 <= within <= 0.99, f"{sample}: {within:.3f} of {z.size} points within 2"
    assert 0.85 < float(np.std(z)) < 1.15 and abs(float(np.mean(z))) < 0.2
    # the batch means' own spread agrees with the per-photon errors (root-mean variance ratio)
    assert 0.8 < a.meta["stderr"]["batch_spread_ratio"] < 1.25


@pytest.mark.validate
@pytest.mark.parametrize("sample", ["plain", "satin_5"])
def test_shared_light_z_scores_follow_the_unit_normal_over_seed_pairs(mi, layout, sample):
    """With shared lights every point of a sweep comes from the same walks, so one seed pair's z
    share a common shift (their mean scatters by about ±0.4 from pair to pair, and with it the
    fraction within 2, 0.91-0.99 measured): the check pools 6 independent pairs (measured
    0.935-0.969 within 2, RMS 0.95-1.07)."""
    scene = sim.prepare_fabric(SAMPLES / f"{sample}.wif").scene
    pairs = [[simulate_sweep(scene, layout, SweepOptions(seed=seed, lights="shared", **RUN, **BUDGETS["shared"]))
              for seed in (21 + 2 * k, 22 + 2 * k)] for k in range(6)]
    z = np.concatenate([z_scores(a, b) for a, b in pairs])
    within = float(np.mean(np.abs(z) < 2))
    assert 0.92 <= within <= 0.985, f"{sample}: {within:.3f} of {z.size} points within 2"
    assert 0.85 < float(np.sqrt(np.mean(z ** 2))) < 1.15 and abs(float(np.mean(z))) < 0.3
    ratios = [a.meta["stderr"]["batch_spread_ratio"] for pair in pairs for a in pair]
    assert 0.8 < float(np.median(ratios)) < 1.25
