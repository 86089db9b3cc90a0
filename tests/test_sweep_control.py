"""The sweep layer with a stand-in tracer of known truth and noise: rows, peak, error control, honesty."""

from __future__ import annotations

import numpy as np
import pytest
from sweep_standin import FakeClock, StandInTracer, lobe, nothing, stand_in_sweep

import sim.sweepfile as sweepfile
from sim.instrument import Exposure, Instrument
from sim.presets import load_preset
from sim.sweep import MIN_BATCHES, SPLIT_BATCHES, BudgetExceeded, SweepInterrupted, batch_seed, median_relative_error
from weave.errors import InputError
from weave.frame import direction, straight_through


@pytest.fixture(scope="module")
def ogm3():
    return load_preset("ogm3")


def sweep(preset, tracer=None, **kwargs):
    return stand_in_sweep(None, preset, trace=tracer, **kwargs)


def assert_is_the_truth(values, truth, photons):
    """A sweep's values are the stand-in's truth with its known noise (a relative standard error of
    1/√photons per point, exact): each point within 5.0 of them (Šidák: 1920 points, 1e-3 overall),
    and their mean within 4 standard errors of the mean (at 400 photons: fails for a 0.7 % bias)."""
    rel = np.ravel(values) / np.ravel(truth) - 1
    se = 1 / np.sqrt(photons)
    assert np.max(np.abs(rel)) < 5.0 * se, np.max(np.abs(rel)) / se
    assert abs(np.mean(rel)) < 4 * se / np.sqrt(rel.size), np.mean(rel) / se * np.sqrt(rel.size)


def test_rows_in_spec_order(ogm3):
    res = sweep(ogm3, photons=400, batch_photons=100)
    c = res.columns
    assert len(res) == 1920 and list(c)[:8] == ["light_elevation_deg", "light_azimuth_deg",
                                                 "camera_elevation_deg", "camera_azimuth_deg", "side",
                                                 "bsstdf", "bsstdf_scattered", "stderr"]
    keys = np.stack([c["light_elevation_deg"], c["light_azimuth_deg"], c["camera_elevation_deg"],
                     c["camera_azimuth_deg"]], axis=1)
    order = np.lexsort(keys.T[::-1])  # sorted by elevation, azimuth, camera elevation, camera azimuth
    np.testing.assert_array_equal(order, np.arange(1920))
    assert np.all(c["side"] == "T")
    # row k is light k // 40, camera k % 40: the value is the tracer's f for that pair
    assert_is_the_truth(c["bsstdf_scattered"], lobe(ogm3.light_dirs, ogm3.camera_dirs("T")), 400)


def test_straight_through_peak_lands_where_spec_puts_it(ogm3):
    res = sweep(ogm3, StandInTracer(truth=nothing), photons=400, batch_photons=100)
    c = res.columns
    peak_rows = np.flatnonzero(c["bsstdf"] > 0)
    # θ_L = 180° puts s = (φ_L, 0°) on the back side: on the camera arc at φ_C = φ_L (2° grid: exactly)
    assert set(c["light_azimuth_deg"][peak_rows]) == {180.0}
    hit = c["camera_elevation_deg"][peak_rows] == c["light_elevation_deg"][peak_rows]
    strongest = [peak_rows[hit & (c["light_elevation_deg"][peak_rows] == el)] for el in (40, 50, 60, 70)]
    for el, rows in zip((40, 50, 60, 70), strongest):
        (row,) = rows
        cam = direction(c["camera_elevation_deg"][row], c["camera_azimuth_deg"][row], back=True)
        np.testing.assert_allclose(cam, straight_through(el, 180.0), atol=1e-12)
        expected = 0.3 * np.sin(np.radians(el)) * Instrument().kernel(0.0) / np.sin(np.radians(el))
        assert c["bsstdf"][row] == pytest.approx(expected)
        # the neighbours 2° away touch α + β = 2° (rounding aside): the peak is one point wide
        assert max(c["bsstdf"][row - 1], c["bsstdf"][row + 1]) < 1e-6 * c["bsstdf"][row]
    np.testing.assert_allclose(res.t_ballistic, 0.3 * ogm3.light_dirs[:, 2])
    np.testing.assert_allclose(res.R + res.T + res.A, 1.0)  # T is the total, ballistic included
    np.testing.assert_allclose(res.T - res.T_scattered, res.t_ballistic)


def test_error_control_stops_exactly_when_the_criterion_holds(ogm3):
    target, batch = 0.02, 100
    res = sweep(ogm3, StandInTracer(noise=1.0, faint_noise=30.0), rel_error=target, batch_photons=batch)
    assert res.converged and res.median_rel_error <= target
    assert res.median_rel_error == pytest.approx(
        median_relative_error(res.columns["bsstdf_scattered"], res.columns["stderr"]))
    # one batch fewer (same seeds) misses the target: the loop did not run on needlessly
    fewer = sweep(ogm3, StandInTracer(noise=1.0, faint_noise=30.0), photons=(res.batches - 1) * batch,
                  batch_photons=batch)
    assert fewer.batches == res.batches - 1 and fewer.median_rel_error > target
    # known noise: rel. error of the mean = 1 / sqrt(photons) -> (1 / 0.02)² = 2500 photons = 25 batches.
    # The faint points (30x noisier) would need 900x more if they steered the criterion. The median of
    # the 1920 points' noisy errors moves it by one (seeds 0-5: 25 or 26); fails for a criterion 5 % off.
    assert 25 <= res.batches <= 27
    assert res.photons == res.batches * batch


def test_at_least_min_batches(ogm3):
    res = sweep(ogm3, StandInTracer(noise=1e-3), rel_error=0.5, batch_photons=10)
    assert res.batches == MIN_BATCHES and res.converged and res.stopped == "target"


def test_stderr_pools_the_per_photon_errors(ogm3):
    """For B equal batches the mean's variance is Σ_b f_stderr_b² / B² (R, T, A alike); the means
    are the batch means' running (Welford) mean, as before the per-photon errors."""
    tracer = StandInTracer()
    res = sweep(ogm3, tracer, photons=600, batch_photons=100)
    f = np.array([t.f_scattered for t in tracer.tallies])
    e = np.array([t.f_stderr for t in tracer.tallies])
    np.testing.assert_allclose(res.side_block("stderr", "T"), np.sqrt(np.sum(e**2, 0)) / 6, rtol=1e-12)
    np.testing.assert_allclose(res.side_block("bsstdf_scattered", "T"), f.mean(0), rtol=1e-12)
    mean = f[0].copy()
    for k in range(1, 6):  # the running mean, operation for operation: the numbers of earlier versions
        mean += (f[k] - mean) / (k + 1)
    np.testing.assert_array_equal(res.side_block("bsstdf_scattered", "T"), mean)
    r_err = np.array([t.R_stderr for t in tracer.tallies])
    np.testing.assert_allclose(res.R_stderr, np.sqrt(np.sum(r_err**2, 0)) / 6, rtol=1e-12)
    # the batch means' own spread agrees: √(a mean of 1920 variance ratios of 5 degrees of freedom: mean
    # 1, variance 2/5) within 4 of its standard errors (½ √(0.4 / 1920)); fails for per-photon errors 5 % off
    ratio = res.meta["stderr"]["batch_spread_ratio"]
    assert ratio == pytest.approx(1.0, abs=4 * 0.5 * np.sqrt(2 / 5 / 1920))


# ---- time limit: refused when the estimate is over it, incomplete when it is reached while converging

def test_hopeless_target_is_refused_after_two_batches(ogm3):
    clock = FakeClock()
    tracer = StandInTracer(clock=clock, seconds_per_batch=1.0, first_extra=5.0)  # batch 1 compiles: 6 s
    with pytest.raises(BudgetExceeded) as err:
        sweep(ogm3, tracer, rel_error=1e-5, batch_photons=100, max_seconds=600, clock=clock)
    assert len(tracer.seeds) == 2  # refused at the first estimate (batch 2: a batch time without compilation)
    message = str(err.value)
    assert len(message.splitlines()) == 1 and "[--max-seconds]" in message
    assert "raise --max-seconds or loosen --rel-error" in message and "over --max-seconds 600" in message
    # rel. error after 2 batches of 100: 1/√200; (√(1/200) / 1e-5)² x 2 = 1e8 batches of 1 s
    assert 0.5e8 < err.value.estimated_seconds < 2e8 and err.value.max_seconds == 600
    assert "years" in message


def test_photon_budget_over_the_limit_is_refused(ogm3):
    clock = FakeClock()
    with pytest.raises(BudgetExceeded, match=r"--photons 1000000 needs 9998 more batches.*lower --photons"):
        sweep(ogm3, StandInTracer(clock=clock, seconds_per_batch=0.5), photons=10**6, batch_photons=100,
              max_seconds=600, clock=clock)


def test_a_target_within_the_limit_runs_as_without_one(ogm3):
    clock = FakeClock()
    kw = dict(rel_error=0.02, batch_photons=100)
    limited = sweep(ogm3, StandInTracer(clock=clock, first_extra=5.0), max_seconds=600, clock=clock, **kw)
    free = sweep(ogm3, StandInTracer(), max_seconds=None, **kw)
    assert limited.converged and limited.batches == free.batches and clock() < 600
    for name, column in free.columns.items():
        np.testing.assert_array_equal(limited.columns[name], column)


def slow_later(k):
    """1 s a batch for the first 3, then 10 s: the estimate made after batch 2 is optimistic."""
    return 1.0 if k < 3 else 10.0


def test_limit_reached_while_converging_gives_an_incomplete_sweep_that_resumes(ogm3, tmp_path):
    kw = dict(rel_error=0.02, batch_photons=100)
    clock = FakeClock()
    cut = sweep(ogm3, StandInTracer(clock=clock, seconds_per_batch=slow_later), max_seconds=60, clock=clock, **kw)
    assert cut.stopped == "time limit" and not cut.converged and not cut.complete
    assert clock() <= 60 and 3 < cut.batches < 10 and cut.median_rel_error > 0.02
    paths = cut.write(tmp_path / "cut.csv")
    assert set(paths) == {"csv", "json", "exr", "state"} and paths["state"].name == "cut.resume.npz"
    meta = sweepfile.read_sidecar(paths["csv"])
    assert meta["complete"] is False and meta["stopped"] == "time limit" and meta["converged"] is False
    assert meta["median_rel_error"] == cut.median_rel_error and meta["files"]["state"] == "cut.resume.npz"
    resumed = sweep(ogm3, StandInTracer(), max_seconds=None, resume_from=paths["csv"], **kw)
    whole = sweep(ogm3, StandInTracer(), max_seconds=None, **kw)
    assert resumed.converged and resumed.batches == whole.batches
    assert resumed.meta["resumed"]["from_batches"] == cut.batches
    assert_same_sweep(resumed, whole)
    resumed.write(paths["csv"])  # complete now: the stale state goes
    assert not paths["state"].exists() and sweepfile.read_sidecar(paths["csv"])["complete"] is True
    with pytest.raises(InputError, match="complete .* nothing to resume"):
        sweep(ogm3, StandInTracer(), resume_from=paths["csv"], **kw)


def assert_same_sweep(a, b):
    """Every column and every hemispherical figure, bit for bit."""
    assert list(a.columns) == list(b.columns)
    for name, column in b.columns.items():
        np.testing.assert_array_equal(a.columns[name], column, err_msg=name)
    for name in ("R", "T", "A", "R_stderr", "T_stderr", "A_stderr", "t_ballistic", "t_ballistic_sampled"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.batches, a.photons, a.median_rel_error) == (b.batches, b.photons, b.median_rel_error)


# ---- Ctrl-C and resume

def test_ctrl_c_writes_a_valid_incomplete_sweep_and_resume_gives_the_uninterrupted_numbers(ogm3, tmp_path):
    kw = dict(photons=800, batch_photons=100, side="both", seed=7)
    with pytest.raises(SweepInterrupted) as err:
        sweep(ogm3, StandInTracer(interrupt_at=3), **kw)
    part = err.value.result
    assert isinstance(err.value, KeyboardInterrupt)
    assert part.batches == 3 and part.photons == 300 and part.stopped == "interrupted" and not part.converged
    assert np.isfinite(part.median_rel_error) and np.all(part.columns["stderr"] >= 0)
    paths = part.write(tmp_path / "part.csv")
    back = sweepfile.read_sweep(paths["csv"])  # a valid sweep file
    assert len(back) == 3840 and back.sidecar["complete"] is False and back.sidecar["stopped"] == "interrupted"
    assert back.sidecar["batches"] == 3 and back.sidecar["median_rel_error"] == part.median_rel_error
    whole = sweep(ogm3, **kw)
    tracer = StandInTracer()
    resumed = sweep(ogm3, tracer, resume_from=paths["csv"], **kw)
    assert tracer.seeds == [batch_seed(7, i) for i in range(3, 8)]  # only the batches still missing
    assert_same_sweep(resumed, whole)
    # in memory too, and through an interruption of the resumed run itself
    with pytest.raises(SweepInterrupted) as again:
        sweep(ogm3, StandInTracer(interrupt_at=2), resume_from=part, **kw)
    assert again.value.result.batches == 5
    assert_same_sweep(sweep(ogm3, resume_from=again.value.result.state, **kw), whole)


def test_ctrl_c_before_the_first_batch_is_a_plain_interrupt(ogm3):
    with pytest.raises(KeyboardInterrupt) as err:
        sweep(ogm3, StandInTracer(interrupt_at=0), photons=400, batch_photons=100)
    assert not isinstance(err.value, SweepInterrupted)


def test_resume_with_other_settings_or_fabric_is_refused(ogm3, tmp_path):
    kw = dict(photons=800, batch_photons=100, seed=7)
    with pytest.raises(SweepInterrupted) as err:
        sweep(ogm3, StandInTracer(interrupt_at=2), fabric_id="fabric-a", **kw)
    path = err.value.result.write(tmp_path / "part.csv")["csv"]
    for change, message in [(dict(seed=8), "--seed 7 there, 8 now"),
                            (dict(batch_photons=200), "photons per batch 100 there, 200 now"),
                            (dict(side="both"), '--side "T" there, "both" now'),
                            (dict(instrument=Instrument(aperture_deg=2.0)), "instrument"),
                            (dict(fabric_id="fabric-b"), "another fabric")]:
        with pytest.raises(InputError, match=message) as refused:
            sweep(ogm3, StandInTracer(), resume_from=path, **{**kw, "fabric_id": "fabric-a", **change})
        assert len(str(refused.value).splitlines()) == 1 and str(path) in str(refused.value)
    with pytest.raises(SweepInterrupted) as six:
        sweep(ogm3, StandInTracer(interrupt_at=6), **kw)
    with pytest.raises(InputError, match="has 6 batches already, more than the 4 that --photons 400 plans"):
        sweep(ogm3, StandInTracer(), resume_from=six.value.result, **{**kw, "photons": 400})
    with pytest.raises(InputError, match="no such sweep"):
        sweep(ogm3, StandInTracer(), resume_from=tmp_path / "absent.csv", **kw)
    # a larger photon budget with the same batch size continues: the budget may change
    more = sweep(ogm3, StandInTracer(), resume_from=path, fabric_id="fabric-a", **{**kw, "photons": 1200})
    assert more.batches == 12


def test_photon_budget_is_split_into_batches(ogm3):
    tracer = StandInTracer()
    res = sweep(ogm3, tracer, photons=1000, batch_photons=300)
    assert res.batches == 4 and res.photons == 1000 and len(tracer.seeds) == 4
    assert tracer.seeds == [batch_seed(0, i) for i in range(4)] and len(set(tracer.seeds)) == 4
    res = sweep(ogm3, photons=100, batch_photons=1000)  # never fewer than SPLIT_BATCHES
    assert res.batches == SPLIT_BATCHES


def test_same_seed_same_numbers_other_seed_other_numbers(ogm3):
    a = sweep(ogm3, photons=800, batch_photons=200, seed=5)
    b = sweep(ogm3, photons=800, batch_photons=200, seed=5)
    c = sweep(ogm3, photons=800, batch_photons=200, seed=6)
    np.testing.assert_array_equal(a.columns["bsstdf"], b.columns["bsstdf"])
    np.testing.assert_array_equal(a.columns["stderr"], b.columns["stderr"])
    assert not np.array_equal(a.columns["bsstdf"], c.columns["bsstdf"])


def test_standard_errors_are_honest(ogm3):
    """Two seeds differ as their error bars say, and each misses the truth as its error bar says."""
    kw = dict(photons=1600, batch_photons=100)  # 16 batches
    a, b = sweep(ogm3, seed=1, **kw), sweep(ogm3, seed=2, **kw)
    fa, fb = a.columns["bsstdf_scattered"], b.columns["bsstdf_scattered"]
    z = (fa - fb) / np.hypot(a.columns["stderr"], b.columns["stderr"])
    # 1920 points (the error bars from 1600 photons each: 1.8 % noise on them): the spread of z within 4
    # of its standard errors (1/√(2·1920)), the share within 2σ (0.9545) within 4 binomial ones, the mean
    # within 4 (1/√1920); fails for error bars 7 % off (checked for seeds 1-10: spread 0.97-1.02)
    spread = 4 / np.sqrt(2 * z.size)
    assert abs(np.std(z) - 1) < spread
    assert abs(np.mean(np.abs(z) < 2) - 0.9545) < 4 * np.sqrt(0.9545 * 0.0455 / z.size)
    truth = lobe(ogm3.light_dirs, ogm3.camera_dirs("T")).ravel()
    za = (fa - truth) / a.columns["stderr"]
    assert abs(np.std(za) - 1) < spread and abs(np.mean(za)) < 4 / np.sqrt(za.size)  # unbiased


def test_both_sides(ogm3):
    res = sweep(ogm3, photons=400, batch_photons=100, side="both")
    c = res.columns
    assert len(res) == 3840
    assert np.all(c["side"][:1920] == "T") and np.all(c["side"][1920:] == "R")
    np.testing.assert_array_equal(c["camera_elevation_deg"][:1920], c["camera_elevation_deg"][1920:])
    # reflection sees no ballistic peak: total equals scattered there
    np.testing.assert_array_equal(c["bsstdf"][1920:], c["bsstdf_scattered"][1920:])
    assert np.any(c["bsstdf"][:1920] > c["bsstdf_scattered"][:1920])
    assert_is_the_truth(res.side_block("bsstdf_scattered", "R"), lobe(ogm3.light_dirs, ogm3.camera_dirs("R")), 400)


def test_exposure_flags_the_saturated_peak(ogm3):
    inst = Instrument(exposure=Exposure(40.0))
    res = sweep(ogm3, photons=400, batch_photons=100, instrument=inst)
    c = res.columns
    saturation = res.meta["exposure_saturation"]
    assert saturation == pytest.approx(np.max(c["bsstdf_scattered"]))
    clipped = c["clipped"]
    assert clipped.sum() == 4  # the four straight-through points of θ_L = 180°
    assert np.all(c["light_azimuth_deg"][clipped] == 180)
    assert np.all(c["bsstdf"][clipped] == saturation) and np.all(c["bsstdf"] <= saturation)
    floor = saturation * 10 ** (-40 / 20)
    np.testing.assert_array_equal(c["below_floor"], c["bsstdf_scattered"] < floor)


def test_bad_budgets_and_tracer_bugs(ogm3):
    with pytest.raises(InputError, match="not both"):
        sweep(ogm3, photons=100, rel_error=0.1)
    for bad in (dict(photons=0), dict(rel_error=1.5), dict(side="X"), dict(seed=-1)):
        with pytest.raises(InputError):
            sweep(ogm3, **bad)
    with pytest.raises(RuntimeError, match="negative"):
        sweep(ogm3, StandInTracer(negative=True), photons=400, batch_photons=100)


def test_no_progress_output_off_a_terminal(ogm3, capsys):
    sweep(ogm3, photons=400, batch_photons=100, progress=True)  # pytest's stderr is not a TTY
    assert capsys.readouterr().err == ""
