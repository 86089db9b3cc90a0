"""The stages of one fabric's catalogue entry, each a plain function of files.

A stage reads the draft (and the folders of the stages it depends on) and writes its files
into an empty folder; it returns a small JSON-able summary that the index page shows. The
stages are the library calls ``weave-sim run`` and ``render`` make:

=========  ==========  ===========================================================================
stage      needs       writes
=========  ==========  ===========================================================================
draft      --          ``info.json`` (:func:`weave.defaults.info_document`), ``drawdown.png``
tile       draft       ``tile.png`` (the yarn-level tile, :func:`weave.preview.render_tile`)
sweep      draft       ``sweep.csv`` (+ ``.json``, ``.exr``; :func:`sim.simulate_draft`), ``sweep.png``
fit        sweep       ``params.json`` (:func:`fit.fit_sweep`, ``model="auto"`` by default; its source the
                       ``sweep.csv`` linked beside it), ``fit.png``, ``params.md``
klems      fit         ``klems.xml`` (LBNL BSDF with the tile's ballistic part), ``bsdf.xml`` (Mitsuba)
render     fit         ``curtain.png`` (+ ``.exr``; with frames > 1 ``.mp4`` and ``.webp``)
=========  ==========  ===========================================================================

Every stage is deterministic for given inputs and :class:`Settings` (fixed seeds, the fit in
one process), so a stage run twice, on any worker, writes the same bytes.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from weave_sim.catalogue.store import link_or_copy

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
    variant : Mitsuba variant of the tracer (None: ``$WEAVE_SIM_VARIANT`` or ``llvm_ad_mono``,
        resolved when the catalogue is planned, so that it is part of every stage's address); an RGB
        variant traces the draft's colours and the curtain then shows its drawdown (README: Colour)
    render_variant : Mitsuba variant of the curtain renders (None: ``llvm_ad_rgb``)
    resolution : (width, height) of the curtain render, pixels
    spp : samples per pixel of the render
    frames, fps : the animation (frames 1: a still only)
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

    def resolved(self) -> Settings:
        """These settings with the variants made explicit (they enter the content addresses)."""
        from weave_sim.render.render_scene import DEFAULT_VARIANT
        from sim.variant import default_variant

        return dataclasses.replace(self, variant=self.variant or default_variant(),
                                   render_variant=self.render_variant or DEFAULT_VARIANT,
                                   resolution=tuple(int(v) for v in self.resolution))

    def check(self) -> None:
        """InputError for settings out of range (before any work: a render's would fail on a worker late)."""
        from fit.models import MODEL_NAMES
        from weave_sim.render.render_scene import check_render_options
        from weave.errors import InputError

        if not 0 < self.rel_error < 1:
            raise InputError(f"--rel-error must lie in (0, 1), not {self.rel_error}", section="--rel-error")
        if self.model != "auto" and self.model not in MODEL_NAMES:
            raise InputError(f"unknown model {self.model!r}; choose auto or one of {', '.join(MODEL_NAMES)}",
                             section="--model")
        check_render_options(self.resolution, self.spp, self.frames, self.fps)

    def relevant(self, stage: str) -> dict:
        """The settings that shape ``stage``'s output (what its content address hashes)."""
        keys = {"draft": (), "tile": (), "sweep": ("rel_error", "seed", "preset", "variant"), "fit": ("model",),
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
    from weave.defaults import info_document
    from weave.drawdown_plot import render_drawdown
    from weave.wif import read_wif

    draft = read_wif(fabric)
    doc = info_document(draft)
    (folder / "info.json").write_text(json.dumps(doc, indent=1) + "\n")
    render_drawdown(draft, folder / "drawdown.png", dpi=100)
    return {"title": doc.get("title") or fabric.stem, "weave": doc.get("weave", ""),
            "cover": doc["cover"]["total"], "openness": doc.get("openness"),
            "repeat": doc.get("repeat"), "ends": doc.get("ends"), "picks": doc.get("picks"),
            "threads_per_cm": doc.get("threads_per_cm"),
            "colors": [c["rgb"] for side in ("warp", "weft") for c in doc["colors"][side]][:6]}


def _tile(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    from weave.geometry import build_tile_report, draft_tile_arguments
    from weave.preview import render_tile
    from weave.wif import read_wif

    draft = read_wif(fabric)
    tile, report = build_tile_report(**draft_tile_arguments(draft))
    ends, picks = tile.interlacement.shape[1], tile.interlacement.shape[0]
    render_tile(tile, folder / "tile.png", warp_colors=draft.warp_colors[:ends], weft_colors=draft.weft_colors[:picks])
    return {"triangles": int(tile.triangle_count), "period_mm": [float(v) for v in tile.period],
            "thickness_mm": float(tile.z_range[1] - tile.z_range[0]),
            "tolerance_mm": float(report.tolerance_reached_mm)}


def _sweep(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    from sim import simulate_draft
    from sim.sweep_plot import plot_sweep

    result = simulate_draft(fabric, preset=settings.preset, rel_error=settings.rel_error, seed=settings.seed,
                            variant=settings.variant)
    result.write(folder / "sweep.csv")
    plot_sweep(result.columns, folder / "sweep.png", title=fabric.name)
    return {"median_rel_error": float(result.median_rel_error), "photons": int(result.photons),
            "converged": bool(result.converged)}


def _fit(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    import numpy as np

    import fit
    from fit.export import export_text, load_records
    from fit.plot_fit import plot_fit
    from fit.sources import load_sweep

    sweep = inputs["sweep"] / "sweep.csv"
    result = fit.fit_sweep(sweep, model=settings.model, workers=1)  # one process: the same bytes on any worker
    params = folder / "params.json"
    # The PARAMS.json names its sweep as "sweep.csv", beside it (with its sidecar): the same bytes
    # in every site, and a download that keeps working where it is saved.
    result.write(params, source_file="sweep.csv")
    for name in ("sweep.csv", "sweep.json"):
        link_or_copy(inputs["sweep"] / name, folder / name)
    data = load_sweep(sweep, side="T")
    plot_fit(data, result.predict(data), folder / "fit.png", title=f"{fabric.name}: {result.name}, log10 RMS {result.metrics['log10_rms']:.3f}")
    (folder / "params.md").write_text(export_text(load_records([params]), "md"))
    return {"model": result.name, "why": result.selection.get("reason", ""), "log10_rms": float(result.metrics["log10_rms"]),
            "t_scattered_normal": float(np.clip(result.hemispherical(np.array([[0.0, 0.0, 1.0]]))[0], 0, 1))}


def _klems(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    from fit.export import export_klems, klems_source, load_records, mitsuba_snippet
    from weave_sim.twin.klems_fabric import fabric_for_export

    params = inputs["fit"] / "params.json"
    records = load_records([params])
    facts = fabric_for_export(*klems_source(records), wif=fabric, variant=settings.variant)
    # named as the download beside it, not by its place in this site's store
    export_klems([dataclasses.replace(r, path="params.json") for r in records], folder / "klems.xml", facts=facts)
    (folder / "bsdf.xml").write_text(mitsuba_snippet(records, base=inputs["fit"]))
    return {"openness": float(facts.openness) if facts.openness is not None else None}


def _render(fabric: Path, folder: Path, inputs: dict, settings: Settings) -> dict:
    from weave_sim.render.model_terms import is_colour_fit
    from weave_sim.render.render_scene import render_fabric
    from weave_sim.twin.klems_fabric import ballistic_table

    params = inputs["fit"] / "params.json"
    ballistic = ballistic_table(params, variant=settings.render_variant, wif=fabric)
    colour = is_colour_fit(params)  # a colour sweep's fit: the drawdown as texture
    result = render_fabric(folder / "curtain.png", params, None, ballistic, resolution=settings.resolution,
                           spp=settings.spp, frames=settings.frames, fps=settings.fps,
                           variant=settings.render_variant, seed=settings.seed, fabric=fabric if colour else None)
    return {"files": sorted(Path(f).name for f in result.files)}


_STAGE_FUNCTIONS = {"draft": _draft, "tile": _tile, "sweep": _sweep, "fit": _fit, "klems": _klems,
                    "render": _render}
