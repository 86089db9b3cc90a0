"""``weave_bsstdf_regions``: a cloth of several weave regions, each drawn with its own fit.

A sampler or a block weave holds several weaves (:mod:`weave.regions`), each swept and fitted on its own repeat
(``weave-sim run --region all``). The curtain then shows each region's fit where the draft has that region: the
plugin looks the region up at the shading point's ``si.uv`` in the draft's region map
(:mod:`weave.region_map`, an image of one repeat as a ``bitmap`` texture, ``nearest``, ``repeat``, scaled to the
cloth's real size: u, v in [0, 1] span ``extent_mm``, so the repeat shows ``extent / repeat`` times each way, as
the drawdown of :mod:`weave_sim.render.texture` does; end 1 at u = 0, pick 1 at v = 0) and evaluates, samples and
weighs that region's ``weave_bsstdf`` (:mod:`weave_sim.render.bsdf`): every one of its methods is the chosen
region's, so each region keeps its own energy cap, ballistic part and colour.

Load it as ``{"type": "weave_bsstdf_regions", "regions": n, "map": <bitmap>, "region_0": <weave_bsstdf>, ...}``
(:func:`regions_spec` builds it); :func:`weave_sim.render.bsdf.register` registers it with ``weave_bsstdf``.
Every region's BSDF is evaluated on every lane and the region's result selected, so the cost grows with the
number of regions (a handful). A colour fit's drawdown texture is normalised per region
(:func:`region_textures`): each region's fit carries that region's mean colour.
"""

from __future__ import annotations

import numpy as np

PLUGIN_NAME = "weave_bsstdf_regions"

#: The region map's pixel, as a share of the smallest thread spacing: a block's edge (on a thread boundary)
#: lands within this share of a thread.
PIXELS_PER_THREAD = 4


def map_texture(image, extent_mm) -> dict:
    """The ``bitmap`` dictionary of a :class:`weave.region_map.RegionImage` (the region index as a raw float, looked
    up ``nearest``) over a mesh whose u, v in [0, 1] span ``extent_mm`` (x, y) mm of cloth."""
    import mitsuba as mi

    repeats = [float(e) / s for e, s in zip(extent_mm, image.size_mm)]
    pixels = np.ascontiguousarray(image.pixels[..., None], dtype=np.float32)
    return {"type": "bitmap", "data": mi.TensorXf(pixels), "raw": True, "filter_type": "nearest",
            "wrap_mode": "repeat", "to_uv": mi.ScalarTransform4f().scale([repeats[0], repeats[1], 1.0])}


def region_textures(draft, index: np.ndarray, extent_mm) -> list:
    """For each region ``k`` (``index``: (picks, ends), the region of each crossing, :attr:`weave.region_map.RegionMap.index`),
    the drawdown textures of :func:`weave_sim.render.texture.drawdown_textures` normalised over that region's
    crossings (mean 1 per channel there, as its fit's colour is that region's mean); ``{}`` for a draft of one colour."""
    from weave_sim.render.texture import drawdown_textures

    return [drawdown_textures(draft, extent_mm, within=index == k) or {} for k in range(int(index.max()) + 1)]


def regions_spec(region_map, fits: list, extent_mm, mm_per_pixel: float | None = None) -> dict:
    """The ``weave_bsstdf_regions`` dictionary: ``fits`` one ``weave_bsstdf`` dictionary per region of
    ``region_map`` (:class:`weave.region_map.RegionMap`), in its order; the map's image at ``mm_per_pixel``
    (default the smallest thread spacing over :data:`PIXELS_PER_THREAD`); ``extent_mm`` the cloth's size over the
    mesh's u, v (:func:`weave_sim.render.scenes.curtain_extent_mm`)."""
    if len(fits) != len(region_map.names):
        raise ValueError(f"{len(fits)} fits for {len(region_map.names)} regions")
    if mm_per_pixel is None:
        spacing = np.concatenate([np.diff(region_map.end_edges_mm), np.diff(region_map.pick_edges_mm)])
        mm_per_pixel = float(spacing.min()) / PIXELS_PER_THREAD
    spec = {"type": PLUGIN_NAME, "regions": len(fits), "map": map_texture(region_map.image(mm_per_pixel), extent_mm)}
    spec.update({f"region_{k}": fit for k, fit in enumerate(fits)})
    return spec


def plugin_class():
    """The plugin class, built for the current variant (registered by :func:`weave_sim.render.bsdf.register`)."""
    import drjit as dr
    import mitsuba as mi

    class WeaveRegions(mi.BSDF):
        """One ``weave_bsstdf`` per region, chosen by the region map at ``si.uv`` (module docstring)."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            count = int(props.get("regions"))
            self.bsdfs = [props.get(f"region_{k}") for k in range(count)]
            self.map = props.get("map")
            components = max(b.component_count() for b in self.bsdfs)
            self.m_components = [_union(b.flags(c) for b in self.bsdfs if c < b.component_count())
                                 for c in range(components)]
            self.m_flags = _union(b.flags() for b in self.bsdfs)

        def region(self, si, active):
            """The region index at ``si.uv`` (UInt32)."""
            return mi.UInt32(dr.round(self.map.eval_1(si, active)))

        def _each(self, si, active, call, start):
            """``call(bsdf, mask)`` of each region's BSDF, each lane keeping its own region's result (``start``
            where none: outside every region's index, which the map never holds)."""
            active = mi.Bool(active)
            if len(self.bsdfs) == 1:
                return call(self.bsdfs[0], active)
            index = self.region(si, active)
            result = start
            for k, bsdf in enumerate(self.bsdfs):
                mask = active & (index == k)
                result = dr.select(mask, call(bsdf, mask), result)
            return result

        def sample(self, ctx, si, sample1, sample2, active=True):
            return self._each(si, active, lambda b, m: b.sample(ctx, si, sample1, sample2, m),
                              (dr.zeros(mi.BSDFSample3f), mi.Spectrum(0.0)))

        def eval(self, ctx, si, wo, active=True):
            return self._each(si, active, lambda b, m: b.eval(ctx, si, wo, m), mi.Spectrum(0.0))

        def pdf(self, ctx, si, wo, active=True):
            return self._each(si, active, lambda b, m: b.pdf(ctx, si, wo, m), mi.Float(0.0))

        def eval_pdf(self, ctx, si, wo, active=True):
            return self._each(si, active, lambda b, m: b.eval_pdf(ctx, si, wo, m), (mi.Spectrum(0.0), mi.Float(0.0)))

        def eval_null_transmission(self, si, active=True):
            return self._each(si, active, lambda b, m: b.eval_null_transmission(si, m), mi.Spectrum(0.0))

        def eval_diffuse_reflectance(self, si, active=True):
            return self._each(si, active, lambda b, m: b.eval_diffuse_reflectance(si, m), mi.Spectrum(0.0))

        def to_string(self):
            return f"WeaveRegions[{len(self.bsdfs)} regions: {', '.join(b.to_string() for b in self.bsdfs)}]"

    def _union(flags):
        total = 0
        for f in flags:
            total |= int(f)
        return total

    return WeaveRegions
