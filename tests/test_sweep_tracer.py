"""The sweep layer on the real tracer (a homogeneous slab, a small preset): T_b and honest error bars."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.presets import load_preset
from sim.sweep import SweepOptions, simulate_sweep


@pytest.fixture(scope="module")
def setup(mi, tmp_path_factory):
    from sim.optics import YarnOptics
    from sim.slab import THICKNESS_MM, slab_scene

    path = tmp_path_factory.mktemp("preset") / "small.json"
    path.write_text(json.dumps({"name": "small", "light_elevation_deg": [40, 50, 60, 70],
                                "light_azimuth_deg": [0, 90, 180],
                                "camera_elevation_deg": {"start": 10, "stop": 88, "step": 6},
                                "camera_azimuth_deg": [0]}))
    sigma_t = 1.0 / THICKNESS_MM  # optical depth 1
    return slab_scene(YarnOptics(sigma_t, 0.9, 0.7)), load_preset(path)


class Recorder:
    """Wraps the tracer to keep each batch's own (photon-spread) standard error."""

    def __init__(self):
        from sim.tracer import trace

        self.trace, self.f_stderr = trace, []

    def __call__(self, *args, **kwargs):
        tally = self.trace(*args, **kwargs)
        self.f_stderr.append(tally.f_stderr)
        return tally


def test_slab_sweep_ballistic_and_honest_errors(setup):
    scene, preset = setup
    rec = Recorder()
    kw = dict(photons=8 * 256, batch_photons=256, side="both")
    a = simulate_sweep(scene, preset, SweepOptions(seed=1, **kw), trace=rec)
    b = simulate_sweep(scene, preset, SweepOptions(seed=2, **kw))
    # exact ballistic part of a slab of optical depth 1 at elevation 50°: exp(-1 / sin 50°)
    elevation = np.radians(preset.light_angles[:, 0])
    np.testing.assert_allclose(a.t_ballistic, np.exp(-1 / np.sin(elevation)), rtol=1e-3)
    # energy: R + T + A = 1 within the error bars (T includes the exact T_b)
    total_err = np.sqrt(a.R_stderr**2 + a.T_stderr**2 + a.A_stderr**2)
    assert np.all(np.abs(a.R + a.T + a.A - 1) < 4 * total_err + 1e-6)
    # two seeds differ as the batch error bars say (NEE correlates the cameras of one light: the
    # 12 lights x 2 sides give a few dozen independent curves; 8 + 8 batches give t-like tails) ...
    fa, fb = a.columns["bsstdf_scattered"], b.columns["bsstdf_scattered"]
    z = (fa - fb) / np.hypot(a.columns["stderr"], b.columns["stderr"])
    assert np.mean(np.abs(z) < 3) > 0.9 and 0.6 < np.mean(z**2) < 1.8
    # ... and the batch error bars agree with the tracer's own photon-to-photon spread
    per_photon = np.sqrt(np.sum(np.square(rec.f_stderr), axis=0)) / len(rec.f_stderr)  # (L, 2C)
    by_batches = np.concatenate([a.side_block("stderr", s) for s in ("T", "R")], axis=1)
    assert np.median(by_batches / per_photon) == pytest.approx(1.0, abs=0.25)
    # same seed, same numbers
    c = simulate_sweep(scene, preset, SweepOptions(seed=1, **kw))
    np.testing.assert_array_equal(a.columns["bsstdf"], c.columns["bsstdf"])
    print(f"mean z^2 {np.mean(z**2):.3f}, |z|<3 {np.mean(np.abs(z) < 3):.3f}, "
          f"batch/photon stderr {np.median(by_batches / per_photon):.3f}")
