"""Scenes for the fitted BSSTDF: a flat swatch (checks, close views) and a curtain in a room.

Units: metres; z is up. The room is a closed box, 4 m wide (x ∈ [−2, 2]), 4.5 m deep
(y ∈ [0, 4.5]), 2.7 m high, with a window 1.6 m × 1.5 m in the wall y = 0 (sill at 0.7 m);
outside is the sky (a constant emitter) and the sun (directional), which reach the room only
through the window and the curtain. The curtain hangs 7 cm inside the window, pleated by
``folds`` sinusoidal folds across its width; its mesh's u runs across the width (the weft)
and v down its height (the warp), so the plugin's weft-along-x frame follows the cloth, and
its front (+normal) faces the window. ``sway`` bends the folds and swings the hem: frames
update the vertex positions in place (:func:`curtain_vertices`, ``mi.traverse``).

The sun is given by elevation above the horizon and azimuth from the window's normal
(degrees; azimuth 0 shines straight in, positive from +x).

Two lightings share the room, the curtain and the camera (:data:`LIGHTINGS`): ``day``, the sun and
the sky through the window, the curtain back-lit (seen in its transmission); ``evening``, the
window dark but for a faint night sky, a warm lamp beside the curtain on the room side and
a panel light on the ceiling lighting the room side of the curtain, seen in its reflection
(:func:`evening_lights`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ROOM = {"width": 4.0, "depth": 4.5, "height": 2.7}
WINDOW = {"x": (-0.8, 0.8), "z": (0.7, 2.2)}
CURTAIN = {"x": (-1.0, 1.0), "z": (0.5, 2.5), "y": 0.07, "fold_depth": 0.045}
#: Grid of the curtain mesh (across, down): fine enough that folds are smooth at 640 × 480.
CURTAIN_GRID = (160, 80)
#: The lightings of :func:`curtain_scene`.
LIGHTINGS = ("day", "evening")
#: Evening: a warm lamp (a small sphere, 2700 K-like linear RGB) beside the curtain on the room side,
#: a 0.8 m square panel in the ceiling (warm white) and a faint night sky (radiance) beyond the window.
LAMP = {"center": [-1.55, 1.1, 1.25], "radius": 0.09, "radiance": [28.0, 17.0, 8.0]}
CEILING_LIGHT = {"center": [0.0, 2.0, 2.69], "size": 0.8, "radiance": [3.2, 2.9, 2.4]}
NIGHT_SKY = [0.004, 0.006, 0.012]


@dataclass(frozen=True)
class Sun:
    """The sun: elevation and azimuth (degrees) and irradiance (W m⁻², any unit: images are relative)."""

    elevation_deg: float = 35.0
    azimuth_deg: float = 20.0
    irradiance: float = 6.0

    def direction(self) -> np.ndarray:
        """Unit vector the sunlight travels along (into the room: +y, downwards)."""
        e, a = math.radians(self.elevation_deg), math.radians(self.azimuth_deg)
        return np.array([math.cos(e) * math.sin(a), math.cos(e) * math.cos(a), -math.sin(e)])


def curtain_vertices(folds: int = 7, sway: float = 0.0, grid=CURTAIN_GRID) -> tuple:
    """(positions (n, 3), uv (n, 2), faces (m, 3)) of the pleated curtain at ``sway`` in [−1, 1]."""
    nu, nv = grid
    u = np.linspace(0.0, 1.0, nu)
    v = np.linspace(0.0, 1.0, nv)
    uu, vv = np.meshgrid(u, v)  # (nv, nu); v = 0 at the rod, 1 at the hem
    x0, x1 = CURTAIN["x"]
    z0, z1 = CURTAIN["z"]
    depth = CURTAIN["fold_depth"] * (1.0 + 0.35 * sway * vv)
    phase = 2.0 * math.pi * folds * uu + 0.6 * sway * vv ** 2
    x = x0 + (x1 - x0) * uu
    y = CURTAIN["y"] + depth * np.sin(phase) + 0.06 * np.abs(sway) * vv ** 2  # the hem swings into the room
    z = z1 - (z1 - z0) * vv
    positions = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    uv = np.stack([uu, vv], axis=-1).reshape(-1, 2)
    idx = np.arange(nu * nv).reshape(nv, nu)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    # winding so that the normal points towards the window (−y): the curtain's front faces outside
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)])
    return positions, uv, faces


def curtain_extent_mm(folds: int = 7, grid=CURTAIN_GRID) -> tuple[float, float]:
    """The hanging curtain's cloth size, mm: (along u, across the width and round the folds; along v,
    its height). A texture of the fabric at its real scale repeats this many millimetres over
    u, v in [0, 1] (:mod:`weave_sim.render.texture`)."""
    positions, _, _ = curtain_vertices(folds, 0.0, grid)
    rows = positions.reshape(grid[1], grid[0], 3)
    across = float(np.linalg.norm(np.diff(rows[0], axis=0), axis=1).sum())
    down = float(np.linalg.norm(np.diff(rows[:, 0], axis=0), axis=1).sum())
    return 1000.0 * across, 1000.0 * down


def _curtain_mesh(mi, bsdf, folds: int, sway: float):
    import drjit as dr

    positions, uv, faces = curtain_vertices(folds, sway)
    props = mi.Properties()
    props["bsdf"] = bsdf
    mesh = mi.Mesh("curtain", len(positions), len(faces), props, has_vertex_normals=True, has_vertex_texcoords=True)
    params = mi.traverse(mesh)
    params["vertex_texcoords"] = dr.ravel(mi.Point2f(uv.T.astype(np.float32)))
    params["faces"] = dr.ravel(mi.Vector3u(faces.T.astype(np.uint32)))
    params.update(curtain_shape_buffers(mi, positions, faces))
    return mesh


def curtain_shape_buffers(mi, positions: np.ndarray, faces: np.ndarray, prefix: str = "") -> dict:
    """The curtain mesh's ``vertex_positions`` and ``vertex_normals`` (:func:`vertex_normals`) as
    ``mi.traverse`` values, keys prefixed (``"curtain."`` in a scene's parameters)."""
    import drjit as dr

    return {f"{prefix}vertex_positions": dr.ravel(mi.Point3f(positions.T.astype(np.float32))),
            f"{prefix}vertex_normals": dr.ravel(mi.Normal3f(vertex_normals(positions, faces).T.astype(np.float32)))}


def vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit vertex normals (n, 3): the sum of the adjacent faces' area-weighted normals.

    Computed here in a fixed order, not by Mitsuba's ``recompute_vertex_normals``, whose
    parallel atomic sums round the last bit differently from run to run.
    """
    p = np.asarray(positions, dtype=np.float64)
    face_normal = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    normals = np.zeros_like(p)
    for corner in range(3):
        np.add.at(normals, faces[:, corner], face_normal)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)


def _box_face(mi, center, size, normal_axis: str, flip: bool, bsdf):
    """A rectangle of ``size`` (two lengths) centred at ``center``, normal along ±``normal_axis``."""
    T = mi.ScalarTransform4f
    rot = {"x": T().rotate([0, 1, 0], 90), "y": T().rotate([1, 0, 0], -90), "z": T()}[normal_axis]
    if flip:
        rot = T().rotate([0, 0, 1] if normal_axis != "z" else [1, 0, 0], 180) @ rot
    return {"type": "rectangle", "to_world": T().translate(center) @ rot @ T().scale([size[0] / 2, size[1] / 2, 1]),
            "bsdf": bsdf}


def _room(mi, wall_reflectance: float = 0.6, floor_reflectance: float = 0.35) -> dict:
    """The room's walls, floor and ceiling (diffuse), the window wall made of four panels."""
    w, dpt, h = ROOM["width"], ROOM["depth"], ROOM["height"]
    wall = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [wall_reflectance] * 3}}
    floor = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [floor_reflectance, 0.9 * floor_reflectance,
                                                                          0.75 * floor_reflectance]}}
    (wx0, wx1), (wz0, wz1) = WINDOW["x"], WINDOW["z"]
    parts = {
        "floor": _box_face(mi, [0, dpt / 2, 0], [w, dpt], "z", False, floor),
        "ceiling": _box_face(mi, [0, dpt / 2, h], [w, dpt], "z", True, wall),
        "back": _box_face(mi, [0, dpt, h / 2], [w, h], "y", True, wall),
        "left": _box_face(mi, [-w / 2, dpt / 2, h / 2], [h, dpt], "x", False, wall),  # local x -> world z
        "right": _box_face(mi, [w / 2, dpt / 2, h / 2], [h, dpt], "x", True, wall),
        # the window wall (y = 0) around the opening
        "wall_below": _box_face(mi, [0, 0, wz0 / 2], [w, wz0], "y", False, wall),
        "wall_above": _box_face(mi, [0, 0, (wz1 + h) / 2], [w, h - wz1], "y", False, wall),
        "wall_left": _box_face(mi, [(wx0 - w / 2) / 2, 0, (wz0 + wz1) / 2], [wx0 + w / 2, wz1 - wz0], "y", False, wall),
        "wall_right": _box_face(mi, [(wx1 + w / 2) / 2, 0, (wz0 + wz1) / 2], [w / 2 - wx1, wz1 - wz0], "y", False, wall),
    }
    for part in parts.values():  # walls seen from inside and outside alike
        part["bsdf"] = {"type": "twosided", "bsdf": part["bsdf"]}
    return parts


def day_lights(mi, sun: Sun = Sun(), sky: float = 0.6) -> dict:
    """Day: the sun (directional) and the sky (a constant emitter), reaching the room through the window."""
    return {"sun": {"type": "directional", "direction": sun.direction().tolist(),
                    "irradiance": {"type": "rgb", "value": [sun.irradiance] * 3}},
            "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.55 * sky, 0.7 * sky, sky]}}}


def evening_lights(mi) -> dict:
    """Evening: the :data:`LAMP` (a spherical area emitter), the :data:`CEILING_LIGHT` (a rectangle facing
    down, just under the ceiling) and the :data:`NIGHT_SKY` through the window; no sun."""
    T = mi.ScalarTransform4f
    half = CEILING_LIGHT["size"] / 2
    return {"lamp": {"type": "sphere", "center": LAMP["center"], "radius": LAMP["radius"],
                     "emitter": {"type": "area", "radiance": {"type": "rgb", "value": LAMP["radiance"]}}},
            "ceiling_light": {"type": "rectangle",
                              "to_world": T().translate(CEILING_LIGHT["center"]) @ T().rotate([1, 0, 0], 180)
                              @ T().scale([half, half, 1]),
                              "emitter": {"type": "area", "radiance": {"type": "rgb",
                                                                       "value": CEILING_LIGHT["radiance"]}}},
            "sky": {"type": "constant", "radiance": {"type": "rgb", "value": NIGHT_SKY}}}


def curtain_scene(mi, bsdf_spec: dict, *, width: int = 640, height: int = 480, spp: int = 64,
                  sun: Sun = Sun(), sky: float = 0.6, folds: int = 7, sway: float = 0.0, max_depth: int = 6,
                  lighting: str = "day") -> dict:
    """The curtain room as a ``mi.load_dict`` dictionary (a variant must be set, the plugin registered),
    lit by ``lighting`` (:data:`LIGHTINGS`: :func:`day_lights` with ``sun`` and ``sky``, or
    :func:`evening_lights`)."""
    if lighting not in LIGHTINGS:
        raise ValueError(f"lighting must be one of {', '.join(LIGHTINGS)}, not {lighting!r}")
    T = mi.ScalarTransform4f
    bsdf = mi.load_dict(bsdf_spec)
    lights = day_lights(mi, sun, sky) if lighting == "day" else evening_lights(mi)
    scene = {
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": max_depth},  # shadow rays pass the Null (ballistic) part
        "sensor": {"type": "perspective", "fov": 62.0,
                   "to_world": T().look_at(origin=[1.35, 4.1, 1.45], target=[-0.1, 0.6, 1.05], up=[0, 0, 1]),
                   # box: a sample lands in its own pixel only, so a pass of 1 spp has no racing
                   # accumulations and the image is the same bytes on every run (render_scene.render_passes)
                   "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp}},
        **lights,
        "curtain": _curtain_mesh(mi, bsdf, folds, sway),
        **_room(mi),
    }
    return scene


def swatch_scene(mi, bsdf_spec: dict, light_dir, camera_dir, *, size: int = 8, spp: int = 4,
                 irradiance: float = 1.0, sensor: dict | None = None, extent: float = 10.0) -> dict:
    """A flat swatch in the plane z = 0 (u along x: weft), ``extent`` on each side of the origin, lit by a
    directional light from ``light_dir`` and seen by an orthographic camera from ``camera_dir`` (unit vectors
    from the swatch, local frame; or ``sensor``, a sensor dictionary), direct light only. Each pixel then
    reads f(ω_i, ω_o) · E · |cos ϑ_i| (the BSSTDF of docs/formats.md)."""
    T = mi.ScalarTransform4f
    camera_dir = np.asarray(camera_dir, dtype=float)
    up = [0, 0, 1] if abs(camera_dir[2]) < 0.99 else [0, 1, 0]
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 2},
        "sensor": sensor or {
            "type": "orthographic",
            "to_world": T().look_at(origin=(5.0 * camera_dir).tolist(), target=[0, 0, 0], up=up)
            @ T().scale([0.05, 0.05, 1]),
            "film": {"type": "hdrfilm", "width": size, "height": size, "rfilter": {"type": "box"},
                     "pixel_format": "luminance" if "mono" in mi.variant() else "rgb"},
            "sampler": {"type": "independent", "sample_count": spp}},
        "light": {"type": "directional", "direction": (-np.asarray(light_dir, dtype=float)).tolist(),
                  "irradiance": {"type": "rgb", "value": [irradiance] * 3}},
        "swatch": {"type": "rectangle", "to_world": T().scale([extent, extent, 1.0]), "bsdf": bsdf_spec},
    }
