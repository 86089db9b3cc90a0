"""Writing renders: EXR (linear radiance), PNG (sRGB), MP4 (H.264 via imageio-ffmpeg) and animated WebP.

Every file is written whole or not at all (:func:`weave.atomic.atomic_path`); formats are named
explicitly, so the temporary file's name does not matter. Pixels are 8-bit sRGB after a fixed
exposure (a catalogue compares fabrics: one exposure for all, no auto-exposure).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from weave.atomic import atomic_path


def to_srgb8(image, exposure: float = 1.0) -> np.ndarray:
    """(H, W, C) linear radiance -> (H, W, 3) uint8 sRGB (clamped)."""
    a = np.asarray(image, dtype=np.float64) * exposure
    if a.ndim == 2:
        a = a[:, :, None]
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    a = np.clip(a[:, :, :3], 0.0, 1.0)
    srgb = np.where(a <= 0.0031308, 12.92 * a, 1.055 * np.power(a, 1.0 / 2.4) - 0.055)
    return np.round(255.0 * srgb).astype(np.uint8)


def write_exr(path, image) -> None:
    import mitsuba as mi

    with atomic_path(path) as tmp:
        mi.Bitmap(np.asarray(image, dtype=np.float32)).write(str(tmp), mi.Bitmap.FileFormat.OpenEXR)


def write_png(path, pixels: np.ndarray) -> None:
    from PIL import Image

    with atomic_path(path) as tmp:
        Image.fromarray(pixels).save(tmp, format="PNG")


def write_mp4(path, frames: list, fps: float) -> None:
    """H.264 MP4 of uint8 (H, W, 3) frames; an odd width or height is padded by one edge pixel
    (yuv420p needs even sizes; nothing is rescaled)."""
    import imageio_ffmpeg

    height, width = frames[0].shape[:2]
    pad = ((0, height % 2), (0, width % 2), (0, 0))
    frames = [np.pad(f, pad, mode="edge") for f in frames] if any(p[1] for p in pad) else frames
    height, width = height + height % 2, width + width % 2
    with atomic_path(path) as tmp:
        writer = imageio_ffmpeg.write_frames(str(tmp), (width, height), fps=fps, codec="libx264",
                                             pix_fmt_out="yuv420p", output_params=["-f", "mp4"],
                                             macro_block_size=2, ffmpeg_log_level="error")
        writer.send(None)
        for frame in frames:
            writer.send(np.ascontiguousarray(frame))
        writer.close()


def write_webp(path, frames: list, fps: float) -> None:
    """Animated WebP (looping) of uint8 (H, W, 3) frames."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    with atomic_path(path) as tmp:
        images[0].save(tmp, format="WEBP", save_all=True, append_images=images[1:], duration=int(1000 / fps),
                       loop=0, quality=85)


def sibling(path, suffix: str) -> Path:
    """``path`` with another suffix (``curtain.png`` -> ``curtain.mp4``)."""
    return Path(path).with_suffix(suffix)
