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
    """Sample-frame unit vectors -> (θ, φ) in degrees in Radiance's frame, (x, y, z)_R = (x, −y, −z)."""
    v = np.asarray(vectors, dtype=float) * np.array([1.0, -1.0, -1.0])
    return np.degrees(np.arccos(np.clip(v[:, 2], -1.0, 1.0))), np.degrees(np.arctan2(v[:, 1], v[:, 0]))


def radiance_binary(name: str):
    """Path of one of pyradiance's bundled Radiance programs; skip when absent."""
    from pathlib import Path

    pyradiance = pytest.importorskip("pyradiance")
    binary = Path(pyradiance.__file__).parent / "bin" / name
    if not binary.is_file():
        pytest.skip(f"pyradiance has no {name} binary at {binary}")
    return binary


def skylit_window(path, points: int = 64, ambient_divisions: int = 4096, seed: int = 1) -> tuple[float, float]:
    """Transmitted illuminance under a horizontal fabric lit by a uniform sky, by ``rtrace``.

    The scene: a uniform sky of radiance 1 (``glow`` over the upper hemisphere), a
    2000 × 2000 square of the fabric (``BSDF`` material, the Klems file ``path``) at z = 0
    facing it, nothing below. ``rtrace -I`` measures the irradiance at ``points`` sensors
    half a unit below the fabric, facing up (``-ab 2 -aa 0``: no ambient cache, so the
    sensors are independent Monte Carlo estimates). Irradiance / π is then the fabric's
    diffuse-diffuse (hemispherical-hemispherical) transmittance, the sky being 1.

    Returns
    -------
    (mean, standard error) of E / (π L) over the sensors.
    """
    import os
    import tempfile
    from pathlib import Path

    oconv, rtrace = radiance_binary("oconv"), radiance_binary("rtrace")
    env = dict(os.environ, RAYPATH=str(Path(rtrace).parent.parent / "lib"))
    rng = np.random.default_rng(seed)
    sensors = np.column_stack([rng.uniform(-5, 5, points), rng.uniform(-5, 5, points), np.full(points, -0.5),
                               np.zeros(points), np.zeros(points), np.ones(points)])
    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp) / "scene.rad"
        scene.write_text("void glow skyglow 0 0 4 1 1 1 0\n"
                         "skyglow source sky 0 0 4 0 0 1 180\n"
                         f"void BSDF fabric 6 0 {Path(path).resolve()} 0 1 0 . 0 0\n"
                         "fabric polygon window 0 0 12 -1000 -1000 0 1000 -1000 0 1000 1000 0 -1000 1000 0\n")
        octree = Path(tmp) / "scene.oct"
        with open(octree, "wb") as out:
            made = subprocess.run([str(oconv), str(scene)], stdout=out, stderr=subprocess.PIPE, env=env,
                                  timeout=60)
        assert made.returncode == 0, made.stderr.decode()
        traced = subprocess.run([str(rtrace), "-h", "-I+", "-ab", "2", "-ad", str(ambient_divisions), "-as", "0",
                                 "-aa", "0", "-lw", "1e-7", "-u+", str(octree)],
                                input="\n".join(" ".join(f"{v:.6g}" for v in row) for row in sensors) + "\n",
                                capture_output=True, text=True, env=env, timeout=300)
    assert traced.returncode == 0, traced.stderr
    irradiance = np.array([[float(v) for v in line.split()] for line in traced.stdout.splitlines() if line.strip()])
    ratio = irradiance[:, 1] / np.pi  # the green channel: the file is grey (CIE Y)
    return float(ratio.mean()), float(ratio.std(ddof=1) / np.sqrt(len(ratio)))
