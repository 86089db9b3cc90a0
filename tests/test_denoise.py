"""Clean frames (weave_sim.render.denoise): buffers from the aov integrator, OIDN, the firefly clamp.

Small scenes, fixed seeds, ``llvm_ad_rgb`` (the session's variant restored after the module).
"""

from __future__ import annotations

import numpy as np
import pytest

from render_models import write_params

Y = np.array([0.2126, 0.7152, 0.0722])


@pytest.fixture(scope="module")
def curtain(rgb, tmp_path_factory):
    """The curtain room's dictionary (two-lobe transmission fit) at 64 × 48."""
    from weave_sim.render.render_scene import plugin_spec
    from weave_sim.render.scenes import curtain_scene

    params = write_params(tmp_path_factory.mktemp("denoise"), "two-lobe")
    return curtain_scene(rgb, plugin_spec(params), width=64, height=48, spp=1)


def _sheet_under_sky(mi, bsdf: dict, size: int = 16, sky: float = 0.7) -> dict:
    """A 2 × 2 m sheet facing an orthographic camera that sees 3 × 3 m, under a constant sky."""
    T = mi.ScalarTransform4f
    return {"type": "scene", "integrator": {"type": "path", "max_depth": 3},
            "sensor": {"type": "orthographic",
                       "to_world": T().look_at(origin=[0, 0, 3], target=[0, 0, 0], up=[0, 1, 0]) @ T().scale([1.5, 1.5, 1]),
                       "film": {"type": "hdrfilm", "width": size, "height": size, "rfilter": {"type": "box"}},
                       "sampler": {"type": "independent", "sample_count": 1}},
            "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [sky] * 3}},
            "sheet": {"type": "rectangle", "bsdf": bsdf}}


def test01_buffers_have_the_frames_shape_and_ranges(rgb, curtain):
    from weave_sim.render.denoise import render_with_buffers, with_buffers

    image, albedo, normal = render_with_buffers(rgb.load_dict(with_buffers(curtain)), spp=2, seed=3)
    for a in (image, albedo, normal):
        assert a.shape == (48, 64, 3) and a.dtype == np.float32 and np.all(np.isfinite(a))
    assert image.min() >= 0 and image.max() > 0
    assert albedo.min() >= 0 and albedo.max() <= 1
    length = np.linalg.norm(normal, axis=-1)
    assert length.max() <= 1 + 1e-5
    # walls are flat: their pixels unit; shorter where a pixel straddles an edge or the pleats
    assert np.median(length) > 1 - 1e-6
    assert np.isclose(albedo.max(), 0.6, atol=1e-6)  # the walls' reflectance


def test02_a_flat_sheet_gives_unit_normals_its_albedo_and_zero_off_it(rgb, tmp_path):
    """Inside the sheet every sample hits it: normal (0, 0, 1) exactly, albedo its own; outside nothing."""
    from weave_sim.render.denoise import render_with_buffers, with_buffers

    reflectance = [0.2, 0.5, 0.8]
    bsdf = {"type": "diffuse", "reflectance": {"type": "rgb", "value": reflectance}}
    _, albedo, normal = render_with_buffers(rgb.load_dict(with_buffers(_sheet_under_sky(rgb, bsdf))), spp=4)
    inside, outside = np.s_[4:12, 4:12], np.s_[:2, :]  # the sheet spans pixels 2.67 .. 13.33
    assert np.array_equal(normal[inside], np.broadcast_to(np.float32([0, 0, 1]), (8, 8, 3)))
    assert np.allclose(albedo[inside], reflectance, atol=1e-6)
    assert not np.any(normal[outside]) and not np.any(albedo[outside])
    # the fitted fabric's albedo is what it scatters (R + T), not Mitsuba's default 0
    plugin = {"type": "weave_bsstdf", "transmission": write_params(tmp_path, "two-lobe")}
    _, albedo, _ = render_with_buffers(rgb.load_dict(with_buffers(_sheet_under_sky(rgb, plugin))), spp=1)
    assert 0.05 < albedo[inside].min() and albedo[inside].max() < 1


def test03_the_image_is_the_bytes_of_the_unwrapped_render(rgb, curtain):
    """Wrapping in the aov integrator changes no pixel: render_passes on the plain scene, same seeds."""
    from weave_sim.render.denoise import render_with_buffers, with_buffers
    from weave_sim.render.render_scene import render_passes

    plain = rgb.load_dict(curtain)
    expected = render_passes(rgb, plain, rgb.traverse(plain), 40, 3)
    frame = render_with_buffers(rgb.load_dict(with_buffers(curtain)), spp=3, seed=40)
    assert np.array_equal(frame.image, expected[..., :3])
    assert frame.clamp is None


def test03b_the_separate_buffers_are_the_bytes_of_the_wrapped_ones(rgb, curtain):
    """render_buffers on the plain scene (the aov integrator alone, given to mi.render) gives the albedo and
    normal of render_with_buffers at the same seeds, byte for byte: the first hits are the same rays."""
    from weave_sim.render.denoise import render_buffers, render_with_buffers, with_buffers

    frame = render_with_buffers(rgb.load_dict(with_buffers(curtain)), spp=3, seed=40)
    albedo, normal = render_buffers(rgb.load_dict(curtain), 3, seed=40)
    assert np.array_equal(albedo, frame.albedo) and np.array_equal(normal, frame.normal)
    with pytest.raises(ValueError, match="buffer_integrator"):
        render_buffers(rgb.load_dict(curtain), 1, integrator=rgb.load_dict({"type": "aov", "aovs": "dd:depth"}))


def _relative_rmse(x, reference, reference_var, delta):
    """sqrt(mean(((x − r)² − var r) / (r² + δ²))): the per-pixel relative RMSE against the truth,
    the reference's own noise (its variance, estimated) taken out, δ keeping dark pixels finite."""
    return float(np.sqrt(np.mean(((x - reference) ** 2 - reference_var) / (reference ** 2 + delta ** 2))))


@pytest.mark.validate
def test04_denoising_halves_the_relative_rmse_of_16_spp(rgb, curtain):
    """Curtain room, 64 × 48: the denoised 16-spp frame against a 512-spp reference, with the frame's own
    guides and with those of :func:`weave_sim.render.denoise.render_buffers` (what render_fabric uses).

    The reference is two independent 256-spp renders; (a − b)²/4 estimates its variance per
    pixel, subtracted from each squared error so that its noise does not count as error. δ is a
    fifth of the reference's mean luminance. Seen (this seed): raw 0.77, denoised 0.20 (ratio 0.25;
    seeds 100 and 200: 0.20, 0.24). The RMSE over the frame's RMS instead, which the bright
    window dominates, falls to 0.42-0.46 of the raw's."""
    from weave_sim.render.denoise import BUFFER_SPP, denoise, render_buffers, render_with_buffers, with_buffers

    frame = render_with_buffers(rgb.load_dict(with_buffers(curtain)), spp=16, seed=0)
    plain = rgb.load_dict(curtain)
    a, b = (np.asarray(rgb.render(plain, seed=seed, spp=256), dtype=np.float64)[..., :3] for seed in (10**6, 2 * 10**6))
    reference, reference_var = (a + b) / 2, (a - b) ** 2 / 4
    delta = 0.2 * float(np.mean(reference @ Y))
    raw = _relative_rmse(frame.image, reference, reference_var, delta)
    clean = _relative_rmse(denoise(*frame), reference, reference_var, delta)
    assert clean <= 0.5 * raw, (raw, clean)
    # what render_fabric does: the guides from a render of their own, BUFFER_SPP passes of the aov integrator
    # alone (seen: 0.196, the frame's own guides 0.196; 1 pass 0.204): within 10 % of the frame's own guides
    albedo, normal = render_buffers(plain, BUFFER_SPP, seed=0)
    separate = _relative_rmse(denoise(frame.image, albedo, normal), reference, reference_var, delta)
    assert separate <= 1.1 * clean, (clean, separate)


@pytest.mark.parametrize("radiance", [0.05, 1.0, 30.0])
def test05_a_constant_sky_stays_constant(rgb, radiance):
    """Only a constant emitter in view: the raw frame is exactly constant, the buffers 0, and the
    denoised frame within 1 % everywhere (seen: 0.33 % at most at each level; without the margin
    of :data:`weave_sim.render.denoise.MARGIN`, 27 % in a corner)."""
    from weave_sim.render.denoise import denoise, render_with_buffers, with_buffers

    scene = _sheet_under_sky(rgb, {"type": "diffuse"}, size=64, sky=radiance)
    del scene["sheet"]
    image, albedo, normal = render_with_buffers(rgb.load_dict(with_buffers(scene)), spp=2)
    assert np.all(image == np.float32(radiance)) and not np.any(albedo) and not np.any(normal)
    for clean in (denoise(image), denoise(image, albedo, normal)):
        assert clean.shape == image.shape and clean.dtype == np.float32
        assert np.abs(clean / radiance - 1).max() <= 0.01


def test06_clamp_scales_bright_samples_to_the_threshold_and_keeps_the_rest():
    from weave_sim.render.denoise import clamp_luminance

    rng = np.random.default_rng(5)
    sample = rng.exponential(0.3, size=(20, 30, 3))
    kept, over = clamp_luminance(sample, 0.5)
    y = sample @ Y
    assert np.array_equal(over, y > 0.5) and 0 < over.sum() < over.size
    assert np.array_equal(kept[~over], sample[~over])
    assert np.allclose(kept[over] @ Y, 0.5, rtol=1e-12)
    assert np.allclose(kept[over] / (kept[over] @ Y)[:, None], sample[over] / y[over][:, None], rtol=1e-12)


def test07_the_clamp_report_is_what_the_clamp_removed(rgb, curtain):
    """Same seeds with and without a clamp low enough to bite (0.1): the report's energy is the
    darkening of the frame's total luminance, exactly; a clamp no sample reaches changes nothing."""
    from weave_sim.render.denoise import render_with_buffers, with_buffers

    scene = rgb.load_dict(with_buffers(curtain))
    free = render_with_buffers(scene, spp=4, seed=7)
    clamped = render_with_buffers(scene, spp=4, seed=7, clamp=0.1)
    loss = 1 - np.sum(clamped.image.astype(np.float64) @ Y) / np.sum(free.image.astype(np.float64) @ Y)
    assert clamped.clamp.samples > 0 and clamped.clamp.threshold == 0.1
    assert np.isclose(clamped.clamp.energy, loss, rtol=1e-5)
    assert np.isclose(clamped.clamp.fraction, clamped.clamp.samples / (64 * 48 * 4))
    untouched = render_with_buffers(scene, spp=4, seed=7, clamp=1e6)
    assert untouched.clamp.samples == 0 and np.array_equal(untouched.image, free.image)
    assert np.array_equal(clamped.albedo, free.albedo) and np.array_equal(clamped.normal, free.normal)


def test08_the_curtain_clamp_removes_under_one_percent(rgb, curtain):
    """CURTAIN_CLAMP in the curtain room, 16 spp: the light it removes (the bias of the frame's mean)
    stays below 1 %. Measured at 80 × 60, 256 spp: 0.33 ± 0.03 %; at 16 spp here the estimate's
    standard error is about 0.12 %, so 1 % is 5 standard errors above the measured bias."""
    from weave_sim.render.denoise import CURTAIN_CLAMP, render_with_buffers, with_buffers

    frame = render_with_buffers(rgb.load_dict(with_buffers(curtain)), spp=16, seed=11, clamp=CURTAIN_CLAMP)
    assert frame.clamp.energy < 0.01, frame.clamp


def test09_bad_input_is_refused_with_its_name(rgb, curtain, tmp_path):
    from weave_sim.render.denoise import denoise, render_with_buffers, with_buffers, write_exr_pair

    image = np.full((8, 8, 3), 0.5, np.float32)
    with pytest.raises(TypeError, match="8-bit sRGB"):
        denoise(np.full((8, 8, 3), 128, np.uint8))
    with pytest.raises(ValueError, match=r"image must have shape \(h, w, 3\)"):
        denoise(image[..., :2])
    with pytest.raises(ValueError, match="albedo has shape"):
        denoise(image, image[:4])
    with pytest.raises(ValueError, match="needs an albedo"):
        denoise(image, None, image)
    with pytest.raises(ValueError, match="NaN"):
        denoise(np.where(image > 0, np.nan, image))
    with pytest.raises(ValueError, match="with_buffers"):
        render_with_buffers(rgb.load_dict(curtain), spp=1)
    with pytest.raises(ValueError, match="spp"):
        render_with_buffers(rgb.load_dict(with_buffers(curtain)), spp=0)
    with pytest.raises(ValueError, match="clamp"):
        render_with_buffers(rgb.load_dict(with_buffers(curtain)), spp=1, clamp=-1.0)
    with pytest.raises(ValueError, match=r"\*\.exr"):
        write_exr_pair(tmp_path / "frame.png", image, image)
    with pytest.raises(ValueError, match="denoised has shape"):
        write_exr_pair(tmp_path / "frame.exr", image, image[:4])
    assert not list(tmp_path.iterdir())


def test10_the_raw_exr_is_kept_beside_the_denoised_one(rgb, tmp_path):
    from weave_sim.render.denoise import denoise_keeping_raw, render_with_buffers, with_buffers, write_exr_pair

    bsdf = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.2, 0.5, 0.8]}}
    frame = render_with_buffers(rgb.load_dict(with_buffers(_sheet_under_sky(rgb, bsdf))), spp=2)
    raw, clean = denoise_keeping_raw(frame)
    assert raw is frame.image and not np.array_equal(raw, clean)
    raw_file, clean_file = write_exr_pair(tmp_path / "frame.exr", raw, clean)
    assert (raw_file.name, clean_file.name) == ("frame.noisy.exr", "frame.exr")
    assert np.array_equal(np.asarray(rgb.Bitmap(str(raw_file)))[..., :3], raw)
    assert np.array_equal(np.asarray(rgb.Bitmap(str(clean_file)))[..., :3], clean)
