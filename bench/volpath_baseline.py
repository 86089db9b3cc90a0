"""What a user would otherwise do: Mitsuba 3's own ``volpath`` integrator, one render per configuration.

The cloth is a replicated patch of ``(2 h + 1) × (2 h + 1)`` tiles. Every yarn row of the
patch is one closed mesh: the open copies of the yarn along its own axis (caps dropped),
closed by the two caps at the patch's ends, so that a ray running along a yarn never
crosses a pair of coincident cap faces (on which Mitsuba's medium tracking would lose
its place). Each mesh has a ``null`` BSDF (index-matched boundary) and an ``interior``
``homogeneous`` medium with an ``hg`` phase function; the gaps are vacuum.

A configuration (light direction ω_i, camera direction ω_o) is rendered with

* a ``directional`` emitter of irradiance E = 1 travelling along ``-ω_i``, and
* an ``orthographic`` sensor looking at the patch's centre from ``ω_o``, whose square
  film covers exactly ``film_tiles × film_tiles`` tiles in the middle of the patch: the
  film is ``film_tiles·L_x·|cos(polar_o)|`` wide across the plane of the camera (the film's
  footprint on any plane z = c is ``film_tiles·L_x`` long in x, because parallel rays at
  polar angle polar_o from the normal stretch it by 1 / |cos(polar_o)|) and ``film_tiles·L_y``
  high along y.
  The radiance along parallel rays is periodic in their lateral offset, so the pixel mean
  is the tile average (SPEC: the beam covers the tile uniformly).

The directional emitter is a delta in direction, so the camera never sees the unscattered
beam: the render is the scattered part only. The BSSTDF follows from its definition
(SPEC: f = dL_o / (L_i cos(incidence) dω_i), incidence the light's polar angle from the
normal, and E = L_i dω_i for a collimated beam):

    f = mean pixel radiance / (E · cos(incidence)).

Error bars: the spread of ``renders`` independent renders (different seeds) over √renders,
as the sweep does with its batches. Cameras lie in the xz-plane (the OGM-3 preset's
camera azimuth 0), where the film's edges run along the tile's axes.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

#: Default lateral margin around the film, mm: a grazing camera ray at 10° elevation crosses
#: 0.5 mm of cloth over 2.8 mm; scattered light wanders less than that inside the yarns.
DEFAULT_MARGIN_MM = 3.0
#: Distance of the orthographic camera from the patch centre, mm (outside the cloth, any value).
CAMERA_DISTANCE_MM = 50.0


@dataclass
class VolpathScene:
    """A loaded Mitsuba scene of the patch and the parameters each configuration changes.

    Attributes
    ----------
    scene : mitsuba.Scene
    params : mitsuba.SceneParameters
        ``sensor.to_world`` and ``light.to_world`` change per configuration.
    period : (2,) float, mm
    centre : (3,) float, mm
        Where the camera looks: the middle of the central tile.
    half : int
        Tiles on each side of the central one.
    film_tiles : int
        Tiles per side under the film.
    resolution : int
        Film pixels per side.
    triangles : int
        Triangles of the whole patch.
    """

    scene: object
    params: object
    period: np.ndarray
    centre: np.ndarray
    half: int
    film_tiles: int
    resolution: int
    triangles: int


def _cap_side(mesh: trimesh.Trimesh, caps: np.ndarray, axis: int, length: float) -> tuple[np.ndarray, np.ndarray]:
    """The cap faces at the low (coordinate 0) and high (coordinate ``length``) tile edge."""
    centroid = mesh.triangles_center[caps, axis]
    return caps[centroid < 0.5 * length], caps[centroid >= 0.5 * length]


def patch_meshes(tile, half: int) -> list[tuple[trimesh.Trimesh, str, int]]:
    """Closed yarn meshes of the replicated patch, one per yarn row: ``(mesh, system, thread)``.

    Parameters
    ----------
    tile : weave.tile.Tile
    half : int
        Tiles on each side of the central one (the patch is ``2 half + 1`` tiles square).
    """
    lx, ly = (float(v) for v in tile.period)
    shifts = np.arange(-half, half + 1)
    out = []
    for yarn in tile.yarns:
        along = 0 if yarn.system == "weft" else 1  # weft runs along x, warp along y
        length = (lx, ly)[along]
        caps = np.asarray(yarn.cap_faces, dtype=np.int64)
        low, high = _cap_side(yarn.mesh, caps, along, length)
        body = np.setdiff1d(np.arange(len(yarn.mesh.faces)), caps)
        v = np.asarray(yarn.mesh.vertices, dtype=np.float64)
        f = np.asarray(yarn.mesh.faces, dtype=np.int64)
        for across in shifts:  # one long yarn per row of tiles
            verts, faces = [], []
            for k, a in enumerate(shifts):
                keep = np.concatenate([body, low if k == 0 else [], high if k == len(shifts) - 1 else []])
                shift = np.zeros(3)
                shift[along] = a * length
                shift[1 - along] = across * (ly, lx)[along]
                faces.append(f[keep.astype(np.int64)] + len(v) * k)
                verts.append(v + shift)
            mesh = trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False, validate=False)
            out.append((mesh, yarn.system, int(yarn.thread)))
    return out


def _frame_up(d: np.ndarray) -> list:
    """An up vector not parallel to ``d``: the coordinate axis least aligned with it."""
    axis = int(np.argmin(np.abs(d)))
    up = [0.0, 0.0, 0.0]
    up[axis] = 1.0
    return up


def sensor_to_world(mi, camera_dir, period, film_tiles: int, centre=(0.0, 0.0, 0.0)):
    """Orthographic sensor transform: looks at ``centre`` (mm) from ``camera_dir``, film over the tiles.

    The square film spans ``[-s_x, s_x] × [-s_y, s_y]`` in camera space (Mitsuba's
    orthographic camera maps the film to [-1, 1]² scaled by ``to_world``, for a square
    film); camera x is horizontal (perpendicular to z and the view direction), so its
    footprint on the sample plane is ``2 s_x / sin(elevation)`` = ``film_tiles L_x``.
    Cameras must lie in the xz-plane (the OGM-3 preset's camera azimuth 0).
    """
    c = np.asarray(camera_dir, dtype=float)
    if abs(c[1]) > 1e-9:
        raise ValueError("the film covers whole tiles only for cameras in the xz-plane (azimuth 0 or 180)")
    sin_e = abs(c[2])
    sx = 0.5 * film_tiles * float(period[0]) * sin_e
    sy = 0.5 * film_tiles * float(period[1])
    centre = np.asarray(centre, dtype=float)
    look = mi.ScalarTransform4f().look_at(origin=(centre + CAMERA_DISTANCE_MM * c).tolist(), target=centre.tolist(),
                                          up=[0.0, 1.0, 0.0])
    return look @ mi.ScalarTransform4f().scale([sx, sy, 1.0])


def emitter_to_world(mi, light_dir):
    """Directional emitter transform: it travels along ``-light_dir`` (its local +z)."""
    d = -np.asarray(light_dir, dtype=float)
    return mi.ScalarTransform4f().look_at(origin=[0.0, 0.0, 0.0], target=d.tolist(), up=_frame_up(d))


def build_volpath_scene(tile, optics: dict, *, margin_mm: float = DEFAULT_MARGIN_MM, film_tiles: int = 1,
                        resolution: int = 32) -> VolpathScene:
    """The replicated patch of ``tile`` as a volpath scene (module docstring).

    Parameters
    ----------
    tile : weave.tile.Tile
    optics : dict of str -> sim.optics.YarnOptics
        Media of the ``"warp"`` and ``"weft"`` systems (σ_t in 1/mm: the scene is in mm).
    margin_mm : float
        Cloth around the film on every side; the patch grows by whole tiles to cover it.
    film_tiles : int
        Tiles per side under the film (a whole number).
    resolution : int
        Film pixels per side (square film).
    """
    lx, ly = (float(v) for v in tile.period)
    half = int(math.ceil(margin_mm / min(lx, ly) + 0.5 * (film_tiles - 1)))
    media = [(mesh, optics[system]) for mesh, system, _ in patch_meshes(tile, half)]
    centre = (0.5 * lx, 0.5 * ly, 0.5 * float(np.sum(tile.z_range)))
    return load_volpath_scene(media, tile.period, centre, half=half, film_tiles=film_tiles, resolution=resolution)


def slab_volpath_scene(optics, *, width_mm: float = 60.0, thickness_mm: float = 1.0,
                       resolution: int = 32) -> VolpathScene:
    """A homogeneous slab (one box, ``width_mm`` square, centred, z in [-thickness/2, thickness/2]).

    The film covers a 1 mm × 1 mm "tile" in the middle: the convention check against
    :func:`sim.slab.run_slab`.
    """
    box = trimesh.creation.box(extents=(width_mm, width_mm, thickness_mm))
    return load_volpath_scene([(box, optics)], np.array([1.0, 1.0]), (0.0, 0.0, 0.0), half=0, film_tiles=1,
                              resolution=resolution)


def load_volpath_scene(media, period, centre, *, half: int, film_tiles: int, resolution: int) -> VolpathScene:
    """Load closed meshes with index-matched media into Mitsuba with volpath, emitter and sensor.

    Parameters
    ----------
    media : list of (trimesh.Trimesh, sim.optics.YarnOptics)
        Closed, outward-oriented meshes (mm) and their interior media.
    period : (2,) float, mm
        The tile the film's footprint is measured in.
    centre : (3,) float, mm
        Where the camera looks.
    half, film_tiles, resolution
        See :class:`VolpathScene`.
    """
    import mitsuba as mi

    scene_dict = {
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": -1},
        "sensor": {"type": "orthographic", "near_clip": 1.0, "far_clip": 2 * CAMERA_DISTANCE_MM,
                   "to_world": sensor_to_world(mi, [0.0, 0.0, -1.0], period, film_tiles, centre),
                   "sampler": {"type": "independent", "sample_count": 1},
                   "film": {"type": "hdrfilm", "width": resolution, "height": resolution,
                            "rfilter": {"type": "box"}, "pixel_format": "luminance"}},
        "light": {"type": "directional", "irradiance": 1.0, "to_world": emitter_to_world(mi, [0.0, 0.0, 1.0])},
    }
    with tempfile.TemporaryDirectory() as tmp:
        for k, (mesh, o) in enumerate(media):
            path = Path(tmp) / f"medium{k}.ply"
            mesh.export(path, file_type="ply", encoding="binary")
            scene_dict[f"medium{k}"] = {
                "type": "ply", "filename": str(path), "face_normals": True,
                "bsdf": {"type": "null"},
                "interior": {"type": "homogeneous", "sigma_t": float(o.sigma_t_per_mm), "albedo": float(o.albedo),
                             "phase": {"type": "hg", "g": float(o.g)}},
            }
        scene = mi.load_dict(scene_dict)  # reads the PLY files now
    return VolpathScene(scene=scene, params=mi.traverse(scene), period=np.asarray(period, dtype=float),
                        centre=np.asarray(centre, dtype=float), half=half,
                        film_tiles=film_tiles, resolution=resolution,
                        triangles=int(sum(len(m.faces) for m, _ in media)))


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
