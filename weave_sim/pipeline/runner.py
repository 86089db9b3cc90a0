"""The whole pipeline on one draft: :func:`run_pipeline` runs the stages of :func:`plan` in order."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from weave.atomic import check_writable
from weave.errors import InputError
from weave.last_build import reusing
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
    """What :func:`run_pipeline` did: the output folder and every stage's :class:`StageResult`, in order."""

    folder: Path
    stages: dict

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
                 before: Callable | None = None, after: Callable | None = None) -> PipelineResult:
    """Run the whole pipeline on the draft ``fabric`` into the folder ``out_dir``: what ``weave-sim run`` does.

    The stages of :func:`plan` run in order in one process, which builds the draft's tile and
    tracer scene once (:func:`weave.last_build.reusing`). A draft that cannot be read, or whose
    ``[PRIVATE WEAVE-SIM]`` section is bad, stops the run before ``out_dir`` is made; a failing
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
    stages = plan(settings)
    results = {}
    with reusing():  # the tile and scene built once, shared by geometry, simulate and the Klems export
        for number, stage in enumerate(stages, start=1):
            if before is not None:
                before(stage, number, len(stages))
            t0 = time.perf_counter()
            result: StageResult = stage.function(fabric, out, settings, **{name: out for name in stage.needs})
            results[stage.name] = result
            if after is not None:
                after(stage, result, time.perf_counter() - t0)
    return PipelineResult(out, results)
