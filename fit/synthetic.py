"""Synthetic sweeps from known parameters on the OGM-3 layout (SPEC.md): for tests and benchmarks."""

from __future__ import annotations

import numpy as np

from fit.sweep_data import SweepData
from fit.models import get_model
from weave.frame import direction

OGM3_LIGHT_ELEVATIONS = (40.0, 50.0, 60.0, 70.0)
OGM3_LIGHT_AZIMUTHS = tuple(float(a) for a in range(0, 360, 30))
OGM3_CAMERA_ELEVATIONS = tuple(float(e) for e in range(10, 89, 2))


def ogm3_angles(camera_elevations=OGM3_CAMERA_ELEVATIONS):
    """(light elevation, light azimuth, camera elevation, camera azimuth) arrays in SPEC row order, degrees."""
    le, la, ce = np.meshgrid(OGM3_LIGHT_ELEVATIONS, OGM3_LIGHT_AZIMUTHS, camera_elevations, indexing="ij")
    le, la, ce = (a.ravel().astype(float) for a in (le, la, ce))
    return le, la, ce, np.zeros_like(ce)


def synthetic_sweep(model_name: str, theta, noise: float = 0.0, seed: int = 0, *, clip_db: float | None = None,
                    camera_elevations=OGM3_CAMERA_ELEVATIONS, with_stderr: bool = True) -> SweepData:
    """A sweep of ``model_name`` at physical ``theta`` with multiplicative Gaussian noise.

    Parameters
    ----------
    model_name : str
    theta : sequence of float
    noise : float
        Relative standard deviation of the noise (0.01 = 1 %); also the reported stderr.
    seed : int
    clip_db : float, optional
        Saturate the detector ``clip_db`` decibels below the sweep's peak, in the camera
        convention of ``sim.instrument`` (20·log10 of the ratio: 20 dB is a factor 10):
        values above the clip level are replaced by it and marked clipped.
    camera_elevations : sequence of float, degrees
    with_stderr : bool
        Report ``noise × value`` as the standard error.
    """
    model = get_model(model_name)
    le, la, ce, ca = ogm3_angles(camera_elevations)
    inc = direction(le, la)
    out = direction(ce, ca, back=(model.side == "T"))
    value = model.evaluate(np.asarray(theta, dtype=float), inc, out)
    rng = np.random.default_rng(seed)
    value = value * (1.0 + noise * rng.standard_normal(len(value)))
    stderr = noise * np.abs(value) if (with_stderr and noise > 0) else None
    clipped = np.zeros(len(value), dtype=bool)
    if clip_db is not None:
        level = value.max() * 10.0 ** (-clip_db / 20.0)
        clipped = value >= level
        value = np.minimum(value, level)
    return SweepData(incident=inc, outgoing=out, value=value, stderr=stderr, clipped=clipped, side=model.side,
                     light_elevation_deg=le, light_azimuth_deg=la, camera_elevation_deg=ce,
                     camera_azimuth_deg=ca, source="", meta={"synthetic": model_name})
