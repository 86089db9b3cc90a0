"""The ``weave_bsstdf`` plugin in colour: per-channel f from PARAMS ``channels.scale``, drawdown textures.

References: fit's float64 model (:mod:`fit.models`) times the channel scales, the plugin itself
without channels (sample weights), and the texture's own cells.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from fit.models import get_model
from helpers import coloured_plain
from render_models import VALUES, write_params
from weave.errors import InputError

SCALE = (1.3, 1.0, 0.45)


@pytest.fixture()
def rgb(mi):
    """Mitsuba in llvm_ad_rgb for one test (the session's variant restored afterwards)."""
    from sim.variant import set_variant

    previous = mi.variant()
    mi_rgb = set_variant("llvm_ad_rgb")
    from weave_sim import render

    render.register()
    yield mi_rgb
    set_variant(previous)


def _colour_params(folder, scale=SCALE, model="two-lobe"):
    path = write_params(folder, model, name=f"{model}-colour")
    doc = json.loads(open(path).read())
    doc["channels"] = {"order": ["r", "g", "b"], "scale": list(scale)}
    open(path, "w").write(json.dumps(doc))
    return path


def _pairs(n, seed=3):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(2, n, 3))
    v /= np.linalg.norm(v, axis=2, keepdims=True)
    v[0, :, 2] = np.maximum(np.abs(v[0, :, 2]), 1e-2)   # the light, in front
    v[1, :, 2] = -np.maximum(np.abs(v[1, :, 2]), 1e-2)  # the camera, behind
    return (v / np.linalg.norm(v, axis=2, keepdims=True)).astype(np.float32)


def _channels(spectrum) -> np.ndarray:
    """A Dr.Jit Color3f of width n as an (n, 3) array."""
    return np.array(spectrum).reshape(3, -1).T


def _interaction(mi, wi, uv=None):
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = mi.Vector3f(wi.T)
    if uv is not None:
        si.uv = mi.Point2f(uv.T)
    return si


def test01_rgb_f_is_each_channel_scale_times_the_fitted_model(rgb, tmp_path):
    """500 random transmission pairs: channel k of eval is SCALE[k] × fit's model × |cos ϑ_o|, 1e-5 relative."""
    light, camera = _pairs(500)
    bsdf = rgb.load_dict({"type": "weave_bsstdf", "transmission": _colour_params(tmp_path)})
    value = _channels(bsdf.eval(rgb.BSDFContext(), _interaction(rgb, camera), rgb.Vector3f(light.T)))
    model = get_model("two-lobe")
    f = model.evaluate(model.pack(VALUES["two-lobe"]), light.astype(float), camera.astype(float))
    expected = f[:, None] * np.abs(light[:, 2:3].astype(float)) * np.array(SCALE)[None, :]
    np.testing.assert_allclose(value, expected, rtol=1e-5, atol=0)


def test02_rgb_sample_weights_are_scaled_per_channel(rgb, tmp_path):
    """Same random numbers: sample() with channels gives the same directions and pdf as without, and
    weights SCALE[k] times the monochrome weight (the ballistic part unscaled)."""
    import drjit as dr

    n = 2000
    camera = _pairs(n)[1]
    rng = np.random.default_rng(5)
    u1, u2 = rng.random(n).astype(np.float32), rng.random((n, 2)).astype(np.float32)
    plain = rgb.load_dict({"type": "weave_bsstdf", "transmission": write_params(tmp_path, "two-lobe"),
                           "ballistic": "0:0.3, 90:0"})
    colour = rgb.load_dict({"type": "weave_bsstdf", "transmission": _colour_params(tmp_path),
                            "ballistic": "0:0.3, 90:0"})
    out = []
    for bsdf in (plain, colour):
        bs, w = bsdf.sample(rgb.BSDFContext(), _interaction(rgb, camera), rgb.Float(u1), rgb.Point2f(u2.T))
        dr.eval(bs, w)
        out.append((np.array(bs.wo), np.array(bs.pdf), _channels(w), np.array(bs.sampled_type)))
    (wo0, pdf0, w0, kind), (wo1, pdf1, w1, _) = out
    np.testing.assert_array_equal(wo0, wo1)
    np.testing.assert_array_equal(pdf0, pdf1)
    null = (kind & int(rgb.BSDFFlags.Null)) != 0
    assert null.any() and (~null).any()
    np.testing.assert_allclose(w1[~null], w0[~null] * np.array(SCALE), rtol=1e-5)
    np.testing.assert_array_equal(w1[null], w0[null])


def test03_drawdown_texture_modulates_f_around_its_mean(rgb, tmp_path):
    """The striped draft's face texture has mean 1 per channel; eval at a cell's centre is
    SCALE × f × that cell's value, seen from the front (face) and from the back (back texture)."""
    from weave_sim.render.texture import drawdown_textures, normalised_pattern
    from weave.wif import read_wif

    draft = read_wif(coloured_plain(tmp_path / "stripes.wif"))
    for back in (False, True):
        np.testing.assert_allclose(normalised_pattern(draft.face_colors(back)).reshape(-1, 3).mean(axis=0), 1.0)
    period = (draft.ends * draft.warp_spacing_mm.mean(), draft.picks * draft.weft_spacing_mm.mean())
    textures = drawdown_textures(draft, period)  # the mesh's uv square is one drawdown repeat
    bsdf = rgb.load_dict({"type": "weave_bsstdf", "transmission": _colour_params(tmp_path), **textures})
    model = get_model("two-lobe")
    for back in (False, True):
        light, camera = _pairs(64, seed=9)
        if back:  # seen from the back: the camera in front, the light behind
            light, camera = camera, light
        cells = np.stack(np.meshgrid(np.arange(draft.ends), np.arange(draft.picks)), -1).reshape(-1, 2)[:64]
        uv = ((cells + 0.5) / [draft.ends, draft.picks]).astype(np.float32)
        value = _channels(bsdf.eval(rgb.BSDFContext(), _interaction(rgb, camera, uv), rgb.Vector3f(light.T)))
        front_light = np.where(light[:, 2:3] > 0, light, camera).astype(float)
        front_camera = np.where(light[:, 2:3] > 0, camera, light).astype(float)
        f = model.evaluate(model.pack(VALUES["two-lobe"]), front_light, front_camera) * np.abs(light[:, 2])
        pattern = normalised_pattern(draft.face_colors(back=camera[0, 2] < 0))
        texel = pattern[cells[:, 1], cells[:, 0]]  # rows: picks (v, pick 1 at v = 0), columns: ends (u)
        np.testing.assert_allclose(value / (f[:, None] * np.array(SCALE)), texel, rtol=1e-4)


def test04_mono_renders_the_channel_mean_fit(mi, tmp_path):
    """In a monochrome variant the channel scales are not applied: f is the channel-mean fit."""
    from weave_sim import render

    render.register()
    light, camera = _pairs(100)
    plain = mi.load_dict({"type": "weave_bsstdf", "transmission": write_params(tmp_path, "two-lobe")})
    colour = mi.load_dict({"type": "weave_bsstdf", "transmission": _colour_params(tmp_path)})
    values = [np.array(b.eval(mi.BSDFContext(), _interaction(mi, camera), mi.Vector3f(light.T)))
              for b in (plain, colour)]
    np.testing.assert_array_equal(values[0], values[1])


@pytest.mark.parametrize("scale", [[1.0, 2.0], [1.0, -1.0, 1.0], "red"])
def test05_bad_channel_scales_are_input_errors(tmp_path, scale):
    from weave_sim.render.model_terms import load_side_model

    with pytest.raises(InputError, match=r"\[channels\]: channels.scale must be three positive numbers"):
        load_side_model(_colour_params(tmp_path, scale=scale), "T")
