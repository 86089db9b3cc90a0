"""The pipeline's render stage: the curtain room through a fitted fabric, as a stage of
:mod:`weave_sim.pipeline` (it lives here, where the renderer is importable)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from weave_sim.pipeline.stages import StageResult, params_name
from weave_sim.render.render_scene import DEFAULT_VARIANT, RenderOptions, render_fabric


def render_stage(fabric, folder, options: RenderOptions, *, fit) -> StageResult:
    """``curtain.png`` (+ ``.exr``, denoised, and ``.noisy.exr`` unless ``options.denoise`` is False; with ``options.frames > 1`` also ``.mp4`` and ``.webp``): the curtain
    room lit through the transmission fit in the folder ``fit`` (:func:`weave_sim.render.render_scene.render_fabric`);
    where the folder has a reflection fit too, ``evening.png`` (+ ``.exr``): the evening still, the room side
    lit by the lamps and seen in the reflection fit (``options.lighting`` and ``frames`` aside).

    The ballistic part comes from the draft's tile (:func:`weave_sim.twin.klems_fabric.ballistic_table`);
    a colour sweep's fit shows the draft's drawdown as the curtain's texture. Called like the stages
    of :mod:`weave_sim.pipeline.stages`, with :class:`RenderOptions` as its settings. Summary: the
    names of the files written; ``value`` the RenderResult.
    """
    from weave_sim.render.model_terms import is_colour_fit
    from weave_sim.twin.klems_fabric import ballistic_table

    params = Path(fit) / params_name("T")
    ballistic = ballistic_table(params, variant=options.variant or DEFAULT_VARIANT, wif=fabric)
    colour = is_colour_fit(params)  # a colour sweep's fit: the drawdown as texture
    reflection = Path(fit) / params_name("R")

    def draw(output, lighting: RenderOptions, evening: bool):
        return render_fabric(output, params, reflection if evening else None, ballistic, lighting,
                             fabric=fabric if colour else None)

    return _stills(Path(folder), options, draw, reflection.is_file())


def regions_render_stage(regions, folder, options: RenderOptions, *, fabric=None) -> StageResult:
    """:func:`render_stage` for a draft of several weave regions run with ``--region all``: the curtain textured by
    region (:mod:`weave_sim.render.regions`: each region's fit where the draft has that region); ``evening.png``
    where every region has a reflection fit. ``regions``: a :class:`weave_sim.render.regions.RegionFits`, or the
    ``regions.json`` of that run, read with its regions' folders (:func:`weave_sim.render.regions.read_region_fits`;
    ``fabric``: the whole draft, default the one ``regions.json`` names)."""
    from weave_sim.render.regions import RegionFits, read_region_fits

    fits = regions if isinstance(regions, RegionFits) else \
        read_region_fits(regions, fabric, variant=options.variant or DEFAULT_VARIANT)

    def draw(output, lighting: RenderOptions, evening: bool):
        return render_fabric(output, options=lighting, regions=fits if evening else fits.without_reflection())

    return _stills(Path(folder), options, draw, fits.reflection)


def _stills(folder: Path, options: RenderOptions, draw, evening: bool) -> StageResult:
    """``draw(output, options, evening)`` for ``curtain.png`` (day, ``options.frames``) and, with ``evening``,
    ``evening.png`` (one frame); the stage's files keyed by what follows ``curtain.`` and by the evening's names."""
    folder.mkdir(parents=True, exist_ok=True)
    result = draw(folder / "curtain.png", dataclasses.replace(options, lighting="day"), False)
    # keyed by what follows "curtain.": png, exr, noisy.exr, mp4, webp; the evening's as "evening.png", ...
    files = {Path(f).name.split(".", 1)[1]: Path(f) for f in result.files}
    written = list(result.files)
    if evening:
        done = draw(folder / "evening.png", dataclasses.replace(options, lighting="evening", frames=1), True)
        files.update({Path(f).name: Path(f) for f in done.files})
        written += done.files
    return StageResult(files, {"files": sorted(Path(f).name for f in written)}, result)
