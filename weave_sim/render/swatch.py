"""The swatch: a flat piece of the fabric held against the sun, from the fitted BSSTDF or from its yarns.

What ``weave-sim render --scene swatch`` draws (:func:`render_swatch`). The cloth lies in the plane
z = 0 (weft along x, warp along y); the sun, a directional light of irradiance 1, shines on its
front from ``sun`` (elevation above the cloth, azimuth from the weft; default 60°, 0: 30° from the
normal); an orthographic camera behind it looks back at it from 40° off the normal (azimuth 0):
the configuration of ``bench/bench_closeup.py``, whose chart says when the fitted model is enough.

The viewing distance ``d`` is that of a camera with the curtain scene's field of view (62° across
the image width W), so a pixel covers ``p = 2 d tan(31°) / W`` of the cloth (mm; the film covers
``W p × H p``). Where a pixel covers less than :data:`CLOSE_UP_TILES_PER_PIXEL` of a tile, the
camera resolves the yarns and the fitted model, uniform by construction, is no longer the image:
with ``close_up=True`` the swatch is then the yarn-level cloth (:mod:`weave_sim.render.yarn_level`: the
draft's tile replicated under the film, volumetric yarns, Mitsuba's ``volpath``); elsewhere, and
always without ``close_up``, it is a rectangle with the ``weave_bsstdf`` plugin. The result says
which and why. A pixel of either reads radiance ``f E |cos ϑ_i|`` averaged over its footprint (the
unscattered beam is not in view: the camera is off the straight-through direction).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from weave.errors import InputError

#: Sun over the swatch: elevation above the cloth and azimuth from the weft, degrees.
SWATCH_SUN = (60.0, 0.0)
#: The camera behind the swatch: elevation above the cloth (its back), azimuth, degrees.
SWATCH_CAMERA = (50.0, 0.0)
#: Horizontal field of view the viewing distance refers to (the curtain scene's camera), degrees.
FIELD_OF_VIEW_DEG = 62.0
#: Below this pixel footprint (tiles per pixel) the camera resolves the yarns: from
#: bench/bench_closeup.py's chart, where the yarn-level image's error against the fitted model falls
#: to the fit's own bias (about half a tile per pixel for plain.wif).
CLOSE_UP_TILES_PER_PIXEL = 0.5
#: Most triangles the yarn-level bands may have (about 1.5 GB with Embree's tree, as sim's 4 GB budget allows).
MAX_CLOSE_UP_TRIANGLES = 12_000_000
#: Mean of the PNG (the EXR keeps the radiance): a swatch is exposed by its own mean.
PNG_MEAN = 0.45


@dataclass
class SwatchResult:
    """What :func:`render_swatch` wrote and chose.

    Attributes
    ----------
    files : list of str
    level : {"yarns", "model"}
        The yarn-level cloth or the fitted BSSTDF.
    reason : str
        Why, in words (the footprint against :data:`CLOSE_UP_TILES_PER_PIXEL`).
    footprint_mm : float
        Cloth under one pixel, mm.
    tiles_per_pixel : float
        The footprint over the tile's longer side (NaN without a draft).
    mean_radiance : float
        Mean pixel value of the EXR (E = 1: f |cos ϑ_i| averaged over the film).
    seconds : dict
    triangles : int
        Triangles of the yarn-level rows (0 for the model).
    notes : list of str
        How the yarn-level cloth draws yarns of SGGX fibres
        (:func:`weave_sim.render.fibre_media.fibre_notes`; empty for HG yarns and for the model).
    """

    files: list = field(default_factory=list)
    level: str = "model"
    reason: str = ""
    footprint_mm: float = 0.0
    tiles_per_pixel: float = math.nan
    mean_radiance: float = 0.0
    seconds: dict = field(default_factory=dict)
    triangles: int = 0
    notes: list = field(default_factory=list)


def footprint_mm(distance_m: float, width_px: int, fov_deg: float = FIELD_OF_VIEW_DEG) -> float:
    """Cloth under one pixel (mm) for a camera ``distance_m`` away whose ``width_px`` pixels span ``fov_deg``."""
    return 2000.0 * float(distance_m) * math.tan(math.radians(fov_deg) / 2.0) / int(width_px)


def choose_level(footprint: float, tile_mm: float | None, close_up: bool) -> tuple[str, str]:
    """``("yarns" | "model", why)`` for a pixel footprint (mm) and tile size (mm; None: no draft)."""
    if tile_mm is None:
        return "model", "no draft to build yarns from: the fitted model"
    tiles = footprint / tile_mm
    where = (f"a pixel covers {tiles:.3g} of the {tile_mm:.3g} mm tile "
             f"({'below' if tiles < CLOSE_UP_TILES_PER_PIXEL else 'at or above'} the {CLOSE_UP_TILES_PER_PIXEL} "
             "from which the fitted model suffices: bench/bench_closeup.py)")
    if tiles >= CLOSE_UP_TILES_PER_PIXEL:
        return "model", f"{where}: the fitted model"
    if close_up:
        return "yarns", f"{where}: the camera resolves the yarns, so the yarn-level cloth"
    return "model", f"{where}: the camera resolves the yarns; --close-up renders them"


def swatch_sensor(mi, camera_dir, width: int, height: int, footprint: float, centre=(0.0, 0.0, 0.0),
                  spp: int = 1) -> dict:
    """Orthographic sensor behind the cloth, looking at ``centre`` from ``camera_dir`` (in the xz-plane),
    whose film covers ``width × footprint`` along x and ``height × footprint`` along y of the cloth.

    Mitsuba's orthographic camera maps the film to x in [-1, 1], y in [-1/a, 1/a] (a = W / H) in
    camera space, scaled by ``to_world``; camera x is horizontal, so it is foreshortened by
    |cos ϑ_o| on the cloth, camera y runs along the cloth's y.
    """
    c = np.asarray(camera_dir, dtype=float)
    if abs(c[1]) > 1e-9:
        raise ValueError("the swatch camera lies in the xz-plane (azimuth 0 or 180)")
    half_x = 0.5 * width * footprint * abs(c[2])
    half_y = 0.5 * height * footprint
    # the cloth under the film is tilted against it: its depth spans ± the film's size about the centre
    distance = 10.0 + (width + height) * footprint
    centre = np.asarray(centre, dtype=float)
    T = mi.ScalarTransform4f
    look = T().look_at(origin=(centre + distance * c).tolist(), target=centre.tolist(), up=[0.0, 1.0, 0.0])
    return {"type": "orthographic", "near_clip": 1.0, "far_clip": 2.0 * distance,
            "to_world": look @ T().scale([half_x, half_y * width / height, 1.0]),
            "film": {"type": "hdrfilm", "width": int(width), "height": int(height), "rfilter": {"type": "box"},
                     "pixel_format": "luminance" if "mono" in mi.variant() else "rgb"},
            "sampler": {"type": "independent", "sample_count": int(spp)}}


def model_scene(mi, bsdf_spec: dict, light_dir, camera_dir, width: int, height: int, footprint: float,
                spp: int = 1) -> dict:
    """The swatch as a rectangle with ``bsdf_spec``, direct light only (a ``mi.load_dict`` dictionary)."""
    from weave_sim.render.scenes import swatch_scene

    return swatch_scene(mi, bsdf_spec, light_dir, camera_dir,
                        sensor=swatch_sensor(mi, camera_dir, width, height, footprint, spp=spp),
                        extent=2.0 * footprint * max(width, height) + 1.0)


def yarn_scene(mi, tile, optics: dict, light_dir, camera_dir, width: int, height: int, footprint: float,
               spp: int = 1, channel_albedo: dict | None = None, surface=None) -> tuple[dict, int]:
    """The swatch as the yarn-level cloth under the film (:func:`weave_sim.render.yarn_level.instanced_patch`,
    its yarns behind ``surface``, a :class:`sim.optics.Surface`, where given): ``(scene dictionary,
    triangles)``; its centre is a tile's centre at the cloth's mid-plane."""
    from weave_sim.render.yarn_level import DEFAULT_MARGIN_MM, emitter_to_world, instanced_patch, patch_triangles

    lx, ly = (float(v) for v in tile.period)
    # rays from 40° reach the cloth's planes a little off the film's footprint: the margin covers it
    reach = (0.5 * width * footprint + DEFAULT_MARGIN_MM, 0.5 * height * footprint + DEFAULT_MARGIN_MM)
    half = (int(math.ceil(reach[0] / lx)), int(math.ceil(reach[1] / ly)))
    triangles = patch_triangles(tile, half)
    if triangles > MAX_CLOSE_UP_TRIANGLES:
        raise InputError(f"the close-up covers {2 * half[0] + 1} × {2 * half[1] + 1} tiles ({triangles / 1e6:.3g} M "
                         f"triangles, over the {MAX_CLOSE_UP_TRIANGLES / 1e6:.3g} M a render may hold): lower "
                         "--resolution or --distance", section="--close-up")
    centre = (0.5 * lx, 0.5 * ly, 0.5 * float(np.sum(tile.z_range)))
    scene = {"type": "scene", "integrator": {"type": "volpath", "max_depth": -1},
             "sensor": swatch_sensor(mi, camera_dir, width, height, footprint, centre, spp),
             "light": {"type": "directional", "irradiance": 1.0, "to_world": emitter_to_world(mi, light_dir)},
             **instanced_patch(mi, tile, optics, half, channel_albedo, surface)}
    return scene, triangles


def render_swatch(output, transmission=None, reflection=None, *, fabric=None,
                  optics: dict | None = None, distance_m: float = 0.3, close_up: bool = False,
                  resolution=(640, 480), spp: int = 64, sun=SWATCH_SUN, variant: str | None = None,
                  seed: int = 0) -> SwatchResult:
    """Render the swatch (module docstring) and write OUT.png and OUT.exr.

    Parameters
    ----------
    output : str or Path
        ``*.png`` (exposed so that its mean is :data:`PNG_MEAN`), with ``*.exr`` beside it (radiance, E = 1).
    transmission, reflection
        The fitted model's PARAMS.json (:func:`weave_sim.render.render_scene.plugin_spec`; the unscattered part is
        never in view).
    fabric : weave.draft.Draft, str or Path, optional
        The draft the fit is of: its tile sizes the footprint in tiles and builds the yarn-level cloth.
    optics : dict, optional
        The yarns' optics as the sweep used them (:func:`sim.pipeline.prepare_fabric`'s ``optics``);
        default the draft's.
    distance_m : float
        Viewing distance, m (> 0), of a camera with the curtain's 62° field of view.
    close_up : bool
        Render the yarns where the camera resolves them (:func:`choose_level`).
    resolution, spp, variant, seed
        As :func:`weave_sim.render.render_scene.render_fabric`.
    sun : (elevation, azimuth), degrees
        The light over the swatch's front (elevation above the cloth, azimuth from the weft).
    """
    from weave_sim.render.images import sibling, to_srgb8, write_exr, write_png
    from weave_sim.render.model_terms import is_colour_fit
    from weave_sim.render.render_scene import DEFAULT_VARIANT, check_render_options, plugin_spec, render_passes
    from sim.variant import set_variant
    from weave.frame import direction

    output = Path(output)
    if output.suffix.lower() != ".png":
        raise InputError("the render is written as PNG (with EXR beside it): name it *.png", file=str(output),
                         section="-o")
    width, height = check_render_options(resolution, spp, 1, 1.0)
    if not (math.isfinite(distance_m) and distance_m > 0):
        raise InputError(f"--distance {distance_m} must be a positive distance in metres", section="--distance")
    elevation, azimuth = (float(v) for v in sun)
    if not 0 < elevation <= 90:
        raise InputError(f"--sun elevation {elevation} must lie in (0, 90] over the swatch", section="--sun")
    clock = time.perf_counter()
    mi = set_variant(variant or DEFAULT_VARIANT)
    from weave_sim.render.bsdf import register

    register()
    result = SwatchResult(footprint_mm=footprint_mm(distance_m, width))
    tile_mm = None
    if fabric is not None:
        from weave.geometry import draft_tile_inputs
        from weave.wif import read_wif

        fabric = read_wif(fabric) if isinstance(fabric, (str, Path)) else fabric
        # the tile's period (the minimal repeat's spacings) without building it: the model path needs no yarns
        repeat, _ = draft_tile_inputs(fabric)
        tile_mm = float(max(np.sum(repeat.warp_spacing_mm), np.sum(repeat.weft_spacing_mm)))
        result.tiles_per_pixel = result.footprint_mm / tile_mm
    result.level, result.reason = choose_level(result.footprint_mm, tile_mm, close_up)
    light, camera = direction(elevation, azimuth), direction(*SWATCH_CAMERA, back=True)
    spec = plugin_spec(transmission, reflection)
    if result.level == "yarns":
        from sim.pipeline import prepare_fabric

        prepared = prepare_fabric(fabric, optics=optics, variant=mi.variant())
        # an rgb variant's prepared fabric carries the draft's per-thread colours
        albedo = prepared.channel_albedo if is_colour_fit(transmission) else None
        scene_dict, result.triangles = yarn_scene(mi, prepared.tile, prepared.optics, light, camera, width, height,
                                                  result.footprint_mm, channel_albedo=albedo,
                                                  surface=prepared.scene.surface)
        from weave_sim.render.fibre_media import fibre_notes

        result.notes = fibre_notes(prepared.optics)
    else:
        scene_dict = model_scene(mi, spec, light, camera, width, height, result.footprint_mm)
    scene = mi.load_dict(scene_dict)
    result.seconds["load"] = time.perf_counter() - clock
    t0 = time.perf_counter()
    image = render_passes(mi, scene, mi.traverse(scene), seed * spp, spp)
    result.seconds["render"] = time.perf_counter() - t0
    result.mean_radiance = float(np.mean(image, dtype=np.float64))
    write_exr(sibling(output, ".exr"), image)
    write_png(output, to_srgb8(image, PNG_MEAN / max(result.mean_radiance, 1e-12)))
    result.files = [str(output), str(sibling(output, ".exr"))]
    result.seconds["total"] = time.perf_counter() - clock
    return result
