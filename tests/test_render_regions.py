"""``weave_bsstdf_regions`` (:mod:`weave_sim.render.regions`): each weave region's fit where the region map has it.

References: the plain ``weave_bsstdf`` of each region's fit (the same random numbers give the same bytes), and
renders of the curtain with one fit all over. The draft is the two-block draft of :mod:`test_region_map` (a twill
block beside a plain one) with threads made centimetres wide, so that each block is a patch of many pixels on a
tiny curtain.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from render_models import write_params
from test_render_colour import rgb  # noqa: F401 (the fixture: Mitsuba in llvm_ad_rgb for one test)
from test_region_map import PICK_MM, PLAIN_MM, TWILL_MM, _two_blocks
from weave.region_map import region_map
from weave.regions import weave_regions

SIZE = (48, 36)
SPP = 4
#: A dark and a light two-lobe fit (the same lobes, 12 × the weights).
DARK = {"A_d": 0.05, "g_d": 0.1, "A_s": 0.025, "g_s": 0.85}
LIGHT = {"A_d": 0.6, "g_d": 0.1, "A_s": 0.3, "g_s": 0.85}


def _big_blocks():
    """The two-block draft with its ends 4-10 cm and its picks 4 cm apart: 1840 × 640 mm a repeat."""
    draft = _two_blocks()
    return replace(draft, warp_spacing_mm=draft.warp_spacing_mm * 100, weft_spacing_mm=draft.weft_spacing_mm * 80)


def _fit(folder, name, values):
    return {"type": "weave_bsstdf", "transmission": write_params(folder, "two-lobe", values, name=name),
            "ballistic": "0:0.1, 90:0"}


def _render(mi, spec, max_depth=2):
    """The curtain room through ``spec`` at :data:`SIZE`, :data:`SPP` (seeds from 0), and the loaded scene."""
    from weave_sim.render.render_scene import render_passes
    from weave_sim.render.scenes import curtain_scene

    scene = mi.load_dict(curtain_scene(mi, spec, width=SIZE[0], height=SIZE[1], spp=SPP, max_depth=max_depth))
    return render_passes(mi, scene, mi.traverse(scene), 0, SPP), scene


def _pixel_regions(mi, scene, rmap, extent):
    """(H, W) the region seen at each pixel's centre (-1 off the curtain), and where a pixel and its eight
    neighbours all see the same region (its samples, anywhere in the pixel, then see it too)."""
    width, height = SIZE
    cols, rows = np.meshgrid(np.arange(width), np.arange(height))
    film = mi.Point2f(((cols.ravel() + 0.5) / width).astype(np.float32),
                      ((rows.ravel() + 0.5) / height).astype(np.float32))
    ray, _ = scene.sensors()[0].sample_ray(0.0, 0.0, film, mi.Point2f(0.5, 0.5))
    si = scene.ray_intersect(ray)
    p, uv, valid = np.array(si.p), np.array(si.uv), np.array(si.is_valid())
    curtain = valid & (p[1] > 0.01) & (p[1] < 0.2) & (np.abs(p[0]) <= 1.0) & (p[2] >= 0.5) & (p[2] <= 2.5)
    seen = np.where(curtain, rmap.at(uv[0] * extent[0], uv[1] * extent[1]), -1).reshape(height, width)
    padded = np.pad(seen, 1, constant_values=-1)
    interior = seen >= 0
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            interior &= padded[1 + dy:1 + dy + height, 1 + dx:1 + dx + width] == seen
    return seen, interior


def _interaction(mi, n, rng, uv):
    import drjit as dr

    wi = rng.normal(size=(n, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(wi.T.astype(np.float32))
    si.uv = mi.Point2f(uv.T.astype(np.float32))
    return si


def test01_each_point_takes_its_regions_bsdf(mi, tmp_path):
    """At 400 random points and directions, eval, pdf, sample and the null transmission of the regions' plugin are
    those of the weave_bsstdf of the region at that point's uv, to the bit (the map as the mesh's u, v sees it)."""
    import drjit as dr

    from weave_sim.render.regions import PIXELS_PER_THREAD, regions_spec

    draft = _two_blocks()
    rmap = region_map(draft, weave_regions(draft.interlacement()))
    extent = (3.3 * rmap.size_mm[0], 2.0 * rmap.size_mm[1])
    fits = [_fit(tmp_path, "dark", DARK), _fit(tmp_path, "light", LIGHT)]
    both = mi.load_dict(regions_spec(rmap, fits, extent))
    alone = [mi.load_dict(f) for f in fits]
    rng = np.random.default_rng(11)
    n = 400
    uv = rng.random((n, 2))
    expected_region = rmap.at(uv[:, 0] * extent[0], uv[:, 1] * extent[1])
    pixel = min(PICK_MM, TWILL_MM, PLAIN_MM) / PIXELS_PER_THREAD  # the map's pixel (regions_spec's default)
    # a point within a map pixel of a block's edge may fall either side: leave those out
    x = np.mod(uv[:, 0] * extent[0], rmap.size_mm[0])
    edges = rmap.end_edges_mm[np.r_[0, np.flatnonzero(np.diff(rmap.index[0])) + 1, rmap.index.shape[1]]]
    clear = np.abs(x[:, None] - edges[None, :]).min(axis=1) > pixel
    assert clear.sum() > 0.9 * n and set(expected_region[clear]) == {0, 1}
    si = _interaction(mi, n, rng, uv)
    wo = mi.Vector3f(*(np.array(v, dtype=np.float32) for v in rng.normal(size=(3, n))))
    wo = dr.normalize(wo)
    ctx = mi.BSDFContext()
    s1, s2 = mi.Float(rng.random(n).astype(np.float32)), mi.Point2f(rng.random((2, n)).astype(np.float32))
    got = _queries(both, ctx, si, wo, s1, s2)
    for k, bsdf in enumerate(alone):
        ref = _queries(bsdf, ctx, si, wo, s1, s2)
        lanes = clear & (expected_region == k)
        for name in got:
            np.testing.assert_array_equal(got[name][..., lanes], ref[name][..., lanes], err_msg=f"{name}, region {k}")
    dark_eval, light_eval = (_queries(b, ctx, si, wo, s1, s2)["eval"] for b in alone)
    assert np.abs(dark_eval - light_eval).max() > 0.01  # the regions' fits do differ here


def _queries(bsdf, ctx, si, wo, s1, s2) -> dict:
    import drjit as dr

    bs, weight = bsdf.sample(ctx, si, s1, s2)
    out = {"eval": bsdf.eval(ctx, si, wo), "pdf": bsdf.pdf(ctx, si, wo), "null": bsdf.eval_null_transmission(si),
           "wo": bs.wo, "sample_pdf": bs.pdf, "weight": weight}
    dr.eval(*out.values())
    return {name: np.array(value) for name, value in out.items()}


def test02_two_regions_of_one_fit_render_as_that_fit(rgb, tmp_path):
    """The curtain (all bounces) with both regions given the same fit is the single-fit curtain, to the bit."""
    from weave_sim.render.regions import regions_spec
    from weave_sim.render.scenes import curtain_extent_mm

    draft = _big_blocks()
    rmap = region_map(draft, weave_regions(draft.interlacement()))
    fit = _fit(tmp_path, "light", LIGHT)
    one, _ = _render(rgb, fit, max_depth=6)
    two, _ = _render(rgb, regions_spec(rmap, [fit, fit], curtain_extent_mm()), max_depth=6)
    assert one.mean() > 0
    np.testing.assert_array_equal(two, one)


def test03_a_dark_and_a_light_region_each_show_their_fit(rgb, tmp_path):
    """Direct light only (each pixel then depends on the BSDF where its camera ray meets the curtain): over the
    pixels wholly inside the dark (light) region, the regions' render minus the all-dark (all-light) render, pixel
    by pixel with the same random numbers, averages 0 within 4 standard errors of those differences, while the
    dark and the light renders there differ by far more than that."""
    from weave_sim.render.regions import regions_spec
    from weave_sim.render.scenes import curtain_extent_mm

    draft = _big_blocks()
    regions = weave_regions(draft.interlacement())
    rmap = region_map(draft, regions)
    dark, light = _fit(tmp_path, "dark", DARK), _fit(tmp_path, "light", LIGHT)
    mixed, scene = _render(rgb, regions_spec(rmap, [dark, light], curtain_extent_mm()))
    alone = [_render(rgb, dark)[0], _render(rgb, light)[0]]
    seen, interior = _pixel_regions(rgb, scene, rmap, curtain_extent_mm())
    for k in (0, 1):
        inside = interior & (seen == k)
        assert inside.sum() >= 20, (k, inside.sum())
        diff = (mixed - alone[k]).mean(axis=-1)[inside]
        other = (alone[1 - k] - alone[k]).mean(axis=-1)[inside]
        tolerance = 4.0 * diff.std(ddof=1) / np.sqrt(diff.size)
        assert abs(diff.mean()) <= tolerance, (k, diff.mean(), tolerance)
        assert abs(other.mean()) > max(tolerance, 4.0 * other.std(ddof=1) / np.sqrt(other.size)), k


def test04_colour_textures_are_normalised_per_region(rgb):
    """A draft whose twill block has dark red ends and whose plain block white ones: each region's drawdown
    texture averages 1 per channel over that region's crossings (its fit carries the region's mean colour), not
    over the whole cloth."""
    from weave_sim.render.regions import region_textures

    draft = _two_blocks()
    colours = np.r_[np.tile([[0.5, 0.05, 0.05]], (16, 1)), np.tile([[1.0, 1.0, 1.0]], (12, 1))]
    draft = replace(draft, warp_colors=colours)
    rmap = region_map(draft, weave_regions(draft.interlacement()))
    textures = region_textures(draft, rmap.index, (1000.0, 800.0))
    assert len(textures) == 2
    for k, spec in enumerate(textures):
        for face in ("texture", "texture_back"):
            cells = np.array(spec[face]["data"])
            within = cells[rmap.index == k].mean(axis=0)
            np.testing.assert_allclose(within, 1.0, rtol=1e-5)
            assert np.abs(cells.reshape(-1, 3).mean(axis=0) - 1.0).max() > 0.05  # not the whole cloth's mean
