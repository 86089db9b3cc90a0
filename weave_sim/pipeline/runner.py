"""The whole pipeline on one draft: :func:`run_pipeline` runs the stages of :func:`plan` in order."""

from __future__ import annotations

import functools
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

from weave.atomic import check_writable, write_text
from weave.errors import InputError
from weave.last_build import reusing
from weave.wif import read_wif
from weave_sim.pipeline.settings import PipelineSettings
from weave_sim.pipeline.stages import (StageResult, drawdown_stage, export_stage, fit_stage, geometry_stage,
                                       info_stage, klems_stage, simulate_stage)


class Stage(NamedTuple):
    """One step of :func:`plan`: its name, its function (:mod:`weave_sim.pipeline.stages`) and the names of
    the stages whose folders it reads (its keyword inputs)."""

    name: str
    function: Callable
    needs: tuple = ()


@dataclass(frozen=True)
class PipelineResult:
    """What :func:`run_pipeline` did: the output folder and every stage's :class:`StageResult`, in order;
    with ``settings.region`` the run of each region instead (``regions``: name -> its PipelineResult, in
    ``folder/regions/NAME``; ``stages`` empty) and ``files["regions"]``, the summary ``regions.json``."""

    folder: Path
    stages: dict
    regions: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)

    @property
    def summary(self) -> dict:
        """Stage name -> its JSON-able summary."""
        return {name: result.summary for name, result in self.stages.items()}


def plan(settings: PipelineSettings) -> list:
    """The stages :func:`run_pipeline` runs, in order: info, drawdown, geometry, simulate, a fit per
    side (``fit``, ``fit R``), export (the Markdown table) and, with a transmission fit, klems."""
    stages = [Stage("info", info_stage), Stage("drawdown", drawdown_stage), Stage("geometry", geometry_stage),
              Stage("simulate", simulate_stage)]
    stages += [Stage("fit" if side == "T" else f"fit {side}", functools.partial(fit_stage, side=side), ("sweep",))
               for side in settings.fit_sides]
    stages.append(Stage("export", export_stage, ("fit",)))
    if "T" in settings.fit_sides:
        stages.append(Stage("klems", klems_stage, ("fit",)))
    return stages


def run_pipeline(fabric, out_dir, *, settings: PipelineSettings | None = None,
                 before: Callable | None = None, after: Callable | None = None,
                 region_start: Callable | None = None) -> PipelineResult:
    """Run the whole pipeline on the draft ``fabric`` into the folder ``out_dir``: what ``weave-sim run`` does.

    The stages of :func:`plan` run in order in one process, which builds the draft's tile and
    tracer scene once (:func:`weave.last_build.reusing`). A draft that cannot be read, whose
    ``[PRIVATE WEAVE-SIM]`` section is bad, or whose tile cannot fit ``settings.max_memory_gb``
    (:func:`sim.budget.check_draft`, in a fraction of a second) stops the run before ``out_dir`` is made; a failing
    stage stops it with its own exception, leaving the earlier stages' files in place.

    Parameters
    ----------
    fabric : str or Path
        The WIF draft.
    out_dir : str or Path
        The output folder (made if missing; the files of :mod:`weave_sim.pipeline.stages`).
    settings : PipelineSettings, optional
        Sweep error, seed, side, model, variant, ... (default ``PipelineSettings()``; a variant of None
        is decided by the draft's colours, :meth:`PipelineSettings.for_draft`).
    before, after : callable, optional
        ``before(stage, number, total)`` as each :class:`Stage` starts (numbered from 1) and
        ``after(stage, result, seconds)`` with its :class:`StageResult` and wall time as it ends
        (``weave-sim run`` prints its lines there).
    region_start : callable, optional
        With ``settings.region``: ``region_start(region, fabric, folder)`` as each region's run starts, with
        its :class:`weave.regions.Region`, the WIF of its repeat alone and its folder.

    Returns
    -------
    PipelineResult

    Raises
    ------
    InputError
        A missing or bad draft, an output folder that cannot be written, or a stage's bad input.
    weave_sim.pipeline.stages.StageInterrupted
        Ctrl-C during the sweep, once the sweep so far is written (its ``result``).

    Examples
    --------
    >>> from weave_sim.pipeline import PipelineSettings, run_pipeline                # doctest: +SKIP
    >>> done = run_pipeline("wif_samples/plain.wif", "out/plain",
    ...                     settings=PipelineSettings(rel_error=0.05, side="both"))  # doctest: +SKIP
    >>> done.summary["fit"]["log10_rms"], done.stages["klems"].files["xml"]         # doctest: +SKIP
    """
    settings = settings or PipelineSettings()
    fabric, out = Path(fabric), Path(out_dir)
    if not fabric.is_file():
        raise InputError("no such WIF file", file=str(fabric))
    settings, _ = settings.for_draft(fabric)  # the variant: --variant, else by the draft's colours
    check_writable(out, folder=True, section="-o")
    if settings.region is not None:
        return _run_regions(fabric, out, settings, before, after, region_start)
    stages = plan(settings)
    results = {}
    with reusing():  # the tile and scene built once, shared by geometry, simulate and the Klems export
        _check_budget(read_wif(fabric), settings)  # before any file: a draft that cannot fit is refused at once
        for number, stage in enumerate(stages, start=1):
            if before is not None:
                before(stage, number, len(stages))
            t0 = time.perf_counter()
            result: StageResult = stage.function(fabric, out, settings, **{name: out for name in stage.needs})
            results[stage.name] = result
            if after is not None:
                after(stage, result, time.perf_counter() - t0)
    return PipelineResult(out, results)


def _check_budget(draft, settings: PipelineSettings) -> None:
    """InputError where the draft's tile cannot fit the memory budget (:func:`sim.budget.check_draft`)."""
    from sim.budget import check_draft

    check_draft(draft, settings.max_memory_gb)


def _run_regions(fabric: Path, out: Path, settings: PipelineSettings, before, after, region_start) -> PipelineResult:
    """:func:`run_pipeline` with ``settings.region``: each region chosen (:func:`weave.regions.select_regions`)
    checked against the budget first, then its repeat alone (:func:`weave.regions.region_draft`) written to
    ``out/regions/NAME/region.wif`` and run into that folder; ``out/regions.json`` says each one's share and blocks,
    and names the draft (``file``, relative to ``out``)."""
    from weave.regions import region_draft, select_regions
    from weave.wif_writer import write_wif

    draft = read_wif(fabric)
    chosen = [(region, region_draft(draft, region)) for region in select_regions(draft, settings.region)]
    for _, alone in chosen:
        _check_budget(alone, settings)
    alone_settings = replace(settings, region=None)
    done, summary = {}, []
    for region, alone in chosen:
        folder = out / "regions" / region.name
        folder.mkdir(parents=True, exist_ok=True)
        wif = folder / "region.wif"
        write_text(wif, write_wif(alone))
        if region_start is not None:
            region_start(region, wif, folder)
        done[region.name] = run_pipeline(wif, folder, settings=alone_settings, before=before, after=after)
        summary.append({"name": region.name, "weave": region.weave, "repeat": list(region.size),
                        "fraction": region.fraction, "cells": [list(map(list, c)) for c in region.cells],
                        "folder": f"regions/{region.name}"})
    files = {"regions": out / "regions.json"}
    wif = os.path.relpath(fabric.resolve(), out.resolve())  # the whole draft, from the folder (the curtain's map)
    write_text(files["regions"], json.dumps({"fabric": fabric.name, "file": wif, "regions": summary}, indent=1) + "\n")
    return PipelineResult(out, {}, done, files)
