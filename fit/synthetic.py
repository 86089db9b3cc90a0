"""Synthetic sweeps from known parameters on a preset's layout (OGM-3 of docs/formats.md by default): for tests and benchmarks."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fit.models import get_model
from fit.sweep_data import SweepData
from sim.presets import Preset, load_preset

def synthetic_sweep(model_name: str, params, noise: float = 0.0, seed: int = 0, *, clip_db: float | None = None,
                    camera_elevations=None, with_stderr: bool = True, preset: Preset | str = "ogm3") -> SweepData:
    """A sweep of ``model_name`` at physical ``params`` with multiplicative Gaussian noise.

    Parameters
    ----------
    model_name : str
    params : sequence of float
        Physical parameter values in the model's order.
    noise : float
        Relative standard deviation of the noise (0.01 = 1 %); also the reported stderr.
    seed : int
    clip_db : float, optional
        Saturate the detector ``clip_db`` decibels below the sweep's peak, in the camera
        convention of ``sim.instrument`` (20·log10 of the ratio: 20 dB is a factor 10):
        values above the clip level are replaced by it and marked clipped.
    camera_elevations : sequence of float, degrees, optional
        Replace the preset's camera elevations (e.g. a finer arc).
    with_stderr : bool
        Report ``noise × value`` as the standard error.
    preset : Preset or str
        The layout (default the OGM-3 sweep of docs/formats.md), rows in its order.
    """
    model = get_model(model_name)
    layout = preset if isinstance(preset, Preset) else load_preset(preset)
    if camera_elevations is not None:
        layout = replace(layout, camera_elevation_deg=np.asarray(camera_elevations, dtype=float))
    rows = layout.rows(model.side)
    inc, out = rows["incident"], rows["outgoing"]
    value = model.evaluate(np.asarray(params, dtype=float), inc, out)
    rng = np.random.default_rng(seed)
    value = value * (1.0 + noise * rng.standard_normal(len(value)))
    stderr = noise * np.abs(value) if (with_stderr and noise > 0) else None
    clipped = np.zeros(len(value), dtype=bool)
    if clip_db is not None:
        level = value.max() * 10.0 ** (-clip_db / 20.0)
        clipped = value >= level
        value = np.minimum(value, level)
    return SweepData(incident=inc, outgoing=out, value=value, stderr=stderr, clipped=clipped, side=model.side,
                     light_elevation_deg=rows["light_elevation_deg"], light_azimuth_deg=rows["light_azimuth_deg"],
                     camera_elevation_deg=rows["camera_elevation_deg"], camera_azimuth_deg=rows["camera_azimuth_deg"],
                     source="", meta={"synthetic": model_name})
