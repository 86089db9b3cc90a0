"""A sweep carries the weight cut at the collision bound: in the result, the sidecar and the summary;
above 1e-4 it warns, above 1e-2 it refuses (the stand-in tracer says how much it cut)."""

from __future__ import annotations

import json
import warnings

import pytest
from sweep_standin import StandInTracer, stand_in_sweep

from sim.presets import load_preset
from sim.truncation import TruncationWarning
from weave.errors import InputError


def sweep(truncated, **kwargs):
    return stand_in_sweep(None, load_preset("ogm3"), trace=StandInTracer(truncated=truncated), photons=400,
                          batch_photons=100, **kwargs)


def test01_carried_into_result_and_sidecar(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", TruncationWarning)
        res = sweep(0.0)
    assert res.truncated is not None and res.truncated.shape == (48,) and res.truncated.max() == 0.0
    paths = res.write(tmp_path / "s.csv", exr=False)
    side = json.loads(paths["json"].read_text())
    assert side["truncated"] == 0.0
    assert all(record["truncated"] == 0.0 for record in side["hemispherical"])


def test02_warns_above_1e_4():
    with pytest.warns(TruncationWarning, match="collision bound"):
        res = sweep(5e-4)
    assert res.truncated.max() == pytest.approx(5e-4)


def test03_refuses_above_1e_2():
    with pytest.raises(InputError, match="albedo") as exc:
        sweep(0.02)
    assert "\n" not in str(exc.value) and "0.02" in str(exc.value)


def test04_simulate_summary_shows_it():
    from weave_sim.cli.cmd_simulate import summary

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = sweep(5e-4)
    res.meta.setdefault("budget", {"rel_error": None})
    text = summary(res, {}, 0.0, "x.wif")
    assert "truncated weight (walks cut at the collision bound, in A): 0.0005" in text
