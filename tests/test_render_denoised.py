"""render_fabric's frames denoised by default: OUT.exr denoised, OUT.noisy.exr the raw frame, the PNG
(and every animation frame) from the denoised radiance; ``denoise=False`` writes the raw frame alone.

Small renders (64 × 48, 4 spp, fixed seed) in ``llvm_ad_rgb``; the session's variant is restored.
"""

from __future__ import annotations

import numpy as np
import pytest

from render_models import write_params


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    """{"denoised": folder, "raw": folder}: the same still with and without denoising, and a denoised
    two-frame animation in "animated"."""
    import mitsuba as mi

    from sim.variant import set_variant
    from weave_sim.render.render_scene import RenderOptions, render_fabric

    previous = mi.variant()
    root = tmp_path_factory.mktemp("denoised")
    params = write_params(root, "two-lobe")
    folders = {}
    for name, kw in (("denoised", {}), ("raw", {"denoise": False}), ("animated", {"frames": 2})):
        folders[name] = root / name
        folders[name].mkdir()
        options = RenderOptions(resolution=(64, 48), spp=4, seed=5, **kw)
        folders[name] = (folders[name], render_fabric(folders[name] / "curtain.png", params, None, "", options))
    yield folders
    if previous:
        set_variant(previous)


def _exr(path) -> np.ndarray:
    import mitsuba as mi

    return np.asarray(mi.Bitmap(str(path)))[..., :3]


def test01_denoised_still_keeps_the_raw_frame_beside_it(renders):
    folder, result = renders["denoised"]
    assert sorted(p.name for p in folder.iterdir()) == ["curtain.exr", "curtain.noisy.exr", "curtain.png"]
    assert [p.rsplit("/", 1)[1] for p in result.files] == ["curtain.png", "curtain.exr", "curtain.noisy.exr"]
    raw_folder, raw_result = renders["raw"]
    assert sorted(p.name for p in raw_folder.iterdir()) == ["curtain.exr", "curtain.png"]
    # the raw frame is the render without denoising, pixel for pixel
    assert np.array_equal(_exr(folder / "curtain.noisy.exr"), _exr(raw_folder / "curtain.exr"))
    clean, raw = _exr(folder / "curtain.exr"), _exr(folder / "curtain.noisy.exr")
    assert clean.shape == raw.shape == (48, 64, 3) and not np.array_equal(clean, raw)


def test02_the_png_and_every_frame_show_the_denoised_radiance(renders):
    from PIL import Image

    from weave_sim.render.images import to_srgb8
    from weave_sim.render.render_scene import EXPOSURE

    for name in ("denoised", "raw", "animated"):
        folder, _ = renders[name]
        png = np.asarray(Image.open(folder / "curtain.png"))
        assert np.array_equal(png, to_srgb8(_exr(folder / "curtain.exr"), EXPOSURE)), name
    folder, result = renders["animated"]
    assert (folder / "curtain.noisy.exr").exists() and result.frames == 2
    webp = Image.open(folder / "curtain.webp")
    assert webp.n_frames == 2
    # the animation's first frame is the still's denoised frame (lossy WebP: within its coding error)
    first = np.asarray(webp.convert("RGB"), dtype=float)
    still = np.asarray(Image.open(folder / "curtain.png"), dtype=float)
    raw = to_srgb8(_exr(folder / "curtain.noisy.exr"), EXPOSURE).astype(float)
    assert np.abs(first - still).mean() < np.abs(first - raw).mean()


def test03_a_mono_variant_cannot_be_denoised(tmp_path, capsys):
    from weave_sim.cli.main import main

    t = write_params(tmp_path, "two-lobe")
    out = tmp_path / "c.png"
    assert main(["render", t, "-o", str(out), "--ballistic", "none", "--variant", "llvm_ad_mono",
                 "--resolution", "16x16", "--spp", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "denoising needs an RGB variant" in err and "--no-denoise" in err and len(err.splitlines()) == 1
    assert not list(tmp_path.glob("c*"))
