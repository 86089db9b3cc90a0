"""Radiance's own BSDF reader (pyradiance) run in a child process, for tests.

pyradiance's ``load_file`` hands out entries of Radiance's BSDF cache; once several
files have been loaded and collected in one process, a later call can crash the
interpreter (segmentation fault). Each call here therefore runs in its own process.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

_SCRIPT = r"""
import json, sys
from pyradiance import bsdf
job = json.load(sys.stdin)
sd = bsdf.load_file(job["path"])
out = {"query": [float(bsdf.query(sd, *q)[1]) for q in job["query"]]}
flags = {"T": bsdf.SAMPLE_ALL & ~bsdf.SAMPLE_R, "R": bsdf.SAMPLE_ALL & ~bsdf.SAMPLE_T}
out["hemi"] = [float(bsdf.direct_hemi(sd, t, p, flags[s])) for t, p, s in job["hemi"]]
json.dump(out, sys.stdout)
"""


def radiance(path, query=(), hemi=()) -> dict:
    """Radiance's values for ``path``.

    Parameters
    ----------
    query : sequence of (θ_in, φ_in, θ_out, φ_out), degrees
        Radiance's frame (+z = the back side); both vectors point away from the surface.
    hemi : sequence of (θ_in, φ_in, "T" | "R")
        Directional-hemispherical transmittance or reflectance.

    Returns
    -------
    dict with ``query`` (BSDF, sr⁻¹, CIE Y) and ``hemi`` arrays.
    """
    pytest.importorskip("pyradiance.bsdf")
    job = {"path": str(path), "query": np.asarray(query, dtype=float).tolist(),
           "hemi": [[float(t), float(p), s] for t, p, s in hemi]}
    run = subprocess.run([sys.executable, "-c", _SCRIPT], input=json.dumps(job), capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    return {k: np.array(v) for k, v in out.items()}


def to_radiance_angles(vectors) -> tuple[np.ndarray, np.ndarray]:
    """SPEC sample-frame unit vectors -> (θ, φ) in degrees in Radiance's frame, (x, y, z)_R = (x, −y, −z)."""
    v = np.asarray(vectors, dtype=float) * np.array([1.0, -1.0, -1.0])
    return np.degrees(np.arccos(np.clip(v[:, 2], -1.0, 1.0))), np.degrees(np.arctan2(v[:, 1], v[:, 0]))
