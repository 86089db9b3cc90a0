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

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from weave.errors import InputError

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
    """For each region ``k`` (``index``: (picks, ends), the region of each crossing,
    :attr:`weave.region_map.RegionMap.index`), the drawdown textures of
    :func:`weave_sim.render.texture.drawdown_textures` normalised over that region's crossings (mean 1 per channel
    there, as its fit's colour is that region's mean); ``{}`` for a draft of one colour."""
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


@dataclass(frozen=True)
class RegionFits:
    """Each weave region's fits on one draft: what the curtain textured by region draws.

    Attributes
    ----------
    draft : weave.draft.Draft
        The whole draft (its cloth: where each region lies).
    regions : tuple of weave.regions.Region
        Its regions (:func:`weave.regions.weave_regions`).
    fits : tuple of dict
        Per region, in that order: ``transmission`` (a PARAMS.json path), ``reflection`` (one, or None) and
        ``ballistic`` (the plugin's table, ``""`` for none): the region's own run.
    """

    draft: object
    regions: tuple
    fits: tuple

    @property
    def reflection(self) -> bool:
        """Every region has a reflection fit (the evening needs them all)."""
        return all(f.get("reflection") for f in self.fits)

    def without_reflection(self) -> RegionFits:
        """The same with the transmission fits only (the day still, as :func:`weave_sim.render.stage.render_stage`
        draws one fit)."""
        return replace(self, fits=tuple({**f, "reflection": None} for f in self.fits))

    def spec(self, extent_mm) -> dict:
        """The ``weave_bsstdf_regions`` dictionary over a mesh of ``extent_mm`` (a variant must be set): each
        region's ``weave_bsstdf`` with its drawdown normalised over the region where a fit has colour channels."""
        from weave.region_map import region_map
        from weave_sim.render.model_terms import is_colour_fit
        from weave_sim.render.render_scene import plugin_spec

        rmap = region_map(self.draft, self.regions)
        colour = any(is_colour_fit(f["transmission"]) for f in self.fits)
        textures = region_textures(self.draft, rmap.index, extent_mm) if colour else [{}] * len(self.fits)
        fits = [{**plugin_spec(f["transmission"], f.get("reflection"), f.get("ballistic", "")), **texture}
                for f, texture in zip(self.fits, textures)]
        return regions_spec(rmap, fits, extent_mm)


def read_region_fits(regions_json, fabric=None, variant: str | None = None) -> RegionFits:
    """The :class:`RegionFits` of a ``run --region all`` folder: its ``regions.json``, each region's folder's
    ``params.json`` (and ``params.R.json`` where written) with the ballistic part of the region's own tile
    (:func:`weave_sim.twin.klems_fabric.ballistic_table`, in ``variant``), and the whole draft, ``fabric`` or the
    WIF ``regions.json`` names (its ``file``, relative to its folder).

    Raises
    ------
    InputError
        A missing or unreadable file, a region without its transmission fit, or a draft whose regions are not those
        of ``regions.json`` (one line naming the file).
    """
    from weave.regions import weave_regions
    from weave.wif import read_wif

    path = Path(regions_json)
    try:
        doc = json.loads(path.read_text())
        listed = doc["regions"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"not the regions.json of weave-sim run --region all ({exc.__class__.__name__})",
                         file=str(path)) from None
    wif = Path(fabric) if fabric else path.parent / str(doc.get("file", ""))
    if not wif.is_file():
        raise InputError("the draft of these regions was not found: give --fabric FABRIC.wif", file=str(path),
                         section="file")
    draft = read_wif(wif)
    regions = weave_regions(draft.interlacement())
    found = [(r.name, [list(map(list, c)) for c in r.cells]) for r in regions]
    if found != [(r.get("name"), r.get("cells")) for r in listed]:
        raise InputError(f"{wif} has {len(regions)} regions that are not those listed here: not the draft of this "
                         "run", file=str(path), section="regions")
    folders = [path.parent / str(entry.get("folder", "")) for entry in listed]
    return region_fits(draft, regions, folders, [folder / "region.wif" for folder in folders], variant, file=path)


def region_fits(draft, regions, folders, wifs, variant: str | None = None, file=None) -> RegionFits:
    """The :class:`RegionFits` of ``draft``'s ``regions``, region ``k``'s fits in ``folders[k]`` (its
    ``params.json``, and ``params.R.json`` where written), its ballistic part from the tile of ``wifs[k]`` (its repeat
    alone; :func:`weave_sim.twin.klems_fabric.ballistic_table` in ``variant``). InputError (naming ``file``) for a
    region without its transmission fit."""
    from weave_sim.pipeline.stages import params_name
    from weave_sim.twin.klems_fabric import ballistic_table

    fits = []
    for region, folder, wif in zip(regions, map(Path, folders), wifs):
        transmission, reflection = folder / params_name("T"), folder / params_name("R")
        if not transmission.is_file():
            raise InputError(f"region {region.name} has no transmission fit ({transmission}): run it with "
                             "--side T or both", file=str(file or folder), section="regions")
        fits.append({"transmission": str(transmission),
                     "reflection": str(reflection) if reflection.is_file() else None,
                     "ballistic": ballistic_table(transmission, variant=variant, wif=wif)})
    return RegionFits(draft=draft, regions=tuple(regions), fits=tuple(fits))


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
