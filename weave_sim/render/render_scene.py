"""One call from fitted PARAMS.json files to a curtain (or swatch) still or animation.

:func:`render_fabric` is what ``weave-sim render`` runs: it builds the scene of
:mod:`weave_sim.render.scenes` with the ``weave_bsstdf`` plugin, renders it with Mitsuba's path tracer
and writes OUT.png and OUT.exr, denoised by default (:mod:`weave_sim.render.denoise`: the scene
rendered with albedo and normal buffers, OUT.noisy.exr the linear frame before denoising; the raw
frame is the same bytes as without denoising); with ``frames > 1`` the curtain sways and the sun moves across
``sun_sweep_deg`` of azimuth, each frame changing the loaded scene in place (``mi.traverse``
and ``update()``: the kernels compiled for the first frame are reused), written as OUT.mp4 and
OUT.webp beside the first frame's OUT.png.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from weave_sim.render.images import sibling, to_srgb8, write_exr, write_mp4, write_png, write_webp
from weave_sim.render.scenes import LIGHTINGS, Sun, curtain_scene, curtain_shape_buffers, curtain_vertices
from weave.errors import InputError

#: Exposure of the PNG, MP4 and WebP pixels (the EXR keeps radiance): one for every fabric.
EXPOSURE = 1.0
DEFAULT_VARIANT = "llvm_ad_rgb"


@dataclass
class RenderResult:
    """What :func:`render_fabric` wrote and how long it took (seconds)."""

    files: list = field(default_factory=list)
    seconds: dict = field(default_factory=dict)
    frames: int = 1


def plugin_spec(transmission=None, reflection=None, ballistic: str = "") -> dict:
    """The ``weave_bsstdf`` dictionary for ``mi.load_dict`` (paths as strings; empty parts left out)."""
    if not transmission and not reflection:
        raise InputError("give at least one PARAMS.json (a transmission or a reflection fit)", section="PARAMS.json")
    spec = {"type": "weave_bsstdf"}
    if transmission:
        spec["transmission"] = str(transmission)
    if reflection:
        spec["reflection"] = str(reflection)
    if ballistic:
        spec["ballistic"] = ballistic
    return spec


def check_render_options(resolution, spp: int, frames: int, fps: float) -> tuple[int, int]:
    """(width, height) of ``resolution`` once it and ``spp``, ``frames``, ``fps`` are in range
    (each side >= 8 pixels, spp >= 1, frames >= 1, fps > 0), else InputError naming them all."""
    width, height = (int(v) for v in resolution)
    if width < 8 or height < 8 or spp < 1 or frames < 1 or not fps > 0:
        raise InputError(f"--resolution {width}x{height} (each >= 8), --spp {spp} (>= 1), --frames {frames} (>= 1) "
                         f"and --fps {fps} (> 0) are out of range", section="--resolution/--spp/--frames/--fps")
    return width, height


def check_lighting(lighting: str, reflection) -> None:
    """InputError (one line) where ``lighting`` is ``evening`` and no reflection fit is given: the evening
    shows the curtain's room side, lit by the lamps, in its reflection."""
    if lighting == "evening" and not reflection:
        raise InputError("the evening lighting shows the curtain's room side, in reflection: it needs a reflection "
                         "fit (weave-sim run --side both, or fit --side R) given with the transmission fit",
                         section="--lighting")


@dataclass(frozen=True)
class RenderOptions:
    """How :func:`render_fabric` renders the curtain room: size, samples, sun, animation, variant, seed.

    Checked when made (InputError, one line naming the options out of range).

    Attributes
    ----------
    resolution : (width, height) int, pixels
        Each side at least 8 (default 640 × 480).
    spp : int >= 1
        Samples per pixel (default 64).
    sun : Sun
        Elevation and azimuth, degrees (default ``Sun()``: 35°, 20°); with ``frames`` the azimuth
        sweeps ±``sun_sweep_deg``/2 about it.
    frames : int >= 1
        Frames of the animation (1: a still).
    fps : float > 0
        Frames per second of the MP4 and WebP.
    sun_sweep_deg : float, degrees
        Azimuth the sun moves across over the animation (default 30).
    variant : str or None
        Mitsuba variant (None: :data:`DEFAULT_VARIANT`, ``llvm_ad_rgb``; ``cuda_ad_rgb`` on a GPU).
    seed : int
        Seed of the first frame (frame k uses seeds from (seed + k) · spp on: :func:`render_passes`).
    progress : bool
        A progress bar over the frames of an animation.
    lighting : {"day", "evening"}
        ``day`` (default): the sun and sky through the window, the curtain back-lit; ``evening``: the
        window dark, a lamp and the ceiling light the room side, the curtain seen in its reflection
        fit (which it needs; :mod:`weave_sim.render.scenes`). An evening animation only sways.
    denoise : bool
        Render the albedo and normal buffers beside the frame and denoise it (OIDN; an RGB variant),
        every frame of an animation; OUT.noisy.exr keeps the first frame before denoising. False:
        the frame as rendered (the same bytes as the raw frame).
    """

    resolution: tuple = (640, 480)
    spp: int = 64
    sun: Sun = Sun()
    frames: int = 1
    fps: float = 12.0
    sun_sweep_deg: float = 30.0
    variant: str | None = None
    seed: int = 0
    progress: bool = False
    denoise: bool = True
    lighting: str = "day"

    def __post_init__(self):
        if self.lighting not in LIGHTINGS:
            raise InputError(f"--lighting must be one of {', '.join(LIGHTINGS)}, not {self.lighting!r}",
                             section="--lighting")
        object.__setattr__(self, "resolution", check_render_options(self.resolution, self.spp, self.frames, self.fps))


def render_fabric(output, transmission=None, reflection=None, ballistic: str = "",
                  options: RenderOptions | None = None, *, bsdf: dict | None = None, fabric=None,
                  regions=None) -> RenderResult:
    """Render the curtain room lit through the fabric.

    Parameters
    ----------
    output : str or Path
        ``*.png``: the still (or the first frame), with ``*.exr`` beside it (linear radiance; denoised,
        and ``*.noisy.exr`` the frame before, unless ``options.denoise`` is False);
        ``*.mp4`` and ``*.webp`` beside it with ``frames > 1``.
    transmission, reflection : path, optional
        PARAMS.json of ``fit --side T`` and ``--side R`` (at least one).
    ballistic : str
        The unscattered part as the plugin's ``"ϑ:T_b, ..."`` table (:func:`weave_sim.render.bsdf.parse_ballistic`).
    options : RenderOptions, optional
        Resolution, samples, sun, animation, variant and seed (default ``RenderOptions()``).
    bsdf : dict, optional
        A ``mi.load_dict`` BSDF to hang instead of the plugin (a baseline: e.g. the stock
        approximation of ``export --format mitsuba``); the PARAMS.json files are then not read.
    fabric : weave.draft.Draft, str or Path, optional
        A draft (or its WIF file) whose drawdown colours the curtain at the fabric's real scale
        (:func:`weave_sim.render.texture.drawdown_textures`; nothing for a draft of one colour).
    regions : weave_sim.render.regions.RegionFits, optional
        A draft of several weave regions, each with its own fits: the curtain textured by region
        (:mod:`weave_sim.render.regions`; its drawdown per region where the fits have colour), instead of
        ``transmission``, ``reflection``, ``ballistic`` and ``fabric``.
    """
    from sim.variant import set_variant

    output = Path(output)
    if output.suffix.lower() != ".png":
        raise InputError("the render is written as PNG (with EXR, MP4 and WebP beside it): name it *.png",
                         file=str(output), section="-o")
    o = options or RenderOptions()
    (width, height), spp, sun, frames = o.resolution, o.spp, o.sun, o.frames
    if regions is not None:
        check_lighting(o.lighting, regions.reflection)
    elif bsdf is None:
        check_lighting(o.lighting, reflection)
    clock = time.perf_counter()
    mi = set_variant(o.variant or DEFAULT_VARIANT)
    from weave_sim.render.bsdf import register

    register()
    if regions is not None:
        from weave_sim.render.scenes import curtain_extent_mm

        spec = regions.spec(curtain_extent_mm())
    else:
        spec = bsdf or plugin_spec(transmission, reflection, ballistic)
    if fabric is not None and bsdf is None and regions is None:
        from weave_sim.render.scenes import curtain_extent_mm
        from weave_sim.render.texture import drawdown_textures
        from weave.draft import Draft
        from weave.wif import read_wif

        draft = fabric if isinstance(fabric, Draft) else read_wif(fabric)
        spec.update(drawdown_textures(draft, curtain_extent_mm()) or {})
    scene_dict = curtain_scene(mi, spec, width=width, height=height, spp=spp, sun=sun, lighting=o.lighting)
    buffers = None  # the integrator of the denoiser's albedo and normal buffers
    if o.denoise:
        from weave_sim.render.denoise import buffer_integrator

        if mi.is_monochromatic:
            raise InputError(f"denoising needs an RGB variant (llvm_ad_rgb, cuda_ad_rgb), not {mi.variant()}: "
                             "give --no-denoise", section="--variant")
        buffers = mi.load_dict(buffer_integrator())
    scene = mi.load_dict(scene_dict)
    result = RenderResult(frames=frames)
    result.seconds["load"] = time.perf_counter() - clock
    params = mi.traverse(scene)
    pixels, first = [], None
    bar = _progress(frames, o.progress)
    for k in range(frames):
        t0 = time.perf_counter()
        if frames > 1:
            phase = k / frames
            sway = math.sin(2.0 * math.pi * phase)
            azimuth = sun.azimuth_deg + o.sun_sweep_deg * (phase - 0.5)
            positions, _, faces = curtain_vertices(sway=sway)
            for key, value in curtain_shape_buffers(mi, positions, faces, prefix="curtain.").items():
                params[key] = value
            if o.lighting == "day":  # the sun moves; the evening's lamps stay
                direction = Sun(sun.elevation_deg, azimuth, sun.irradiance).direction()
                params["sun.to_world"] = mi.ScalarTransform4f().look_at(origin=[0, 0, 0],
                                                                         target=direction.tolist(), up=[0, 0, 1])
            params.update()
        image, clean = render_frame(mi, scene, params, (o.seed + k) * spp, spp, buffers)
        if first is None:
            first = image, clean
        pixels.append(to_srgb8(image if clean is None else clean, EXPOSURE))
        result.seconds.setdefault("frames", []).append(time.perf_counter() - t0)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    if first[1] is None:
        write_exr(sibling(output, ".exr"), first[0])
        exrs = [str(sibling(output, ".exr"))]
    else:
        from weave_sim.render.denoise import write_exr_pair

        raw_exr, clean_exr = write_exr_pair(sibling(output, ".exr"), *first)
        exrs = [str(clean_exr), str(raw_exr)]
    write_png(output, pixels[0])
    result.files += [str(output), *exrs]
    if frames > 1:
        write_mp4(sibling(output, ".mp4"), pixels, o.fps)
        write_webp(sibling(output, ".webp"), pixels, o.fps)
        result.files += [str(sibling(output, ".mp4")), str(sibling(output, ".webp"))]
    result.seconds["total"] = time.perf_counter() - clock
    return result


def render_frame(mi, scene, params, first_seed: int, spp: int, buffers=None) -> tuple:
    """``(raw, denoised)``: the frame of :func:`render_passes` and, given ``buffers`` (the integrator of
    :func:`weave_sim.render.denoise.buffer_integrator`, loaded), it denoised with the albedo and normal
    buffers of a render of its own (:func:`weave_sim.render.denoise.render_buffers`, ``min(spp,``
    :data:`~weave_sim.render.denoise.BUFFER_SPP` ``)`` one-sample passes from the same seeds); else
    ``(raw, None)``. The raw frame is the same bytes either way."""
    raw = render_passes(mi, scene, params, first_seed, spp)
    if buffers is None:
        return raw, None
    from weave_sim.render.denoise import BUFFER_SPP, denoise, render_buffers

    albedo, normal = render_buffers(scene, min(spp, BUFFER_SPP), first_seed, integrator=buffers, params=params)
    return raw, denoise(raw[..., :3], albedo, normal)


def render_passes(mi, scene, params, first_seed: int, spp: int) -> np.ndarray:
    """The mean of ``spp`` one-sample renders (seeds ``first_seed`` ...), float32 (H, W, C).

    One sample per pixel per pass and the scene's box filter mean no two samples of a pass
    meet in a pixel: Mitsuba's film accumulation (parallel atomic adds, whose order varies
    from run to run in the last bits of float32) has nothing to race on, and the passes are
    summed here in a fixed order, so a render is the same bytes on every run and worker (a
    catalogue's stages rely on it). It costs 10-25 % over one call at ``spp`` samples.
    """
    total = None
    for j in range(spp):
        image = np.asarray(mi.render(scene, params, seed=first_seed + j, spp=1), dtype=np.float64)
        total = image if total is None else total + image
    return (total / spp).astype(np.float32)


def _progress(frames: int, enabled: bool):
    if not enabled or frames < 2:
        return None
    from tqdm import tqdm

    return tqdm(total=frames, unit="frame", desc="render", leave=False)
