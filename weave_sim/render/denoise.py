"""Clean frames: Intel Open Image Denoise on the linear render, guided by albedo and normal buffers.

The curtain's frames take their guides from a render of their own: :func:`render_buffers` renders
the scene with Mitsuba's ``aov`` integrator alone (:func:`buffer_integrator`, given to ``mi.render``
in place of the scene's: no paths traced, the first hit only) at :data:`BUFFER_SPP` one-sample
passes, beside the frame's own unchanged render; this costs about 3 % of the frame at 16 spp
(docs/rendering.md), and the denoised frame is as close to the truth as with the guides of the
frame's own samples (tests/test_denoise.py). A frame and its guides can also come from one
render: :func:`with_buffers` wraps a scene's integrator in Mitsuba's ``aov`` integrator (``"albedo:albedo,nn:sh_normal"``), whose film then holds the wrapped
integrator's image, then the ``albedo`` AOV (the BSDF's ``eval_diffuse_reflectance`` at the first
hit: ``albedo.R, .G, .B``) and the ``sh_normal`` AOV (the world-space shading normal there:
``nn.X, .Y, .Z``), the two AOVs being the film's last six channels. :func:`render_with_buffers`
renders it as one-sample passes summed in a fixed order (as
:func:`weave_sim.render.render_scene.render_passes`, the same seeds: its image is the same bytes
as that of the unwrapped scene), optionally clamping each sample (below). :func:`denoise` runs
OIDN's ``RT`` filter on the CPU through ``pyoidn`` in HDR mode, on the frame framed by a mirrored
margin (:data:`MARGIN`: OIDN alone bends a flat frame's corners by up to 27 %); it takes float radiance only,
never an 8-bit sRGB image (denoise first, convert with :func:`weave_sim.render.images.to_srgb8`
after). :func:`write_exr_pair` keeps the linear EXR before denoising beside the denoised one.

Buffers, as OIDN wants them: albedo in [0, 1] (clipped), normals the mean of the samples' unit
normals (length 1 inside a flat face, shorter where a pixel straddles an edge, 0 where no sample
hit geometry: OIDN's convention for "no surface", and OIDN takes normals of any length).

Fireflies: Mitsuba's ``path`` and ``volpath`` integrators have no clamp (``max_depth`` and
``rr_depth`` only cut paths). With one sample per pixel per pass and a box filter, a pass's
pixel *is* one sample, so ``clamp`` here is a per-sample clamp: a sample whose luminance
(Rec. 709 weights, :data:`LUMINANCE`) exceeds ``clamp`` is scaled down to it, chromaticity kept.
Set above the brightest radiance seen directly (the sky through the window is 0.6 in the curtain
room), it leaves direct light alone and cuts the rare high-throughput indirect paths. It is biased
(dark): each render reports what it removed (:class:`ClampReport`), and the bias is measured in
docs/rendering.md. Denoised frames are not bit-identical across machines (OIDN's CPU kernels
depend on the instruction set); the raw frame is.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The ``aov`` integrator's AOV list: albedo and shading normal, named as the film's channels.
AOVS = "albedo:albedo,nn:sh_normal"
BUFFER_CHANNELS = ("albedo.R", "albedo.G", "albedo.B", "nn.X", "nn.Y", "nn.Z")
#: Luminance of linear RGB with the sRGB / Rec. 709 primaries (those of Mitsuba's RGB variants).
LUMINANCE = (0.2126, 0.7152, 0.0722)
#: One-sample passes of the albedo and normal buffers beside a frame (:func:`render_buffers`): the buffers
#: need few (the first hit only; 4 gave the denoised curtain the RMSE of the frame's own 16 samples).
BUFFER_SPP = 4
#: Pixels of mirrored margin round a frame while OIDN denoises it (:func:`denoise`).
MARGIN = 16
#: The per-sample clamp suggested for the curtain room (luminance, the EXR's radiance units):
#: about 3 × the brightest radiance seen directly (the sky, 0.6); its bias is measured in docs/rendering.md.
CURTAIN_CLAMP = 2.0


def with_buffers(scene: dict) -> dict:
    """``scene`` (a ``mi.load_dict`` dictionary) with its integrator wrapped in the ``aov``
    integrator that adds the albedo and normal buffers; ``scene`` itself is not changed."""
    if not isinstance(scene, dict) or "integrator" not in scene:
        raise ValueError("with_buffers takes a scene dictionary with an 'integrator' entry")
    wrapped = dict(scene)
    wrapped["integrator"] = {"type": "aov", "aovs": AOVS, "image": scene["integrator"]}
    return wrapped


def buffer_integrator() -> dict:
    """The ``aov`` integrator alone, albedo and normal (:data:`AOVS`) and no image: a ``mi.load_dict``
    dictionary whose integrator :func:`render_buffers` renders a scene with."""
    return {"type": "aov", "aovs": AOVS}


def render_buffers(scene, spp: int = BUFFER_SPP, seed: int = 0, *, integrator=None,
                   params=None) -> tuple[np.ndarray, np.ndarray]:
    """``(albedo, normal)`` of ``scene`` (loaded, any integrator: it is not used) rendered by
    ``integrator`` (loaded from :func:`buffer_integrator`; loaded here when None) in ``spp`` one-sample
    passes, seeds ``seed``, ``seed + 1``, ..., summed in order (as :func:`render_with_buffers`: the
    same bytes on every run). ``params``: the scene's ``mi.traverse`` after an update (an animation's
    frame). Albedo clipped to [0, 1], float32 (h, w, 3) each; the normal the mean unit normal, 0 where
    nothing was hit."""
    import mitsuba as mi

    if int(spp) != spp or spp < 1:
        raise ValueError(f"spp must be an integer >= 1, not {spp!r}")
    if mi.is_monochromatic:
        raise ValueError(f"denoising needs an RGB variant (llvm_ad_rgb, cuda_ad_rgb), not {mi.variant()}")
    integrator = integrator if integrator is not None else mi.load_dict(buffer_integrator())
    if list(integrator.aov_names())[-len(BUFFER_CHANNELS):] != list(BUFFER_CHANNELS):
        raise ValueError(f"render_buffers needs the integrator of buffer_integrator(), not one with AOVs "
                         f"{list(integrator.aov_names())}")
    total = None
    for j in range(int(spp)):
        sample = np.asarray(mi.render(scene, params, seed=seed + j, spp=1, integrator=integrator),
                            dtype=np.float64)[..., -len(BUFFER_CHANNELS):]
        total = sample if total is None else total + sample
    mean = total / spp
    return np.clip(mean[..., :3], 0.0, 1.0).astype(np.float32), mean[..., 3:].astype(np.float32)


@dataclass(frozen=True)
class ClampReport:
    """What the per-sample clamp of :func:`render_with_buffers` removed.

    Attributes
    ----------
    threshold : float
        Largest luminance a sample kept.
    samples : int
        Samples scaled down (of ``pixels × spp``).
    fraction : float
        ``samples`` over all samples.
    energy : float
        Luminance removed over the unclamped frame's total luminance: the frame mean's relative
        darkening, for these samples (0 for a black frame).
    """

    threshold: float
    samples: int
    fraction: float
    energy: float


@dataclass(frozen=True)
class BufferedFrame:
    """A frame with its denoising guides; unpacks as ``image, albedo, normal``.

    Attributes
    ----------
    image : (h, w, 3) float32
        Linear radiance, the mean of the (clamped, where asked) samples.
    albedo : (h, w, 3) float32 in [0, 1]
    normal : (h, w, 3) float32
        World-space mean shading normal, length <= 1; 0 where nothing was hit.
    clamp : ClampReport or None
        None when the samples were not clamped.
    """

    image: np.ndarray
    albedo: np.ndarray
    normal: np.ndarray
    clamp: ClampReport | None = None

    def __iter__(self):
        return iter((self.image, self.albedo, self.normal))


def clamp_luminance(sample: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """``sample`` (h, w, 3) with every pixel whose luminance exceeds ``threshold`` scaled down to
    it (hue kept), and the mask of those pixels; pixels at or below it are returned unchanged."""
    rgb = np.asarray(sample, dtype=np.float64)
    y = rgb @ np.asarray(LUMINANCE)
    over = y > threshold
    scale = np.divide(threshold, y, out=np.ones_like(y), where=over)
    return rgb * scale[..., None], over


def _check_buffer_scene(scene) -> None:
    """ValueError unless ``scene``'s integrator ends its channels with the buffers of :func:`with_buffers`."""
    names = list(scene.integrator().aov_names())
    if names[-len(BUFFER_CHANNELS):] != list(BUFFER_CHANNELS):
        raise ValueError("render_with_buffers needs a scene loaded from with_buffers(scene dict): its integrator "
                         f"has AOVs {names}, not ending with {', '.join(BUFFER_CHANNELS)}")


def render_with_buffers(scene, spp: int, seed: int = 0, *, clamp: float | None = None) -> BufferedFrame:
    """Render ``scene`` (loaded from :func:`with_buffers`) at ``spp`` samples per pixel: the image
    and its albedo and normal buffers from the same samples.

    Parameters
    ----------
    scene : mitsuba.Scene
        An RGB variant's scene whose integrator is the ``aov`` integrator of :func:`with_buffers`;
        its film's filter a box, so a pass's pixel holds one sample.
    spp : int >= 1
        One-sample passes, seeds ``seed``, ``seed + 1``, ... (``first_seed`` of ``render_passes``).
    seed : int
    clamp : float > 0, optional
        Per-sample luminance clamp (module docstring; :data:`CURTAIN_CLAMP` for the curtain room);
        None: unclamped, unbiased.

    Returns
    -------
    BufferedFrame
        ``image, albedo, normal = render_with_buffers(...)`` unpacks it.
    """
    import mitsuba as mi

    if int(spp) != spp or spp < 1:
        raise ValueError(f"spp must be an integer >= 1, not {spp!r}")
    if clamp is not None and not (math.isfinite(clamp) and clamp > 0):
        raise ValueError(f"clamp must be a positive luminance or None, not {clamp!r}")
    if mi.is_monochromatic:
        raise ValueError(f"denoising needs an RGB variant (llvm_ad_rgb, cuda_ad_rgb), not {mi.variant()}")
    _check_buffer_scene(scene)
    total, removed, clamped, energy = None, 0.0, 0, 0.0
    for j in range(int(spp)):
        sample = np.asarray(mi.render(scene, seed=seed + j, spp=1), dtype=np.float64)
        if clamp is not None:
            rgb = sample[..., :3]
            kept, over = clamp_luminance(rgb, clamp)
            energy += float(np.sum(rgb @ np.asarray(LUMINANCE)))
            removed += float(np.sum((rgb - kept) @ np.asarray(LUMINANCE)))
            clamped += int(np.count_nonzero(over))
            sample[..., :3] = kept
        total = sample if total is None else total + sample
    mean = total / spp
    report = None
    if clamp is not None:
        report = ClampReport(float(clamp), clamped, clamped / (mean.shape[0] * mean.shape[1] * spp),
                             removed / energy if energy > 0 else 0.0)
    buffers = mean[..., -len(BUFFER_CHANNELS):]
    return BufferedFrame(image=mean[..., :3].astype(np.float32),
                         albedo=np.clip(buffers[..., :3], 0.0, 1.0).astype(np.float32),
                         normal=buffers[..., 3:].astype(np.float32), clamp=report)


def _check_image(name: str, value, shape=None) -> np.ndarray:
    """``value`` as a C-contiguous float32 (h, w, 3) array, or a TypeError/ValueError naming ``name``."""
    array = np.asarray(value)
    if not np.issubdtype(array.dtype, np.floating):
        raise TypeError(f"{name} must be linear float radiance, not {array.dtype}: never denoise an 8-bit sRGB "
                        "image (denoise the render's float pixels, convert to sRGB after)")
    if array.ndim != 3 or array.shape[2] != 3 or min(array.shape[:2]) == 0:
        raise ValueError(f"{name} must have shape (h, w, 3), not {array.shape}")
    if shape is not None and array.shape != shape:
        raise ValueError(f"{name} has shape {array.shape}, the image {shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} has NaN or infinite values")
    return np.ascontiguousarray(array, dtype=np.float32)


def denoise(image, albedo=None, normal=None, *, quality: str = "high") -> np.ndarray:
    """The denoised frame: OIDN's ``RT`` filter in HDR mode on the CPU (``pyoidn``).

    Parameters
    ----------
    image : (h, w, 3) float array
        Linear radiance (an EXR's pixels, :attr:`BufferedFrame.image`); an integer (8-bit sRGB)
        image is refused. Negative values are set to 0 with a warning.
    albedo : (h, w, 3) float array in [0, 1], optional
        Values outside are clipped with a warning.
    normal : (h, w, 3) float array, optional
        Shading normals, world or view space, any length <= 1; needs ``albedo`` (OIDN's rule).
    quality : {"high", "balanced", "fast"}

    Returns
    -------
    (h, w, 3) float32, linear radiance.

    Examples
    --------
    >>> frame = render_with_buffers(mi.load_dict(with_buffers(scene)), spp=16)  # doctest: +SKIP
    >>> clean = denoise(*frame)  # doctest: +SKIP
    """
    import pyoidn

    color = _check_image("image", image)
    if np.any(color < 0):
        warnings.warn("denoise: negative radiance set to 0", RuntimeWarning, stacklevel=2)
        color = np.maximum(color, 0.0)
    guides = {}
    if normal is not None and albedo is None:
        raise ValueError("a normal buffer needs an albedo buffer too (OIDN takes albedo, or albedo and normal)")
    if albedo is not None:
        guides["albedo"] = _check_image("albedo", albedo, color.shape)
        if np.any((guides["albedo"] < 0) | (guides["albedo"] > 1)):
            warnings.warn("denoise: albedo outside [0, 1] clipped", RuntimeWarning, stacklevel=2)
            guides["albedo"] = np.clip(guides["albedo"], 0.0, 1.0)
    if normal is not None:
        guides["normal"] = _check_image("normal", normal, color.shape)
    if quality not in ("high", "balanced", "fast"):
        raise ValueError(f"quality must be 'high', 'balanced' or 'fast', not {quality!r}")
    # OIDN's output sags or swells at the frame's edges (a constant frame: up to 27 % in a corner with
    # guides, 4 % without); a mirrored margin puts the edges inside (then within 0.4 %) and is cut off
    pad = ((MARGIN, MARGIN), (MARGIN, MARGIN), (0, 0))
    padded = {name: np.ascontiguousarray(np.pad(a, pad, mode="symmetric")) for name, a in guides.items()}
    out = pyoidn.denoise(np.ascontiguousarray(np.pad(color, pad, mode="symmetric")), hdr=True, quality=quality,
                         **padded)
    return np.ascontiguousarray(out[MARGIN:-MARGIN, MARGIN:-MARGIN], dtype=np.float32)


def denoise_keeping_raw(frame: BufferedFrame, *, quality: str = "high") -> tuple[np.ndarray, np.ndarray]:
    """``(raw, denoised)``: the frame's linear image as rendered and as :func:`denoise` cleans it
    with the frame's albedo and normal buffers (for :func:`write_exr_pair`)."""
    return frame.image, denoise(frame.image, frame.albedo, frame.normal, quality=quality)


def raw_path(path) -> Path:
    """Where the EXR before denoising goes beside the denoised ``path`` (``curtain.exr`` ->
    ``curtain.noisy.exr``)."""
    path = Path(path)
    return path.with_name(f"{path.stem}.noisy{path.suffix}")


def write_exr_pair(path, raw: np.ndarray, denoised: np.ndarray) -> tuple[Path, Path]:
    """Write ``denoised`` to ``path`` (``*.exr``) and ``raw`` beside it (:func:`raw_path`), each whole or
    not at all; both arrays are checked before either file is written. Returns (raw path, denoised path)."""
    from weave_sim.render.images import write_exr

    path = Path(path)
    if path.suffix.lower() != ".exr":
        raise ValueError(f"{path}: the denoised frame is written as OpenEXR: name it *.exr")
    raw = _check_image("raw", raw)
    denoised = _check_image("denoised", denoised, raw.shape)
    write_exr(raw_path(path), raw)
    write_exr(path, denoised)
    return raw_path(path), path
