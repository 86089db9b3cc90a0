"""Colour by default: one decision (sim.variant.variant_for_draft) of the variant a draft's sweep runs
in, used by ``simulate``, ``run`` (the pipeline's settings) and the catalogue.

No sweep runs here: the commands' sweeps are replaced by stand-ins that record the variant they get.
"""

from __future__ import annotations

import pytest

from helpers import SAMPLES
from sim.variant import COLOUR_VARIANT, DEFAULT_VARIANT, thread_colours, variant_for_draft
from weave.wif import read_wif
from weave_sim.cli.main import main


@pytest.fixture(autouse=True)
def no_env_variant(monkeypatch):
    monkeypatch.delenv("WEAVE_SIM_VARIANT", raising=False)


@pytest.mark.parametrize("name, colours, variant", [
    ("plain.wif", 1, DEFAULT_VARIANT),  # off-white warp and weft 7.4 ΔE apart: one colour
    ("sampler_twill_plain.wif", 1, DEFAULT_VARIANT),
    ("gingham.wif", 2, COLOUR_VARIANT),
    ("satin_colour.wif", 2, COLOUR_VARIANT),
    ("twill_stripe.wif", 3, COLOUR_VARIANT),
])
def test01_the_draft_s_colours_choose_the_variant(name, colours, variant):
    draft = read_wif(SAMPLES / name)
    assert thread_colours(draft) == colours
    choice = variant_for_draft(draft)
    assert choice.variant == variant and variant_for_draft(SAMPLES / name) == choice
    if variant == COLOUR_VARIANT:
        assert choice.note == (f"colour: the draft has {colours} thread colours, so the sweep runs in llvm_ad_rgb "
                               "(--variant llvm_ad_mono for grey)")
    else:
        assert choice.note is None


def test02_an_asked_variant_or_the_environment_decides(monkeypatch):
    gingham = SAMPLES / "gingham.wif"
    assert variant_for_draft(gingham, "llvm_ad_mono") == ("llvm_ad_mono", None)
    assert variant_for_draft(SAMPLES / "plain.wif", "llvm_ad_rgb") == ("llvm_ad_rgb", None)
    monkeypatch.setenv("WEAVE_SIM_VARIANT", "llvm_ad_mono")
    assert variant_for_draft(gingham) == ("llvm_ad_mono", None)


class _Stop(Exception):
    pass


@pytest.mark.parametrize("name, extra, variant, said", [
    ("gingham.wif", [], COLOUR_VARIANT, True),
    ("gingham.wif", ["--variant", "llvm_ad_mono"], "llvm_ad_mono", False),
    ("plain.wif", [], DEFAULT_VARIANT, False),
])
def test03_simulate_and_run_use_it_and_say_it(tmp_path, monkeypatch, capsys, name, extra, variant, said):
    import sim
    import weave_sim.pipeline

    seen = {}

    def fake_simulate(fabric, options, **kw):
        seen["simulate"] = kw["variant"]
        raise _Stop

    def fake_run(fabric, out, *, settings, **kw):
        seen["run"] = settings.variant
        raise _Stop

    monkeypatch.setattr(sim, "simulate_draft", fake_simulate)
    monkeypatch.setattr(weave_sim.pipeline, "run_pipeline", fake_run)
    for command in (["simulate", str(SAMPLES / name), "-o", str(tmp_path / "s.csv")],
                    ["run", str(SAMPLES / name), "-o", str(tmp_path / "run")]):
        assert main(command + extra + ["--no-progress"]) != 0  # the stand-in stops it
        out = capsys.readouterr().out
        assert ("so the sweep runs in llvm_ad_rgb" in out) == said
    assert seen == {"simulate": variant, "run": variant}


def test04_the_pipeline_and_the_catalogue_resolve_it_per_draft():
    from weave_sim.catalogue.engine import plan
    from weave_sim.catalogue.stages import Settings
    from weave_sim.pipeline import PipelineSettings

    settings, note = PipelineSettings().for_draft(SAMPLES / "gingham.wif")
    assert settings.variant == COLOUR_VARIANT and note.startswith("colour: the draft has 2 thread colours")
    catalogue = Settings().resolved()
    assert catalogue.variant is None
    gingham, plain = plan([SAMPLES / "gingham.wif", SAMPLES / "plain.wif"], catalogue)
    assert gingham.settings.variant == COLOUR_VARIANT and plain.settings.variant == DEFAULT_VARIANT
    # a grey draft's stages keep the addresses they had when the variant was resolved to mono for all
    (old,) = plan([SAMPLES / "plain.wif"], Settings(variant=DEFAULT_VARIANT).resolved())
    assert plain.addresses == old.addresses
    (mono,) = plan([SAMPLES / "gingham.wif"], Settings(variant=DEFAULT_VARIANT).resolved())
    assert mono.addresses["sweep"] != gingham.addresses["sweep"]
