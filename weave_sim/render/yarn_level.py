"""The yarn-level cloth in Mitsuba 3: volumetric yarns of the replicated tile, for ``volpath``.

What the fitted BSSTDF stands in for: the render of a close-up (``weave-sim render --scene swatch
--close-up``, :mod:`weave_sim.render.swatch`) and the baseline estimator of the benchmarks
(``bench/volpath_baseline.py``: Mitsuba 3's own ``volpath`` integrator, one render per
configuration). Lengths in mm, the tile's frame (weft along x, warp along y, light on +z).

The cloth is a replicated patch of tiles. Every yarn row of the patch is one closed mesh
(:func:`row_meshes`): the open copies of the yarn along its own axis (caps dropped), closed by
the two caps at the patch's ends, so that a ray running along a yarn never crosses a pair of
coincident cap faces (on which Mitsuba's medium tracking would lose its place). Each mesh has a
``null`` BSDF (index-matched boundary; in the close-up's :func:`instanced_patch` ``roughdielectric``
where the yarns have a dielectric surface, :func:`surface_bsdf`) and an ``interior`` ``homogeneous`` medium
(:func:`yarn_medium`)
with an ``hg`` phase function, or for a yarn of SGGX fibres (``Fibre Model = sggx``) the fibre phase
plugin of :mod:`weave_sim.render.fibre_media` (direction-dependent σ_t, specular flakes: the
tracer's medium, with one fibre axis per yarn); the gaps are vacuum. The rows across are either copies
(:func:`patch_meshes`: a small patch) or instances of one row (:func:`instanced_patch`: Mitsuba's
``shapegroup`` and ``instance``, so that the scene holds one row of tiles per yarn of the tile
however many rows the film needs; media inside instances render the same as copies).

A configuration (light direction ω_i, camera direction ω_o) is rendered with

* a ``directional`` emitter of irradiance E = 1 travelling along ``-ω_i``, and
* an ``orthographic`` sensor looking at the patch's centre from ``ω_o``, whose square
  film covers exactly ``film_tiles × film_tiles`` tiles in the middle of the patch: the
  film is ``film_tiles·L_x·|cos(polar_o)|`` wide across the plane of the camera (the film's
  footprint on any plane z = c is ``film_tiles·L_x`` long in x, because parallel rays at
  polar angle polar_o from the normal stretch it by 1 / |cos(polar_o)|) and ``film_tiles·L_y``
  high along y.
  The radiance along parallel rays is periodic in their lateral offset, so the pixel mean
  is the tile average (docs/formats.md: the beam covers the tile uniformly).

The directional emitter is a delta in direction, so the camera never sees the unscattered beam
(unless it looks along it): the render is the scattered part.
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


def along_axis(system: str) -> int:
    """The axis a yarn of ``system`` runs along: 0 (x) for the weft, 1 (y) for the warp."""
    return 0 if system == "weft" else 1


def row_meshes(tile, shifts, system: str | None = None) -> list[tuple[trimesh.Trimesh, str, int]]:
    """One closed mesh per yarn of the tile (of ``system``, if given): its copies at ``shifts`` (whole
    tiles, consecutive) along its own axis joined into one long yarn, capped at both ends:
    ``(mesh, system, thread)``."""
    shifts = np.asarray(shifts)
    out = []
    for yarn in tile.yarns:
        if system is not None and yarn.system != system:
            continue
        along = along_axis(yarn.system)
        length = float(tile.period[along])
        caps = np.asarray(yarn.cap_faces, dtype=np.int64)
        low, high = _cap_side(yarn.mesh, caps, along, length)
        body = np.setdiff1d(np.arange(len(yarn.mesh.faces)), caps)
        v = np.asarray(yarn.mesh.vertices, dtype=np.float64)
        f = np.asarray(yarn.mesh.faces, dtype=np.int64)
        verts, faces = [], []
        for k, a in enumerate(shifts):
            keep = np.concatenate([body, low if k == 0 else [], high if k == len(shifts) - 1 else []])
            shift = np.zeros(3)
            shift[along] = a * length
            faces.append(f[keep.astype(np.int64)] + len(v) * k)
            verts.append(v + shift)
        mesh = trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False, validate=False)
        out.append((mesh, yarn.system, int(yarn.thread)))
    return out


def patch_meshes(tile, half: int) -> list[tuple[trimesh.Trimesh, str, int]]:
    """Closed yarn meshes of the replicated patch, one per yarn row: ``(mesh, system, thread)``.

    Parameters
    ----------
    tile : weave.tile.Tile
    half : int
        Tiles on each side of the central one (the patch is ``2 half + 1`` tiles square).
    """
    shifts = np.arange(-half, half + 1)
    out = []
    for mesh, system, thread in row_meshes(tile, shifts):
        across = 1 - along_axis(system)
        for a in shifts:  # one long yarn per row of tiles
            shift = np.zeros(3)
            shift[across] = a * float(tile.period[across])
            out.append((trimesh.Trimesh(mesh.vertices + shift, mesh.faces, process=False, validate=False),
                        system, thread))
    return out


#: Most instances per yarn system in :func:`instanced_patch`: tracing Mitsuba's ``volpath`` costs
#: about the square of the shapes in the scene (each a target of its virtual calls: 0.7 s with 36
#: instances, 36 s with 228), so rows are gathered into bands and the bands instanced.
MAX_INSTANCES_PER_SYSTEM = 8


def _bands(half: tuple, system: str) -> tuple[int, int, int]:
    """(tiles along a row, rows per band, bands) of ``system`` for ``half = (hx, hy)`` tiles each side."""
    along = along_axis(system)
    n_along, n_across = 2 * half[along] + 1, 2 * half[1 - along] + 1
    per_band = int(math.ceil(n_across / MAX_INSTANCES_PER_SYSTEM))
    return n_along, per_band, int(math.ceil(n_across / per_band))


def patch_triangles(tile, half) -> int:
    """Triangles of the bands :func:`instanced_patch` builds for ``half = (hx, hy)`` tiles each side."""
    total = 0
    for y in tile.yarns:
        n_along, per_band, _ = _bands(half, y.system)
        total += len(y.mesh.faces) * n_along * per_band
    return int(total)


def yarn_medium(optics, system: str, albedo=None) -> dict:
    """A ``homogeneous`` medium of one yarn of ``system`` (σ_t in 1/mm; ``albedo`` (3,) overrides it per
    channel) with an ``hg`` phase function, or for SGGX fibres
    :func:`weave_sim.render.fibre_media.fibre_phase` (its σ_t then depends on the direction)."""
    value = float(optics.albedo) if albedo is None else {"type": "rgb", "value": [float(a) for a in albedo]}
    if optics.fibres:
        from weave_sim.render.fibre_media import fibre_phase

        phase = fibre_phase(optics, system)
    else:
        phase = {"type": "hg", "g": float(optics.g)}
    return {"type": "homogeneous", "sigma_t": float(optics.sigma_t_per_mm), "albedo": value, "phase": phase}


def surface_bsdf(surface) -> dict:
    """The yarns' boundary BSDF (a ``mi.load_dict`` dictionary): ``null`` (index-matched), or where they have a
    dielectric surface (:class:`sim.optics.Surface`) Mitsuba's ``roughdielectric`` of the same index and GGX α
    (the tracer's :mod:`sim.dielectric` has its conventions)."""
    if surface is None:
        return {"type": "null"}
    return {"type": "roughdielectric", "int_ior": float(surface.index), "ext_ior": 1.0,
            "alpha": float(surface.roughness), "distribution": "ggx"}


def instanced_patch(mi, tile, optics: dict, half, channel_albedo: dict | None = None, surface=None) -> dict:
    """Scene entries of a patch of at least ``(2 hx + 1) × (2 hy + 1)`` tiles centred on the tile at the origin.

    Each yarn of the tile is a row :func:`row_meshes` ``2 h + 1`` tiles long; rows side by side are
    gathered into bands (:data:`MAX_INSTANCES_PER_SYSTEM`), each band one ``shapegroup`` instanced
    across. The media are ``optics[system]`` (:class:`sim.optics.YarnOptics`), or per thread
    ``channel_albedo[(system, thread)]`` (RGB albedos, rgb variants); one medium object per yarn system
    (per thread with colours), shared by all its shapes. The rows' boundary is :func:`surface_bsdf`'s
    (``surface``: a :class:`sim.optics.Surface` or None, index-matched).
    """
    T = mi.ScalarTransform4f
    boundary = mi.load_dict(surface_bsdf(surface))
    entries = {}
    for system in ("weft", "warp"):
        across = 1 - along_axis(system)
        period = float(tile.period[across])
        n_along, per_band, bands = _bands(half, system)
        rows = row_meshes(tile, np.arange(n_along) - n_along // 2, system)
        if channel_albedo is None:  # one medium: the system's rows as one mesh
            rows = [(trimesh.util.concatenate([m for m, _, _ in rows]), system, None)]
        group = {"type": "shapegroup"}
        for mesh, _, thread in rows:
            albedo = None if thread is None else channel_albedo[(system, thread)]
            medium = mi.load_dict(yarn_medium(optics[system], system, albedo))
            band = []
            for k in range(per_band):
                shift = np.zeros(3)
                shift[across] = k * period
                band.append(trimesh.Trimesh(mesh.vertices + shift, mesh.faces, process=False, validate=False))
            group[f"row{thread if thread is not None else ''}"] = mesh_shape(mi, trimesh.util.concatenate(band),
                                                                           boundary, medium)
        entries[f"group_{system}"] = group
        first = -half[across]
        for b in range(bands):
            offset = [0.0, 0.0, 0.0]
            offset[across] = (first + b * per_band) * period
            entries[f"{system}_band{b}"] = {"type": "instance", "shape": {"type": "ref", "id": f"group_{system}"},
                                            "to_world": T().translate(offset)}
    return entries


def mesh_shape(mi, mesh: trimesh.Trimesh, bsdf, medium):
    """A Mitsuba mesh of ``mesh`` (face normals) with the loaded ``bsdf`` and ``medium`` inside, from memory."""
    import drjit as dr

    props = mi.Properties()
    props["bsdf"] = bsdf
    props["interior"] = medium
    shape = mi.Mesh("yarn row", len(mesh.vertices), len(mesh.faces), props)
    params = mi.traverse(shape)
    params["vertex_positions"] = dr.ravel(mi.Point3f(np.asarray(mesh.vertices, dtype=np.float32).T))
    params["faces"] = dr.ravel(mi.Vector3u(np.asarray(mesh.faces, dtype=np.uint32).T))
    params.update()
    return shape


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
    media = [(mesh, optics[system], system) for mesh, system, _ in patch_meshes(tile, half)]
    centre = (0.5 * lx, 0.5 * ly, 0.5 * float(np.sum(tile.z_range)))
    return load_volpath_scene(media, tile.period, centre, half=half, film_tiles=film_tiles, resolution=resolution)


def slab_volpath_scene(optics, *, width_mm: float = 60.0, thickness_mm: float = 1.0,
                       resolution: int = 32) -> VolpathScene:
    """A homogeneous slab (one box, ``width_mm`` square, centred, z in [-thickness/2, thickness/2]).

    The film covers a 1 mm × 1 mm "tile" in the middle: the convention check against
    :func:`sim.slab.run_slab`. Fibres run as in :func:`sim.slab.slab_scene`'s, a weft yarn's.
    """
    box = trimesh.creation.box(extents=(width_mm, width_mm, thickness_mm))
    return load_volpath_scene([(box, optics, "weft")], np.array([1.0, 1.0]), (0.0, 0.0, 0.0), half=0, film_tiles=1,
                              resolution=resolution)


def load_volpath_scene(media, period, centre, *, half: int, film_tiles: int, resolution: int) -> VolpathScene:
    """Load closed meshes with index-matched media into Mitsuba with volpath, emitter and sensor.

    Parameters
    ----------
    media : list of (trimesh.Trimesh, sim.optics.YarnOptics, str)
        Closed, outward-oriented meshes (mm), their interior media and yarn systems (the fibre axis of
        SGGX yarns).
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
        for k, (mesh, o, system) in enumerate(media):
            path = Path(tmp) / f"medium{k}.ply"
            mesh.export(path, file_type="ply", encoding="binary")
            scene_dict[f"medium{k}"] = {"type": "ply", "filename": str(path), "face_normals": True,
                                        "bsdf": {"type": "null"}, "interior": yarn_medium(o, system)}
        scene = mi.load_dict(scene_dict)  # reads the PLY files now
    return VolpathScene(scene=scene, params=mi.traverse(scene), period=np.asarray(period, dtype=float),
                        centre=np.asarray(centre, dtype=float), half=half,
                        film_tiles=film_tiles, resolution=resolution,
                        triangles=int(sum(len(m.faces) for m, _, _ in media)))
