"""The pipeline as library stages: draft -> drawdown -> tile -> sweep -> fitted model -> table and Klems file.

One call runs it all on a draft, as ``weave-sim run`` does::

    from weave_sim.pipeline import PipelineSettings, run_pipeline
    done = run_pipeline("wif_samples/plain.wif", "out/plain", settings=PipelineSettings(rel_error=0.05))
    done.summary        # {"info": {...}, "simulate": {"median_rel_error": ...}, "fit": {"log10_rms": ...}, ...}

Each stage is also a function of its own (:mod:`weave_sim.pipeline.stages`: ``info_stage``,
``drawdown_stage``, ``geometry_stage``, ``simulate_stage``, ``fit_stage``, ``export_stage``,
``klems_stage``) from the draft, the folders of the stages before it and the
:class:`PipelineSettings` to files in a folder and a :class:`StageResult` (the files, a small
JSON-able summary and the library's own result). ``weave-sim run`` calls them in order
(:func:`run_pipeline`); the catalogue calls the same functions, each stage in a folder of its own,
adds the render stage (:func:`weave_sim.render.stage.render_stage`) and runs them on Dask.

Layer: above :mod:`weave_sim.twin` (the Klems file's fabric facts), below :mod:`weave_sim.render`.
"""

from weave_sim.pipeline.runner import PipelineResult, Stage, plan, run_pipeline
from weave_sim.pipeline.settings import PipelineSettings
from weave_sim.pipeline.stages import (StageInterrupted, StageResult, drawdown_stage, export_stage, fit_stage,
                                       geometry_stage, info_stage, klems_stage, params_name, simulate_stage)

__all__ = ["PipelineResult", "PipelineSettings", "Stage", "StageInterrupted", "StageResult", "drawdown_stage",
           "export_stage", "fit_stage", "geometry_stage", "info_stage", "klems_stage", "params_name", "plan",
           "run_pipeline", "simulate_stage"]
