"""The yarns' dielectric surface as calibrated parameters (``surface_index``, ``surface_roughness``): written into the
twin's draft and read back, their boxes and stage, the one-line refusals (a roughness without a surface, a surface
beside a coating), a calibration that frees the index end to end, and a synthetic twin behind a surface whose
optics and index the calibration finds again, not its roughness (``validate``)."""

from __future__ import annotations

import json

import pytest

from helpers import SAMPLES, with_private
from test_calibrate import TINY


def _draft(**keys):
    """The plain sample with these ``[PRIVATE WEAVE-SIM]`` keys (:func:`helpers.with_private`'s spelling)."""
    from weave.wif import read_wif

    return with_private(read_wif(SAMPLES / "plain.wif"), **keys)


def test01_the_surface_is_written_read_back_and_dropped_at_index_1(tmp_path):
    """calibrated_draft writes Surface Index and Surface Roughness where the index is above 1, draft_values reads them
    back through a WIF file; at index 1 the draft gets no surface key (it is written as before)."""
    from weave.private_settings import settings
    from weave.wif import read_wif
    from weave.wif_writer import save_wif
    from weave_sim.twin.parameters import calibrated_draft, draft_values

    plain = _draft()
    twin = calibrated_draft(plain, {"surface_index": 1.45, "surface_roughness": 0.2})
    save_wif(twin, tmp_path / "twin.wif")
    config = settings(read_wif(tmp_path / "twin.wif"))
    assert (config.surface.index, config.surface.roughness) == pytest.approx((1.45, 0.2))
    assert draft_values(read_wif(tmp_path / "twin.wif"))["surface_index"] == pytest.approx(1.45)
    bare = calibrated_draft(twin, {"surface_index": 1.0})
    assert not [k for k in bare.private if k.startswith("surface")]
    assert bare.private == calibrated_draft(plain, {}).private


def test02_the_boxes_and_the_stage():
    """The index's box is 1.2 to 2 (the surface on everywhere in it), the roughness's the schema's 0.05 to 1 on a log
    scale; neither is free by default; both extend the bare yarns in the surface stage, and a draft without a
    surface starts the index at the box's lower end."""
    from weave_sim.twin.calibrate import DEFAULT_FREE, _partition
    from weave_sim.twin.parameters import PARAMETERS, Coordinates, draft_values

    n, a = PARAMETERS["surface_index"], PARAMETERS["surface_roughness"]
    assert (n.lower, n.upper, n.transform) == (1.2, 2.0, "linear")
    assert (a.lower, a.upper, a.transform) == (0.05, 1.0, "log")
    assert not {"surface_index", "surface_roughness"} & set(DEFAULT_FREE)
    params = [PARAMETERS[k] for k in ("cover_warp", "sigma_t", "surface_index", "surface_roughness")]
    assert _partition(params) == ([0], [1], [2, 3])
    draft = _draft()
    coords = Coordinates(params, draft_values(draft), draft)
    assert coords.values(coords.unit(coords.base))["surface_index"] == pytest.approx(1.2)


@pytest.mark.parametrize("keys, free, message", [
    ({}, ("albedo", "surface_roughness"), "surface_roughness is free but the draft has no surface"),
    ({"Coating_Index": 1.5}, ("surface_index",), "a surface and a coating would be calibrated together"),
    ({"Surface_Index": 1.5}, ("coating_index",), "a surface and a coating would be calibrated together"),
])
def test03_what_cannot_be_calibrated_is_refused_in_one_line(keys, free, message):
    """A roughness free without a surface, a surface free beside the draft's coating, a coating free beside the
    draft's surface: one InputError line (the draft, --free, what to do); a roughness free on a draft with a
    surface is accepted."""
    from weave.errors import InputError
    from weave_sim.twin.parameters import PARAMETERS, Coordinates, draft_values

    draft = _draft(**keys)
    with pytest.raises(InputError, match=message) as caught:
        Coordinates([PARAMETERS[k] for k in free], draft_values(draft), draft)
    assert "\n" not in str(caught.value) and "--free" in str(caught.value)
    with_surface = _draft(Surface_Index=1.5)
    Coordinates([PARAMETERS["surface_roughness"]], draft_values(with_surface), with_surface)


def test04_a_calibration_frees_the_index(mi, tmp_path, capsys, monkeypatch):
    """``weave-sim calibrate --free albedo,surface_index`` on the plain sample (no surface of its own) at a tiny
    budget: the index is fitted within its box (the surface stage moved it from the box's lower end, 1.2), and the
    twin's draft carries the surface with the reported index."""
    from helpers import MECHO, SHARED_DATA
    import weave_sim.twin.calibrate as calibration
    from weave.private_settings import settings
    from weave.wif import read_wif
    from weave_sim.cli.main import main

    full = calibration.CalibrationSettings
    cheap = {**TINY, "fuzz_evaluations": 4, "final_walks": 128}  # the surface's walks are long (its inner reflections)
    monkeypatch.setattr(calibration, "CalibrationSettings", lambda **kw: full(**{**cheap, **kw}))
    out = tmp_path / "twin.wif"
    assert main(["calibrate", str(SHARED_DATA / MECHO), "--draft", str(SAMPLES / "plain.wif"), "-o", str(out),
                 "--free", "albedo,surface_index", "--train-max", "5", "--incidence-max", "13", "--baselines",
                 "none", "--no-progress"]) == 0
    capsys.readouterr()
    report = json.loads(out.with_suffix(".json").read_text())
    index = report["parameters"]["surface_index"]
    assert index["free"] and 1.2 <= index["value_written"] <= 2.0
    assert settings(read_wif(out)).surface.index == pytest.approx(index["value_written"], rel=1e-5)
    stages = {stage["name"]: stage for stage in report["search"]["stages"]}
    assert stages["surface"]["evaluations"] > 0 and index["value_written"] > 1.2


#: The synthetic twin with a surface: the plain sample's covers and optics of tests/test_calibrate.py (g 0.5 held)
#: behind a rough dielectric surface of index 1.5 and GGX roughness 0.15.
SURFACE_TRUTH = {"cover_warp": 0.45, "cover_weft": 0.45, "sigma_t": 10.0, "albedo": 0.8, "g": 0.5, "fill": 0.85,
                 "surface_index": 1.5, "surface_roughness": 0.15}
#: The parameters the surface twin frees, and the start off the truth each is calibrated from.
SURFACE_START = {"sigma_t": 6.0, "albedo": 0.65, "surface_index": 1.3, "surface_roughness": 0.3}
#: The largest standard error test05 accepts, so that its 3-standard-error windows are bounded: what
#: :func:`surface_twin` gives (σ_t 1.66, albedo 0.018, index 0.029) with 15 % room.
SURFACE_STDERR = {"sigma_t": 1.9, "albedo": 0.021, "surface_index": 0.033}


def _surface_calibration():
    """The calibration of :func:`surface_twin` (a function of its own, so that a script can run it alone)."""
    from test_calibrate import NOISE_LOG10, SMALL, start_draft, synthetic_blocks
    from weave_sim.twin.calibrate import CalibrationSettings, calibrate

    measured = synthetic_blocks(SURFACE_TRUTH, NOISE_LOG10, walks=16384)
    small = {**SMALL, "design_points": 6, "search_evaluations": 24, "fuzz_evaluations": 12, "refine_evaluations": 16,
             "walks": (2048, 4096, 8192), "final_walks": 4096, "seeds": 2, "train_blocks": ("front T", "front R")}
    return calibrate(measured, start_draft({**SURFACE_TRUTH, **SURFACE_START}), free=tuple(SURFACE_START),
                     settings=CalibrationSettings(**small))


@pytest.fixture(scope="module")
def surface_twin(mi):
    """The plain sample behind a rough dielectric surface (:data:`SURFACE_TRUTH`) simulated for the Klems basis
    (16384 walks) with 0.03 decades of noise, calibrated on its front T and R from :data:`SURFACE_START` (σ_t 6,
    albedo 0.65, index 1.3, roughness 0.3) with those four free (the covers held: not affordable at this size).
    About 10 to 12 minutes at load 5: a surface's walks are long (its inner reflections), an evaluation at 8192 walks
    on the search lights 8.5 s.

    What the sweep tells of the surface, on the same data (search lights, 8192 walks, seeds 0 / 1): the loss is
    0.060 / 0.062 at the truth; 0.077 / 0.080 at index 1.4 and 0.085 / 0.091 at roughness 0.10, but LOWER at
    index 1.6 (0.056 / 0.057) and roughness 0.225 (0.048 / 0.052). At 32768 walks (seed 0) the truth's 0.0408,
    index 1.6's 0.0401, roughness 0.225's 0.0381: the gap shrinks as 1 / walks (0.0122 -> 0.0028), the noise of
    a sharper lobe's simulation in the log residuals (its next-event estimates are spikier); extrapolated to
    endless walks the truth is lowest by 1 % only (0.0345 against 0.0349 and 0.0350). Below the truth the index
    and the roughness are determined, above it neither is at these budgets (8192 to 32768 walks)."""
    return _surface_calibration()


def _surface_found(result, names) -> dict:
    return {n: (result.values[n], result.stderr[n], SURFACE_TRUTH[n]) for n in names}


@pytest.mark.validate
def test05_a_synthetic_twin_with_a_surface_gives_back_its_optics_and_index(surface_twin):
    """:func:`surface_twin`: σ_t, albedo and the index each within 3 of its reported standard errors of the truth,
    errors bounded by :data:`SURFACE_STDERR`. Found σ_t 11.29 ± 1.66, albedo 0.842 ± 0.018, index 1.440 ± 0.029
    (0.8, 2.3 and 2.1 errors off; the Jacobian's errors alone, 0.12, 0.0018 and 0.0018, are 10-16 times smaller:
    most of each is the twin's Monte Carlo noise, :func:`weave_sim.twin.calibrate._seed_spread`). The albedo alone
    is determined by the calibration's own test; the Jacobian columns of σ_t and the index differ between its two
    seeds by 0.90 and 1.96 of their size (:data:`~weave_sim.twin.calibrate.NOISE_RATIO` 0.5), so they are
    reported poorly determined, and the windows are what this test checks. Power: the start's values (σ_t 6,
    albedo 0.65, index 1.3) are 3.2, 10.7 and 4.9 errors away, an index of 1.6 (or 1.35) 5.6 (3.1), an albedo of
    0.75 or 0.9 5.1 and 3.2; an index of 1.4 would pass (1.4 errors): the sweep fixes it to about ± 0.09."""
    from weave.private_settings import settings

    found = _surface_found(surface_twin, SURFACE_STDERR)
    assert surface_twin.determined("albedo"), (found, surface_twin.identifiability)
    for name, (value, err, truth) in found.items():
        assert err <= SURFACE_STDERR[name], (name, found)
        assert abs(value - truth) <= 3 * err, (name, found)
    assert settings(surface_twin.draft).surface.index == pytest.approx(surface_twin.values["surface_index"], rel=1e-5)


@pytest.mark.validate
@pytest.mark.xfail(strict=True, reason="not determined above the twin's Monte Carlo noise at an affordable budget: "
                   "at 8192 walks the loss is lower at roughness 0.225 than at the truth 0.15 (0.048 against "
                   "0.060), a sharper lobe simulating noisier; the calibration keeps about its start, 0.292 ± 0.037, "
                   "3.9 errors off, its Jacobian columns 1.8 of their size apart between two seeds")
def test06_a_synthetic_twin_with_a_surface_gives_back_its_roughness(surface_twin):
    """:func:`surface_twin`: the roughness within 3 of its reported standard errors of the truth (0.15; found
    0.292 ± 0.037 from the start's 0.3: a known limit, the strict xfail's reason)."""
    value, err, truth = _surface_found(surface_twin, ("surface_roughness",))["surface_roughness"]
    assert abs(value - truth) <= 3 * err, (value, err, truth)

