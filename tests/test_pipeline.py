"""The pipeline as library stages (weave_sim.pipeline): its settings checked when made, run_pipeline from a
script, a stage writing what its subcommand writes, and ``weave-sim run`` stopped by Ctrl-C in the sweep."""

from __future__ import annotations

import json

import pytest

from helpers import SAMPLES
from sweep_standin import with_standin
from weave.errors import InputError
from weave_sim.cli.main import main
from weave_sim.pipeline import PipelineSettings, plan, run_pipeline

PLAIN = SAMPLES / "plain.wif"
#: A coarse sweep and a quick model: what is tested is the stages, not the numbers (tested elsewhere).
QUICK = PipelineSettings(rel_error=0.5, model="two-lobe", workers=1)


def _tile_options(**kw):
    from weave.geometry import TileOptions

    return TileOptions(**kw)


def _sweep_options(**kw):
    from sim.sweep import SweepOptions

    return SweepOptions(**kw)


def _render_options(**kw):
    from weave_sim.render.render_scene import RenderOptions

    return RenderOptions(**kw)


@pytest.mark.parametrize("make, kwargs, message", [
    (PipelineSettings, {"rel_error": 0.0}, r"\[--rel-error\]: --rel-error must lie in \(0, 1\)"),
    (PipelineSettings, {"side": "X"}, "--side must be one of T, R, both"),
    (PipelineSettings, {"model": "nope"}, "unknown model 'nope'"),
    (PipelineSettings, {"workers": 0}, "--workers must be at least 1"),
    (PipelineSettings, {"drawdown_dpi": -1}, "must be positive"),
    (_tile_options, {"fill": 1.2}, "fill must lie in"),
    (_tile_options, {"section_exponent": (2.0, 30.0)}, "section exponent"),
    (_tile_options, {"weft_cv": [0.1, 1.5]}, "weft CV"),
    (_tile_options, {"tolerance_mm": -1.0}, "tolerance"),
    (_sweep_options, {"photons": 100, "rel_error": 0.1}, "not both"),
    (_sweep_options, {"lights": "some"}, "lights must be one of"),
    (_render_options, {"spp": 0}, "out of range"),
])
def test01_settings_are_checked_when_made(make, kwargs, message):
    with pytest.raises(InputError, match=message) as err:
        make(**kwargs)
    assert "\n" not in str(err.value)


def test02_the_plan_follows_the_side():
    names = {side: [s.name for s in plan(PipelineSettings(side=side))] for side in ("T", "R", "both")}
    start = ["info", "drawdown", "geometry", "simulate"]
    assert names == {"T": start + ["fit", "export", "klems"], "R": start + ["fit R", "export"],
                     "both": start + ["fit", "fit R", "export", "klems"]}
    assert PipelineSettings(model="two-lobe").model_for("R") == "auto"
    assert PipelineSettings(model="reflect-lobe").model_for("R") == "reflect-lobe"


@pytest.fixture(scope="module")
def piped(mi, tmp_path_factory):
    out = tmp_path_factory.mktemp("piped") / "plain"
    return run_pipeline(PLAIN, out, settings=QUICK)


def test03_run_pipeline_writes_every_stage_and_summarises_it(piped):
    assert list(piped.stages) == [s.name for s in plan(QUICK)]
    written = {path.name for result in piped.stages.values() for path in result.files.values()}
    assert written == {p.name for p in piped.folder.iterdir()} == {
        "info.json", "drawdown.png", "tile.ply", "tile.png", "sweep.csv", "sweep.json", "sweep.exr", "sweep.png",
        "params.json", "fit.png", "params.md", "klems.xml"}
    summary = json.loads(json.dumps(piped.summary))  # JSON-able as it is
    assert summary["info"]["weave"] and 0 < summary["info"]["cover"] <= 1
    assert summary["simulate"]["converged"] and summary["simulate"]["median_rel_error"] <= QUICK.rel_error
    assert summary["fit"]["model"] == "two-lobe" and 0 < summary["fit"]["t_scattered_normal"] < 1
    assert 0 < summary["klems"]["openness"] < 1 and summary["export"] == {"rows": 1}
    assert piped.stages["fit"].value.name == "two-lobe"


def test04_a_stage_writes_what_its_subcommand_writes(piped, tmp_path, capsys):
    """The fit stage and ``weave-sim fit`` with the same options: the same PARAMS.json but for the run times."""
    sweep = piped.folder / "sweep.csv"
    assert main(["fit", str(sweep), "-o", str(tmp_path / "p.json"), "--model", "two-lobe"]) == 0
    capsys.readouterr()

    def timeless(doc):
        if isinstance(doc, dict):
            return {k: timeless(v) for k, v in doc.items() if k not in ("seconds", "fit_seconds")}
        return [timeless(v) for v in doc] if isinstance(doc, list) else doc

    stage, command = (json.loads(p.read_text()) for p in (piped.folder / "params.json", tmp_path / "p.json"))
    assert timeless(stage) == timeless(command)


def test05_ctrl_c_in_the_sweep_stops_run_with_the_sweep_so_far(mi, tmp_path, capsys, monkeypatch):
    """The stand-in tracer is interrupted in its second batch: run prints the sweep's lines and the
    interruption, exits 1, and leaves the stages before it and the incomplete, resumable sweep."""
    with_standin(monkeypatch, interrupt_at=1)
    out = tmp_path / "out"
    assert main(["run", str(PLAIN), "-o", str(out), "--no-progress"]) == 1
    captured = capsys.readouterr()
    assert "[4/7] simulate" in captured.out and "INCOMPLETE: interrupted (Ctrl-C)" in captured.out
    assert "[5/7]" not in captured.out and "run: all outputs" not in captured.out
    assert captured.err.count("\n") == 1 and captured.err.startswith("weave-sim: interrupted:")
    assert {p.name for p in out.iterdir()} == {"info.json", "drawdown.png", "tile.ply", "tile.png", "sweep.csv",
                                               "sweep.json", "sweep.exr", "sweep.resume.npz", "sweep.png"}
