"""The baselines a twin is scored beside (:mod:`weave_sim.twin.baselines`), each against an independent reference:
pywincalc's own figures for the woven-shade model, exact recovery of a file written from known constants for the
Lambertian null, and a file written from the paper's model for the two-lobe baseline."""

from __future__ import annotations

import numpy as np
import pytest

from fit.klems import klems_xml, model_matrix
from fit.klems_basis import FULL
from fit.models import get_model
from helpers import MECHO
from weave.atomic import write_text
from weave_sim.twin import baselines
from weave_sim.twin.measurement import load_measurement

LAM = FULL.projected_solid_angle


def _file(path, t, r, r_back=None):
    r_back = r if r_back is None else r_back
    write_text(path, klems_xml({("T", "front"): t, ("T", "back"): t, ("R", "front"): r, ("R", "back"): r_back}))
    return load_measurement(path, incidence_max_deg=50.0)


def _split(measurement, train_max=30.0):
    return (np.flatnonzero(measurement.incidence_deg <= train_max + 1e-9),
            np.flatnonzero(measurement.incidence_deg > train_max + 1e-9))


@pytest.mark.validate
def test01_woven_shade_matrices_reproduce_pywincalcs_figures():
    """Our matrices' normal-incidence column gives pywincalc's own direct-direct (diagonal × Λ) and
    direct-hemispherical (Λ · column) T and R for the same inputs. Fails for a transposed matrix (rows = incident:
    the direct-hemispherical sum then runs over incidences) or a column other than normal incidence."""
    pytest.importorskip("pywincalc")
    front = baselines.woven_shade_front(0.8, 0.2, 0.5)
    t, r = np.array(front.transmittance.matrix), np.array(front.reflectance.matrix)
    assert front.transmittance.direct_direct > 0.01 and front.reflectance.direct_hemispherical > 0.1
    assert t[0, 0] * LAM[0] == pytest.approx(front.transmittance.direct_direct, rel=1e-6)
    assert LAM @ t[:, 0] == pytest.approx(front.transmittance.direct_hemispherical, rel=1e-6)
    assert LAM @ r[:, 0] == pytest.approx(front.reflectance.direct_hemispherical, rel=1e-6)
    assert not np.allclose(LAM @ t[:, 0], t[0] @ LAM, rtol=1e-3)  # the transposed sum differs: the check can fail
    # the back, its material's reflectance its own (0.3): our back matrices give pywincalc's back figures
    results = baselines.woven_shade_results(0.8, 0.2, 0.5, 0.3)
    m = baselines.woven_shade_matrices(0.8, 0.2, 0.5, 0.3)
    for key, face in (("T", results.front), ("back T", results.back)):
        assert m[key][0, 0] * LAM[0] == pytest.approx(face.transmittance.direct_direct, rel=1e-6)
        assert LAM @ m[key][:, 0] == pytest.approx(face.transmittance.direct_hemispherical, rel=1e-6)
    for key, face in (("R", results.front), ("back R", results.back)):
        assert LAM @ m[key][:, 0] == pytest.approx(face.reflectance.direct_hemispherical, rel=1e-6)
    assert LAM @ m["back R"][:, 0] < 0.8 * (LAM @ m["R"][:, 0])  # the back's own, lower reflectance


@pytest.mark.validate
def test01b_woven_shade_matrices_are_linear_in_the_material():
    """For a fixed geometry the matrices, front and back, are linear in the material's (T, R) to 1e-5, and in (T,
    front R, back R) to 1e-4: the shortcut the woven-shade fit takes (three pywincalc runs per geometry, four with
    the back's R)."""
    pytest.importorskip("pywincalc")
    ratio, t_m, r_m, r_b = 0.8, 0.2, 0.5, 0.3
    black = baselines.woven_shade_matrices(ratio, 0.0, 0.0)
    half_t = baselines.woven_shade_matrices(ratio, 0.5, 0.0)
    m = baselines.woven_shade_matrices(ratio, t_m, r_m)
    half_r = baselines.woven_shade_matrices(ratio, 0.0, 0.5)
    for side in ("T", "R", "back T", "back R"):
        combined = black[side] + 2 * t_m * (half_t[side] - black[side]) + 2 * r_m * (half_r[side] - black[side])
        np.testing.assert_allclose(combined, m[side], rtol=1e-5, atol=1e-7 * m[side].max())
    # the faces' reflectances apart: linear to 1e-4 (2.7e-5 found; the faces' light couples a little)
    m = baselines.woven_shade_matrices(ratio, t_m, r_m, r_b)
    half_r = baselines.woven_shade_matrices(ratio, 0.0, 0.5, 0.0)
    half_rb = baselines.woven_shade_matrices(ratio, 0.0, 0.0, 0.5)
    for side in ("T", "R", "back T", "back R"):
        combined = black[side] + 2 * t_m * (half_t[side] - black[side]) + 2 * r_m * (half_r[side] - black[side]) \
            + 2 * r_b * (half_rb[side] - black[side])
        np.testing.assert_allclose(combined, m[side], rtol=1e-4, atol=1e-6 * m[side].max())


def test02_lambertian_recovers_the_constants_of_its_own_kind_of_file(tmp_path):
    """A file that is exactly the null model (one T_b on the diagonal, uniform T and R) is recovered to 1e-4 and
    predicted exactly at the held-out incidences; a 1 % error in any constant would fail."""
    t_b, f_t, f_r = 0.05, 0.02, 0.12
    t = np.full((FULL.size, FULL.size), f_t) + np.diag(t_b / LAM)
    measurement = _file(tmp_path / "null.xml", t, np.full_like(t, f_r))
    train, held = _split(measurement)
    fitted = baselines.lambertian(measurement, train)
    assert fitted.parameters["T_b"] == pytest.approx(t_b, rel=1e-4)
    assert fitted.parameters["f_T"] == pytest.approx(f_t, rel=1e-4)
    assert fitted.parameters["f_R"] == pytest.approx(f_r, rel=1e-4)
    assert max(baselines.score(fitted.values, measurement, held).values()) < 1e-4


def test03_two_lobe_predicts_a_file_written_from_the_paper_model(tmp_path):
    """A file written from known two-lobe and reflect-lobe parameters is predicted at its held-out incidences to a
    log₁₀ RMS under 0.01 (the patch-averaging of the writer and the reader agree; a 2 % bias gives 0.0086 alone,
    so the bound catches larger ones). Its back blocks, the same matrices, are predicted from the front's fits
    (trained on the front alone) as well: the back's turned-over directions are read consistently."""
    t = model_matrix(get_model("two-lobe"), np.array([0.3, 0.2, 0.1, 0.8]), "T", quadrature=(3, 3),
                     incident_quadrature=(2, 2))
    r = model_matrix(get_model("reflect-lobe"), np.array([0.1, 0.05, 0.3]), "R", quadrature=(3, 3),
                     incident_quadrature=(2, 2))
    measurement = _file(tmp_path / "two_lobe.xml", t, r)
    train, held = _split(measurement)
    fitted = baselines.two_lobe(measurement, train)
    scores = baselines.score(fitted.values, measurement, held)
    assert set(scores) == {"T", "R", "back T", "back R"} and max(scores.values()) < 0.01


def test04_sweep_measurements_are_refused_in_one_line(tmp_path):
    """Baselines need a Klems basis."""
    from weave.errors import InputError

    class Sweep:
        kind, source = "sweep", "m.csv"

    with pytest.raises(InputError, match="need a Klems measurement"):
        baselines.fit_baselines(Sweep(), [0])


@pytest.mark.validate
def test05_mecho_baselines_on_the_calibrations_points(shared_data):
    """The three baselines on Mecho 6216 (train 0-30°, held out 40-50°, front T and R): deterministic figures,
    pinned to 1e-3 (nlopt's Sbplx from fixed starts; pywincalc deterministic)."""
    measurement = load_measurement(shared_data / MECHO, incidence_max_deg=50.0)
    train, held = _split(measurement)
    found = {b.name: baselines.score(b.values, measurement, held) for b in baselines.fit_baselines(measurement, train)}
    assert found["lambertian"]["T"] == pytest.approx(0.3033, abs=1e-3)
    assert found["two-lobe"]["T"] == pytest.approx(0.2399, abs=1e-3)
    assert found["woven-shade"]["T"] == pytest.approx(0.3552, abs=1e-3)
    assert all(s["R"] < 0.09 for s in found.values())


def test06_the_lambertian_back_reflection_is_its_own_where_trained_on(tmp_path):
    """A null file whose back reflection differs (0.05 against the front's 0.12): trained on every block the
    lambertian baseline recovers both reflections to 1e-4 and predicts the back exactly; trained on the front alone
    it predicts the back reflection with the front's constant (log10 RMS log10(0.12 / 0.05) = 0.380, the
    face-to-face miss a single-face model makes) and the back transmission exactly."""
    t_b, f_t, f_r, f_rb = 0.05, 0.02, 0.12, 0.05
    t = np.full((FULL.size, FULL.size), f_t) + np.diag(t_b / LAM)
    measurement = _file(tmp_path / "faces.xml", t, np.full_like(t, f_r), np.full_like(t, f_rb))
    train, held = _split(measurement)
    both = baselines.lambertian(measurement, train, blocks=("front T", "front R", "back T", "back R"))
    assert both.parameters["f_R"] == pytest.approx(f_r, rel=1e-4)
    assert both.parameters["f_R_back"] == pytest.approx(f_rb, rel=1e-4)
    assert max(baselines.score(both.values, measurement, held).values()) < 1e-4
    front = baselines.lambertian(measurement, train)
    assert "f_R_back" not in front.parameters
    scores = baselines.score(front.values, measurement, held)
    assert scores["back R"] == pytest.approx(np.log10(f_r / f_rb), abs=1e-3)
    assert scores["back T"] < 1e-4 and scores["T"] < 1e-4
