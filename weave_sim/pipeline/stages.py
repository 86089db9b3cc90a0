"""The pipeline's stages, each a function from its inputs to files in a folder and a small summary.

Every stage is called ``stage(fabric, folder, settings, **inputs)``: ``fabric`` the WIF draft,
``folder`` where it writes (made if missing), ``settings`` a
:class:`~weave_sim.pipeline.settings.PipelineSettings`, and ``inputs`` the folders of the stages
it reads from, by name (``sweep=``, ``fit=``; in ``weave-sim run`` every stage shares one folder,
in the catalogue each has its own). It returns a :class:`StageResult`. Each file is written
whole or not at all.

==========  ======  =====================================================================================
stage       reads   writes
==========  ======  =====================================================================================
info        --      ``info.json`` (:func:`weave.defaults.info_document`)
drawdown    --      ``drawdown.png`` (:func:`weave.drawdown_plot.render_drawdown`)
geometry    --      ``tile.ply`` (``tile_mesh``) and ``tile.png`` (:func:`weave.geometry.build_tile_report`)
simulate    --      ``sweep.csv`` (+ ``.json``, ``.exr``; :func:`sim.simulate_draft`) and ``sweep.png``
fit         sweep   ``params.json`` and ``fit.png`` (:func:`fit.fit_sweep`); for ``side="R"`` ``params.R.json``
                    and ``fit.R.png``
export      fit     ``params.md``, the table of the fits (:func:`fit.export.export_text`)
klems       fit     ``klems.xml``, the LBNL BSDF with the tile's ballistic part (:func:`fit.export.export_klems`);
                    ``bsdf.xml`` (``mitsuba``)
==========  ======  =====================================================================================

The render stage, which needs :mod:`weave_sim.render`, is
:func:`weave_sim.render.stage.render_stage`. For fixed settings every stage writes the same
bytes on every run (but for the timings in the JSON records).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from weave.atomic import link_or_copy, write_text
from weave.errors import InputError
from weave_sim.pipeline.settings import PipelineSettings


@dataclass(frozen=True)
class StageResult:
    """What a stage did.

    Attributes
    ----------
    files : dict of str -> Path
        The files written, by role (``"csv"``, ``"png"``, ...), in the order written.
    summary : dict
        A few JSON-able figures of the result (what a catalogue's index shows).
    value : object
        The library's own result, for a caller that wants more: the info document, (Tile,
        GeometryReport), the SweepResult, the FitResult, (KlemsBSDF, ExportFabric); not JSON.
    seconds : dict of str -> float
        Wall time of parts of the stage (``writing`` of the sweep).
    """

    files: dict
    summary: dict = field(default_factory=dict)
    value: object = None
    seconds: dict = field(default_factory=dict)


class StageInterrupted(KeyboardInterrupt):
    """Ctrl-C during a stage that keeps what it had done: ``result`` is the stage's result so far
    (the simulate stage's incomplete sweep, written with its resume state)."""

    def __init__(self, result: StageResult):
        super().__init__("stage interrupted")
        self.result = result


def params_name(side: str) -> str:
    """The PARAMS.json of a side's fit in a stage folder: ``params.json`` (T) or ``params.R.json``."""
    return "params.json" if side == "T" else f"params.{side}.json"


def info_stage(fabric, folder, settings: PipelineSettings) -> StageResult:
    """``info.json``: what the draft is and what it leaves unsaid (:func:`weave.defaults.info_document`).

    The draft is read and checked before ``folder`` is made: an unreadable draft, or one whose
    ``[PRIVATE WEAVE-SIM]`` section is bad, raises InputError and leaves nothing behind. The
    summary: title, weave class, cover, openness, repeat, ends, picks, threads per cm and the
    first six yarn colours.
    """
    from weave.defaults import info_document
    from weave.wif import read_wif

    fabric, folder = Path(fabric), Path(folder)
    doc = info_document(read_wif(fabric))
    problem = doc["defaults"].get("settings_error")  # info only notes it; every later stage would stop on it
    if problem:
        raise InputError(problem)
    folder.mkdir(parents=True, exist_ok=True)
    write_text(folder / "info.json", json.dumps(doc, indent=1) + "\n")
    summary = {"title": doc.get("title") or fabric.stem, "weave": doc.get("weave", ""),
               "cover": doc["cover"]["total"], "openness": doc.get("openness"),
               "repeat": doc.get("repeat"), "ends": doc.get("ends"), "picks": doc.get("picks"),
               "threads_per_cm": doc.get("threads_per_cm"),
               "colors": [c["rgb"] for side in ("warp", "weft") for c in doc["colors"][side]][:6]}
    return StageResult({"json": folder / "info.json"}, summary, doc)


def drawdown_stage(fabric, folder, settings: PipelineSettings) -> StageResult:
    """``drawdown.png``: the weavers' draft picture at ``settings.drawdown_dpi``."""
    from weave.drawdown_plot import render_drawdown
    from weave.wif import read_wif

    png = _folder(folder) / "drawdown.png"
    render_drawdown(read_wif(fabric), png, dpi=settings.drawdown_dpi)
    return StageResult({"png": png})


def geometry_stage(fabric, folder, settings: PipelineSettings) -> StageResult:
    """``tile.ply`` (with ``settings.tile_mesh``) and ``tile.png``: the draft's periodic yarn tile.

    Summary: triangles, period (mm), thickness (mm) and the tolerance reached (mm); ``value``
    the (Tile, GeometryReport). A tile over ``settings.max_memory_gb`` is refused before ``folder``
    is made (a default tolerance coarsened to fit, as in the simulate stage).
    """
    from sim.budget import check_draft, tile_limits
    from weave.geometry import build_tile_report, draft_tile_inputs, save_ply
    from weave.preview import render_tile
    from weave.wif import read_wif

    draft = read_wif(fabric)
    check_draft(draft, settings.max_memory_gb)
    repeat, options = draft_tile_inputs(draft, **tile_limits(settings.max_memory_gb))
    folder = _folder(folder)
    tile, report = build_tile_report(*repeat, options)
    files = {}
    if settings.tile_mesh:
        files["ply"] = folder / "tile.ply"
        save_ply(tile, files["ply"])
    ends, picks = tile.interlacement.shape[1], tile.interlacement.shape[0]
    files["png"] = folder / "tile.png"
    render_tile(tile, files["png"], warp_colors=draft.warp_colors[:ends], weft_colors=draft.weft_colors[:picks])
    summary = {"triangles": int(tile.triangle_count), "period_mm": [float(v) for v in tile.period],
               "thickness_mm": float(tile.z_range[1] - tile.z_range[0]),
               "tolerance_mm": float(report.tolerance_reached_mm)}
    return StageResult(files, summary, (tile, report))


def simulate_stage(fabric, folder, settings: PipelineSettings) -> StageResult:
    """``sweep.csv`` with its sidecar ``sweep.json`` and image ``sweep.exr`` (:func:`sim.simulate_draft`),
    and ``sweep.png``, the paper-style figure.

    Summary: the median relative error reached, photons per light direction, and whether the
    sweep is complete (a time limit may stop it short: then ``converged`` is False). ``value``
    is the SweepResult; ``seconds["writing"]`` the time its files took.

    Raises
    ------
    StageInterrupted
        Ctrl-C during the batches, once the sweep so far is written (incomplete, resumable).
    """
    from sim import simulate_draft
    from sim.sweep import SweepInterrupted, SweepOptions
    from sim.sweep_plot import plot_sweep

    folder = _folder(folder)
    options = SweepOptions(side=settings.side, rel_error=settings.rel_error, seed=settings.seed,
                           progress=settings.progress)
    interrupted = False
    try:
        result = simulate_draft(fabric, options, preset=settings.preset, variant=settings.variant,
                                max_memory_gb=settings.max_memory_gb)
    except SweepInterrupted as exc:
        result, interrupted = exc.result, True
    t0 = time.perf_counter()
    files = result.write(folder / "sweep.csv")
    files["png"] = folder / "sweep.png"
    plot_sweep(result.columns, files["png"], title=settings.sweep_title.format(
        fabric=Path(fabric).name, sweep="sweep.csv", preset=result.preset.name, variant=result.meta["variant"]))
    summary = {"median_rel_error": float(result.median_rel_error), "photons": int(result.photons),
               "converged": bool(result.converged)}
    done = StageResult(files, summary, result, {"writing": time.perf_counter() - t0})
    if interrupted:
        raise StageInterrupted(done)
    return done


def fit_stage(fabric, folder, settings: PipelineSettings, *, sweep, side: str = "T") -> StageResult:
    """``params.json`` and ``fit.png`` (``params.R.json``, ``fit.R.png`` for ``side="R"``): the model
    :meth:`~PipelineSettings.model_for` ``side`` fitted to the sweep in the folder ``sweep``
    (:func:`fit.fit_sweep`), and the figure of data against fit.

    Summary: the model, why ``auto`` chose it, the log10 RMS, and the scattered hemispherical
    transmittance (reflectance for R) at normal incidence; ``value`` the FitResult.
    """
    import numpy as np

    import fit
    from fit.plot_fit import plot_fit
    from fit.sources import load_sweep

    folder, csv = _folder(folder), Path(sweep) / "sweep.csv"
    result = fit.fit_sweep(csv, model=settings.model_for(side), side=side, workers=settings.fit_workers)
    params = folder / params_name(side)
    files = {"params": params}
    if settings.portable:  # the PARAMS.json names its sweep as "sweep.csv", beside it with its sidecar
        result.write(params, source_file="sweep.csv")
        if folder.resolve() != csv.parent.resolve():
            for role, name in (("csv", "sweep.csv"), ("json", "sweep.json")):
                if not (folder / name).exists():  # the other side's fit linked it already
                    link_or_copy(csv.parent / name, folder / name)
                files[role] = folder / name
    else:
        result.write(params)
    data = load_sweep(csv, side=side)
    files["png"] = folder / ("fit.png" if side == "T" else f"fit.{side}.png")
    plot_fit(data, result.predict(data), files["png"], title=settings.fit_title.format(
        fabric=Path(fabric).name, sweep=csv.name, preset=settings.preset, variant=settings.variant,
        model=result.name, log10_rms=result.metrics["log10_rms"]))
    normal = float(np.clip(result.hemispherical(np.array([[0.0, 0.0, 1.0]]))[0], 0, 1))
    summary = {"model": result.name, "why": result.selection.get("reason", ""),
               "log10_rms": float(result.metrics["log10_rms"]), f"{side.lower()}_scattered_normal": normal}
    return StageResult(files, summary, result)


def export_stage(fabric, folder, settings: PipelineSettings, *, fit) -> StageResult:
    """``params.md``: the Markdown table of the fits of ``settings.fit_sides`` in the folder ``fit``."""
    from fit.export import export_text, load_records

    records = load_records([Path(fit) / params_name(side) for side in settings.fit_sides])
    md = _folder(folder) / "params.md"
    write_text(md, export_text(records, "md"))
    return StageResult({"md": md}, {"rows": len(records)}, records)


def klems_stage(fabric, folder, settings: PipelineSettings, *, fit) -> StageResult:
    """``klems.xml``: the LBNL Klems BSDF of the fits in the folder ``fit`` (transmission, and with
    ``side="both"`` reflection), with the ballistic part and thickness from the draft's tile
    (:func:`weave_sim.twin.klems_fabric.fabric_for_export`); with ``settings.mitsuba`` also
    ``bsdf.xml``, the Mitsuba 3 fragment.

    Summary: the openness (T_b at normal incidence); ``value`` the (KlemsBSDF, ExportFabric), whose
    ``warnings`` say what the file lacks.
    """
    from fit.export import export_klems, klems_source, load_records, mitsuba_snippet
    from weave_sim.twin.klems_fabric import fabric_for_export

    if "T" not in settings.fit_sides:
        raise InputError("a Klems file needs the transmission fit: run with side T or both", section="--side")
    folder, fits = _folder(folder), Path(fit)
    records = load_records([fits / params_name(side) for side in settings.fit_sides])
    facts = fabric_for_export(*klems_source(records), wif=fabric, variant=settings.variant)
    named = [dataclasses.replace(r, path=Path(r.path).name) for r in records] if settings.portable else records
    files = {"xml": folder / "klems.xml"}
    bsdf, facts = export_klems(named, files["xml"], facts=facts)
    if settings.mitsuba:
        files["mitsuba"] = folder / "bsdf.xml"
        write_text(files["mitsuba"], mitsuba_snippet(records, base=fits))
    summary = {"openness": float(facts.openness) if facts.openness is not None else None}
    return StageResult(files, summary, (bsdf, facts))


def _folder(folder) -> Path:
    """``folder`` as a Path, made if missing."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return folder
