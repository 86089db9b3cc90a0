"""The stages of one fabric's catalogue entry, each a plain function of files.

A stage reads the draft (and the folders of the stages it depends on) and writes its files
into an empty folder; it returns a small JSON-able summary that the index page shows. The
stages are those of ``weave-sim run`` (:mod:`weave_sim.pipeline.stages`, with the catalogue's
:meth:`Settings.pipeline`: files that name each other by name, one fit process per worker)
and the render stage (:func:`weave_sim.render.stage.render_stage`):

=========  ==========  ===========================================================================
stage      needs       writes
=========  ==========  ===========================================================================
draft      --          ``info.json`` (:func:`weave.defaults.info_document`), ``drawdown.png``
tile       draft       ``tile.png`` (the yarn-level tile, :func:`weave.preview.render_tile`)
sweep      draft       ``sweep.csv`` (+ ``.json``, ``.exr``; :func:`sim.simulate_draft`), ``sweep.png``
fit        sweep       ``params.json`` (:func:`fit.fit_sweep`, ``model="auto"`` by default; its source the
                       ``sweep.csv`` linked beside it), ``fit.png``, ``params.md``; with side both
                       ``params.R.json``, ``fit.R.png``; ``hemispherical.png`` (:func:`hemispherical_chart`)
klems      fit         ``klems.xml`` (LBNL BSDF with the tile's ballistic part), ``bsdf.xml`` (Mitsuba)
render     fit         ``curtain.png`` (+ ``.exr``, ``.noisy.exr``; frames > 1: ``.mp4``, ``.webp``), ``evening.png``
=========  ==========  ===========================================================================

Every stage is deterministic for given inputs and :class:`Settings` (fixed seeds, the fit in
one process), so a stage run twice, on any worker, writes the same bytes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from weave_sim.pipeline import (PipelineSettings, drawdown_stage, export_stage, fit_stage, geometry_stage, info_stage,
                                klems_stage, simulate_stage)

#: Stage name -> the stages it needs (in the order they run within a fabric).
NEEDS = {"draft": (), "tile": ("draft",), "sweep": ("draft",), "fit": ("sweep",), "klems": ("fit",),
         "render": ("fit",)}
STAGES = tuple(NEEDS)


@dataclass(frozen=True)
class Settings:
    """What a catalogue is built with (every field but ``render_variant`` shapes the numbers).

    rel_error : the sweep's median relative standard error target (``simulate --rel-error``)
    seed : seed of the sweep and of the renders (frame k: seed + k)
    preset : the sweep layout (``"ogm3"``, docs/formats.md)
    model : the macroscopic model fitted (``"auto"``: chosen by cross-validation, :func:`fit.select_model`)
    variant : Mitsuba variant of the tracer (None: ``$WEAVE_SIM_VARIANT``, else each draft's by its
        colours, :func:`sim.variant.variant_for_draft`; resolved per fabric when the catalogue is
        planned, :meth:`for_fabric`, so that it is part of every stage's address); an RGB
        variant traces the draft's colours and the curtain then shows its drawdown (README: Colour)
    render_variant : Mitsuba variant of the curtain renders (None: ``llvm_ad_rgb``)
    resolution : (width, height) of the curtain render, pixels
    spp : samples per pixel of the render
    frames, fps : the animation (frames 1: a still only)
    side : what the sweep simulates and the fit stage fits (default ``"both"``: the evening still needs the
        reflection fit; ``"T"`` leaves it and the evening out)
    region : a weave region's name (``"A"``, ...) or ``"all"``: each draft replaced by its regions' repeats
        alone, each an entry of its own (:func:`weave_sim.catalogue.engine.region_fabrics`); None (default):
        the drafts as they stand. Not in any address: a region's own WIF is its entry's draft
    """

    rel_error: float = 0.03
    seed: int = 0
    preset: str = "ogm3"
    model: str = "auto"
    variant: str | None = None
    render_variant: str | None = None
    resolution: tuple = (320, 240)
    spp: int = 16
    frames: int = 12
    fps: float = 12.0
    side: str = "both"
    region: str | None = None

    def resolved(self) -> Settings:
        """These settings with the render variant and ``$WEAVE_SIM_VARIANT`` made explicit (the sweep's
        variant, if still None, is each draft's: :meth:`for_fabric`)."""
        import os

        from weave_sim.render.render_scene import DEFAULT_VARIANT

        return dataclasses.replace(self, variant=self.variant or os.environ.get("WEAVE_SIM_VARIANT") or None,
                                   render_variant=self.render_variant or DEFAULT_VARIANT,
                                   resolution=tuple(int(v) for v in self.resolution))

    def for_fabric(self, draft) -> tuple:
        """``(settings, note)``: these settings with the variant ``draft`` runs in and the line saying why
        (:meth:`weave_sim.pipeline.PipelineSettings.for_draft`: the one decision)."""
        pipeline, note = self.pipeline().for_draft(draft)
        return dataclasses.replace(self, variant=pipeline.variant), note

    def check(self) -> None:
        """InputError for settings out of range (before any work: a render's would fail on a worker late)."""
        self.pipeline()
        self.render_options()

    def pipeline(self) -> PipelineSettings:
        """The settings of the pipeline's stages: ``weave-sim run``'s but for a catalogue's files (each stage
        in a folder of its own that names the others' files by name, the Mitsuba fragment beside the
        Klems file, no tile mesh, a 100 dpi drawdown, figures titled by the draft's name) and one fit
        process (a stage runs in one Dask worker)."""
        return PipelineSettings(rel_error=self.rel_error, seed=self.seed, preset=self.preset, model=self.model,
                                side=self.side, variant=self.variant, workers=1, drawdown_dpi=100, tile_mesh=False,
                                sweep_title="{fabric}", fit_title="{fabric}: {model}, log10 RMS {log10_rms:.3f}",
                                portable=True, mitsuba=True)

    def render_options(self):
        """The :class:`weave_sim.render.render_scene.RenderOptions` of the curtain renders."""
        from weave_sim.render.render_scene import RenderOptions

        return RenderOptions(resolution=self.resolution, spp=self.spp, frames=self.frames, fps=self.fps,
                             variant=self.render_variant, seed=self.seed)

    def relevant(self, stage: str) -> dict:
        """The settings that shape ``stage``'s output (what its content address hashes)."""
        keys = {"draft": (), "tile": (), "sweep": ("rel_error", "seed", "preset", "variant", "side"), "fit": ("model",),
                "klems": ("variant",),
                "render": ("render_variant", "resolution", "spp", "frames", "fps", "seed")}[stage]
        values = dataclasses.asdict(self)
        return {k: list(values[k]) if isinstance(values[k], tuple) else values[k] for k in keys}


def run_stage(stage: str, fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    """Run ``stage`` of ``fabric`` into the empty ``folder``; its summary.

    ``inputs`` maps each needed stage's name to its (finished) folder.
    """
    return _STAGE_FUNCTIONS[stage](Path(fabric), Path(folder), {k: Path(v) for k, v in inputs.items()}, settings)


def _draft(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    pipeline = settings.pipeline()
    summary = info_stage(fabric, folder, pipeline).summary
    drawdown_stage(fabric, folder, pipeline)
    return summary


def _tile(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    return geometry_stage(fabric, folder, settings.pipeline()).summary


def _sweep(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    return simulate_stage(fabric, folder, settings.pipeline()).summary


def _fit(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    pipeline = settings.pipeline()
    fits = {side: fit_stage(fabric, folder, pipeline, sweep=inputs["sweep"], side=side)
            for side in pipeline.fit_sides}
    summary = dict(fits["T"].summary)
    if "R" in fits:
        summary["reflection"] = fits["R"].summary
    export_stage(fabric, folder, pipeline, fit=folder)  # params.md beside its PARAMS.json
    hemispherical_chart({side: result.value for side, result in fits.items()}, folder / "hemispherical.png",
                        title=Path(fabric).stem)
    return summary


#: Incidence angles of :func:`hemispherical_chart`, degrees from the normal.
CHART_ANGLES = tuple(range(0, 86, 5))


def hemispherical_chart(fits: dict, path: Path, *, title: str = "") -> None:
    """A small PNG: each fit's directional-hemispherical T or R (scattered part, the fit's
    ``hemispherical``) against the incidence angle, light along the weft (azimuth 0) and the warp (90)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from weave.atomic import atomic_path
    from weave.frame import direction

    theta = np.asarray(CHART_ANGLES, dtype=float)
    fig, ax = plt.subplots(figsize=(4.0, 2.8), dpi=100)
    for side, fitted in fits.items():
        colour = {"T": "tab:blue", "R": "tab:red"}.get(side, "k")
        for azimuth, style in ((0.0, "-"), (90.0, "--")):
            values = fitted.hemispherical(direction(90.0 - theta, np.full_like(theta, azimuth)))
            ax.plot(theta, np.clip(values, 0.0, 1.0), style, color=colour,
                    label=f"{side}, light along the {'weft' if azimuth == 0 else 'warp'}")
    ax.set_xlabel("incidence from the normal (°)")
    ax.set_ylabel("hemispherical T, R (scattered)")
    ax.set_xlim(0, 85)
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def _klems(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    return klems_stage(fabric, folder, settings.pipeline(), fit=inputs["fit"]).summary


def _render(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    from weave_sim.render.stage import render_stage

    return render_stage(fabric, folder, settings.render_options(), fit=inputs["fit"]).summary


_STAGE_FUNCTIONS = {"draft": _draft, "tile": _tile, "sweep": _sweep, "fit": _fit, "klems": _klems,
                    "render": _render}
