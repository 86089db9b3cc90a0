"""What a user would otherwise do: Mitsuba 3's own ``volpath`` integrator, one render per configuration.

The scene is :mod:`weave_sim.render.yarn_level`'s replicated patch of volumetric yarns (see there for the
film's footprint and the sensor and emitter transforms). The directional emitter is a delta in
direction, so the camera never sees the unscattered beam: the render is the scattered part only.
The BSSTDF follows from its definition (docs/formats.md: f = dL_o / (L_i cos(incidence) dω_i), incidence the
light's polar angle from the normal, and E = L_i dω_i for a collimated beam):

    f = mean pixel radiance / (E · cos(incidence)).

Error bars: the spread of ``renders`` independent renders (different seeds) over √renders,
as the sweep does with its batches. Cameras lie in the xz-plane (the OGM-3 preset's
camera azimuth 0), where the film's edges run along the tile's axes.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from weave_sim.render.yarn_level import VolpathScene, emitter_to_world, sensor_to_world


@dataclass
class VolpathEstimate:
    """Scattered BSSTDF of some configurations from independent volpath renders.

    Attributes
    ----------
    f : (n,) float, sr⁻¹
        Mean over renders of the pixel mean over E cos(incidence).
    stderr : (n,) float, sr⁻¹
        Standard deviation over renders / √renders.
    seconds : (n,) float
        Wall time of all renders of each configuration (the first one includes compilation).
    """

    f: np.ndarray
    stderr: np.ndarray
    seconds: np.ndarray


def render_configurations(vs: VolpathScene, light_dirs, camera_dirs, spp: int, renders: int = 4,
                          seed: int = 0) -> VolpathEstimate:
    """Render every pair ``(light_dirs[k], camera_dirs[k])`` ``renders`` times; the BSSTDF per pair.

    Parameters
    ----------
    vs : VolpathScene
    light_dirs, camera_dirs : (n, 3) float
        Unit vectors towards the light (front) and the camera (back: transmission).
    spp : int
        Samples per pixel per render.
    renders : int
        Independent renders (seeds ``seed·renders + r``) behind each error bar (>= 2).
    seed : int
    """
    import mitsuba as mi

    light_dirs = np.atleast_2d(np.asarray(light_dirs, dtype=float))
    camera_dirs = np.atleast_2d(np.asarray(camera_dirs, dtype=float))
    n = len(light_dirs)
    f, err, seconds = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        start = time.perf_counter()
        vs.params["sensor.to_world"] = sensor_to_world(mi, camera_dirs[k], vs.period, vs.film_tiles, vs.centre)
        vs.params["light.to_world"] = emitter_to_world(mi, light_dirs[k])
        vs.params.update()
        cos_i = abs(float(light_dirs[k, 2]))
        means = np.empty(renders)
        for r in range(renders):
            image = mi.render(vs.scene, seed=int(seed) * renders + r + 1_000_003 * k, spp=int(spp))
            means[r] = float(np.mean(image.numpy(), dtype=np.float64)) / cos_i  # E = 1
        seconds[k] = time.perf_counter() - start
        f[k] = means.mean()
        err[k] = means.std(ddof=1) / math.sqrt(renders)
    return VolpathEstimate(f=f, stderr=err, seconds=seconds)
