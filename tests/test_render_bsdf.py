"""The ``weave_bsstdf`` Mitsuba plugin against fit's models, Mitsuba's chi-square test and energy.

Independent references: :mod:`fit.models` (float64 numpy, the fitted formulas) for f; the
plugin's own pdf for its sampler (``mitsuba.chi2``); fit's quadrature of ∫ f |cos ϑ_o| dω_o
(:meth:`fit.models.Model.hemispherical`) for the mean sample weight; the renderer itself
(an orthographic camera and a directional light on a flat swatch) for the frame and units.
"""

from __future__ import annotations

import numpy as np
import pytest

from fit.models import get_model
from render_models import DEGENERATE_PATH, TRANSMISSION, VALUES, write_params
from weave.errors import InputError

RNG_SEED = 7


@pytest.fixture(scope="module")
def plugin(mi, tmp_path_factory):
    """``load(models..., ballistic=...)`` -> a loaded weave_bsstdf BSDF."""
    from weave_sim import render

    render.register()
    folder = tmp_path_factory.mktemp("params")
    paths = {name: write_params(folder, name) for name in VALUES}

    def load(transmission=None, reflection=None, ballistic=None):
        spec = {"type": "weave_bsstdf"}
        if transmission:
            spec["transmission"] = paths[transmission]
        if reflection:
            spec["reflection"] = paths[reflection]
        if ballistic is not None:
            spec["ballistic"] = ballistic
        return mi.load_dict(spec)

    load.paths = paths
    return load


def _directions(rng, n, sign):
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = sign * np.maximum(np.abs(v[:, 2]), 1e-3)
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)


def _eval(mi, bsdf, wi, wo):
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = mi.Vector3f(wi.T)
    value = bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(wo.T))
    return np.array(value).reshape(len(wi), -1)[:, 0].astype(float)


@pytest.mark.parametrize("model", [*TRANSMISSION, "reflect-lobe"])
def test01_f_equals_fits_model_at_random_pairs_from_both_sides(mi, plugin, model):
    """2 × 1000 random pairs: f |cos ϑ_wo| from the plugin against fit's float64 model, 1e-5 relative.
    Transmission: light in front and camera behind, and (reciprocity) light behind, camera in front;
    reflection: the front face and the mirrored back face."""
    rng = np.random.default_rng(RNG_SEED)
    reference = get_model(model)
    params = reference.pack(VALUES[model])
    n = 1000
    bsdf = plugin(reflection=model) if model == "reflect-lobe" else plugin(transmission=model)
    front, other = _directions(rng, n, 1.0), _directions(rng, n, 1.0 if model == "reflect-lobe" else -1.0)
    expected = reference.evaluate(params, front.astype(float), other.astype(float))
    for camera, light in ((other, front), (front, other)):  # si.wi is the camera side in Mitsuba
        got = _eval(mi, bsdf, camera, light)
        np.testing.assert_allclose(got, expected * np.abs(light[:, 2].astype(float)), rtol=1e-5, atol=0)
    if model == "reflect-lobe":  # the back face mirrors the front
        flip = np.array([1.0, 1.0, -1.0], dtype=np.float32)
        got = _eval(mi, bsdf, other * flip, front * flip)
        np.testing.assert_allclose(got, expected * np.abs(front[:, 2].astype(float)), rtol=1e-5, atol=0)


def test02_no_transmission_on_one_side_no_reflection_across(mi, plugin):
    rng = np.random.default_rng(RNG_SEED)
    a, b = _directions(rng, 200, 1.0), _directions(rng, 200, 1.0)
    assert np.all(_eval(mi, plugin(transmission="two-lobe"), a, b) == 0.0)
    assert np.all(_eval(mi, plugin(reflection="reflect-lobe"), a, -b) == 0.0)


#: Polar angles of si.wi, degrees. Not near the normal: the test's (cos ϑ, φ) grid squeezes a lobe
#: about the pole into one row of cells, where its PDF quadrature, not the sampler, fails (a
#: numpy check of the HG sampler at 10° passes: χ² 47 on 39 degrees of freedom).
CHI2_INCIDENCES = (30.0, 55.0, 80.0)


def _chi2_from_both_sides(mi, plugin, model, incidences, sample_count, res, tests):
    """Mitsuba's chi-square test of sample() against pdf() at ``incidences`` from the front and the
    back (significance 1 % over ``tests`` tests)."""
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    spec = {"type": "weave_bsstdf"}
    side = "reflection" if model == "reflect-lobe" else "transmission"
    spec[side] = plugin.paths[model]
    if model == "two-lobe":  # one model with both sides, so the mixture's choice between them is tested too
        spec["reflection"] = plugin.paths["reflect-lobe"]
    for sign in (1.0, -1.0):
        for theta in incidences:
            t = np.radians(theta)
            wi = mi.Vector3f(float(np.sin(t) * 0.6), float(np.sin(t) * 0.8), float(sign * np.cos(t)))
            sample, pdf = BSDFAdapter("weave_bsstdf", spec, wi=wi)
            chi2 = ChiSquareTest(domain=SphericalDomain(), sample_func=sample, pdf_func=pdf, sample_dim=3,
                                 sample_count=sample_count, res=res, seed=int(theta))
            assert chi2.run(significance_level=0.01, test_count=tests, quiet=True), \
                f"{model}, wi polar {theta} deg, side {sign:+.0f}: {chi2.messages[-600:]}"


@pytest.mark.validate
@pytest.mark.parametrize("model", [*TRANSMISSION, "reflect-lobe"])
def test03_sampling_passes_mitsubas_chi2_test_from_both_sides(mi, plugin, model):
    """Mitsuba's chi-square test of sample() against pdf(), at 3 incidences from the front and 3 from
    the back (6 tests per model; significance 1 % over all of them)."""
    _chi2_from_both_sides(mi, plugin, model, CHI2_INCIDENCES, 400_000, 101, 2 * len(CHI2_INCIDENCES) * 6)


def test03b_sampling_passes_the_chi2_test_at_one_incidence_per_side(mi, plugin):
    """The fast tier's chi-square test: the two-lobe transmission with the reflect-lobe (the
    mixture's choice of side too) at 55° from the front and from the back, 100 000 samples on a
    coarser 102 × 51 (φ, cos ϑ) grid (significance 1 % over the 2 tests)."""
    _chi2_from_both_sides(mi, plugin, "two-lobe", (55.0,), 100_000, 51, 2)


@pytest.mark.parametrize("model", ["two-lobe-path", "two-lobe-streak"])
def test04_mean_sample_weight_is_the_directional_albedo(mi, plugin, model):
    """Front incidences: the mean of sample()'s weights is T + R + T_b, with T from fit's quadrature
    (R: reflect-lobe's, T_b: the ballistic table), within 4 standard errors; and ≤ 1."""
    import drjit as dr

    reference = get_model(model)
    r_model = get_model("reflect-lobe")
    bsdf = plugin(transmission=model, reflection="reflect-lobe", ballistic="0:0.2, 60:0.05, 90:0")
    n = 400_000
    for theta in (0.0, 35.0, 70.0, 85.0):
        t = np.radians(theta)
        wi = np.array([np.sin(t), 0.0, np.cos(t)])
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = mi.Vector3f(*[float(c) for c in wi])
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(int(theta), n)
        _, weight = bsdf.sample(mi.BSDFContext(), si, sampler.next_1d(), sampler.next_2d())
        w = np.array(weight).reshape(n, -1)[:, 0].astype(float)
        t_b = np.interp(theta, [0, 60, 90], [0.2, 0.05, 0.0])
        expected = (reference.hemispherical(reference.pack(VALUES[model]), wi[None, :])[0]
                    + r_model.hemispherical(r_model.pack(VALUES["reflect-lobe"]), wi[None, :])[0] + t_b)
        error = w.std() / np.sqrt(n)
        assert abs(w.mean() - expected) < 4 * error + 1e-4, (theta, w.mean(), expected, error)
        assert w.mean() <= 1.0


def test04b_a_fit_extrapolated_past_its_data_creates_no_energy(mi, plugin, tmp_path):
    """The degenerate two-lobe-path fit (weights up to 4472 at grazing incidence) with a ballistic
    part: the mean sample weight (the directional albedo) stays ≤ 1 at every incidence, up to 89.9°,
    and the energy cap leaves a physical model alone (test01 compares it unchanged)."""
    import drjit as dr

    path = write_params(tmp_path, "two-lobe-path", DEGENERATE_PATH, name="degenerate")
    bsdf = mi.load_dict({"type": "weave_bsstdf", "transmission": path, "reflection": plugin.paths["reflect-lobe"],
                         "ballistic": "0:0.33, 60:0.07, 90:0"})
    n = 200_000
    for theta in (0.0, 45.0, 80.0, 89.0, 89.9):
        t = np.radians(theta)
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = mi.Vector3f(float(np.sin(t)), 0.0, float(np.cos(t)))
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(1, n)
        _, weight = bsdf.sample(mi.BSDFContext(), si, sampler.next_1d(), sampler.next_2d())
        w = np.array(weight).reshape(n, -1)[:, 0].astype(float)
        assert np.isfinite(w).all() and w.mean() <= 1.0 + 3 * w.std() / np.sqrt(n), (theta, w.mean())


def test05_ballistic_is_a_null_component(mi, plugin):
    import drjit as dr

    bsdf = plugin(transmission="two-lobe", ballistic="0:0.3, 90:0")
    si = dr.zeros(mi.SurfaceInteraction3f, 1)
    si.wi = mi.Vector3f(0.0, 0.0, 1.0)
    assert np.array(bsdf.eval_null_transmission(si)).ravel()[0] == pytest.approx(0.3, rel=1e-6)
    t = np.radians(45.0)
    si.wi = mi.Vector3f(float(np.sin(t)), 0.0, float(-np.cos(t)))
    assert np.array(bsdf.eval_null_transmission(si)).ravel()[0] == pytest.approx(0.15, rel=1e-5)
    assert bsdf.flags() & int(mi.BSDFFlags.Null)


@pytest.mark.parametrize("text", ["0:0.3, 0:0.2", "0:1.5", "a:b", "100:0.1", "50:0.1, 10:0.2"])
def test06_bad_ballistic_table_is_one_clear_error(text):
    from weave_sim.render.bsdf import parse_ballistic

    with pytest.raises(InputError, match="ballistic"):
        parse_ballistic(text)


def test07_wrong_side_or_unknown_model_is_refused(mi, plugin, tmp_path):
    from weave_sim.render.model_terms import load_side_model

    with pytest.raises(InputError, match="given as the reflection"):
        load_side_model(plugin.paths["two-lobe"], "R")
    with pytest.raises(InputError, match="no such PARAMS.json"):
        load_side_model(tmp_path / "missing.json", "T")
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(InputError, match="not a PARAMS.json"):
        load_side_model(bad, "T")


@pytest.mark.parametrize("model", [pytest.param("two-lobe-path", marks=pytest.mark.validate),
                                   pytest.param("two-lobe-streak", marks=pytest.mark.validate), "reflect-lobe"])
def test08_flat_swatch_rendered_reproduces_the_model_at_ogm3_configurations(mi, plugin, model):
    """Mitsuba's path integrator on a flat swatch (orthographic camera, directional light, direct
    light only): every pixel is f(ω_i, ω_o) E |cos ϑ_i| within 1 % at 8 OGM-3 configurations,
    front-lit and (transmission) back-lit. The swatch's u (weft) runs along x, so the anisotropic
    streak model also checks the plugin's frame."""
    from weave_sim.render.scenes import swatch_scene
    from sim.presets import load_preset

    preset = load_preset("ogm3")
    side = "R" if model == "reflect-lobe" else "T"
    pairs = preset.rows(side)
    rng = np.random.default_rng(RNG_SEED)
    reference = get_model(model)
    params = reference.pack(VALUES[model])
    spec = {"type": "weave_bsstdf", ("reflection" if side == "R" else "transmission"): plugin.paths[model]}
    for k in rng.choice(len(pairs["incident"]), 8, replace=False):
        light, camera = pairs["incident"][k], pairs["outgoing"][k]
        f = reference.evaluate(params, light[None], camera[None])[0]
        configurations = [(light, camera)] + ([(camera, light)] if side == "T" else [])  # back-lit: reciprocity
        for lit_from, seen_from in configurations:
            expected = f * abs(lit_from[2])
            image = np.array(mi.render(mi.load_dict(swatch_scene(mi, spec, lit_from, seen_from))))
            assert image.mean() == pytest.approx(expected, rel=0.01), (k, lit_from, seen_from)
            assert image.std() <= 0.01 * expected


def test09_traverse_exposes_the_sides_scales_and_update_takes_effect(mi, plugin):
    """``mi.traverse`` lists the plugin's two scale factors; changing one scales f at once (no reload)."""
    import drjit as dr

    bsdf = plugin(transmission="two-lobe", reflection="reflect-lobe")
    params = mi.traverse(bsdf)
    assert {"transmission_scale", "reflection_scale"} <= set(params.keys())
    si = dr.zeros(mi.SurfaceInteraction3f, 1)
    si.wi = mi.Vector3f(0.0, 0.1, -0.99498744)
    light = mi.Vector3f(0.0, 0.0, 1.0)
    before = np.array(bsdf.eval(mi.BSDFContext(), si, light)).ravel()[0]
    params["transmission_scale"] = 0.5
    params.update()
    after = np.array(bsdf.eval(mi.BSDFContext(), si, light)).ravel()[0]
    assert after == pytest.approx(0.5 * before, rel=1e-6)


def test10_a_paper_fit_as_fit_writes_it_renders_through_its_evaluation_model(mi, plugin, tmp_path):
    """One sweep leaves the paper model's ρ, k_d, k_s, τ undetermined: fit writes them as null and
    evaluates through two-lobe (``evaluation_model``). The plugin reads the file as fit reads it back
    and gives the two-lobe model's f."""
    from fit.result import FitResult

    theta = [VALUES["two-lobe"][n] for n in ("A_d", "g_d", "A_s", "g_s")]
    path = tmp_path / "paper.T.json"
    FitResult(name="paper", model=get_model("two-lobe"), params=np.array(theta), stderr=np.full(4, 0.01),
              metrics={"log10_rms": 0.01, "points": 1920}, side="T", source="sweep.csv",
              undetermined=("rho", "k_d", "k_s", "tau")).write(path)
    bsdf = mi.load_dict({"type": "weave_bsstdf", "transmission": str(path)})
    rng = np.random.default_rng(RNG_SEED)
    front, back = _directions(rng, 200, 1.0), _directions(rng, 200, -1.0)
    expected = get_model("two-lobe").evaluate(np.array(theta), front.astype(float), back.astype(float))
    np.testing.assert_allclose(_eval(mi, bsdf, back, front), expected * front[:, 2].astype(float), rtol=1e-5)
