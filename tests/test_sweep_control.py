"""The sweep layer with a stand-in tracer of known truth and noise: rows, peak, error control, honesty."""

from __future__ import annotations

import numpy as np
import pytest
from sweep_standin import StandInTracer, ballistic, lobe, nothing

from sim.instrument import Exposure, Instrument
from sim.presets import load_preset
from sim.sweep import MIN_BATCHES, batch_seed, median_relative_error, simulate_sweep
from weave.errors import InputError
from weave.frame import direction, straight_through


@pytest.fixture(scope="module")
def ogm3():
    return load_preset("ogm3")


def sweep(preset, tracer=None, **kwargs):
    kwargs.setdefault("progress", False)
    return simulate_sweep(None, preset, trace=tracer or StandInTracer(), ballistic=ballistic, **kwargs)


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
    truth = lobe(ogm3.light_dirs, ogm3.camera_dirs("T")).ravel()
    assert np.median(np.abs(c["bsstdf_scattered"] / truth - 1)) < 0.1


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
    # The faint points (30x noisier) would need 900x more if they steered the criterion.
    assert 18 <= res.batches <= 35
    assert res.photons == res.batches * batch


def test_at_least_min_batches_and_max_seconds(ogm3):
    res = sweep(ogm3, StandInTracer(noise=1e-3), rel_error=0.5, batch_photons=10)
    assert res.batches == MIN_BATCHES and res.converged
    res = sweep(ogm3, StandInTracer(noise=100.0), rel_error=1e-4, batch_photons=10, max_seconds=0.0)
    assert res.batches == MIN_BATCHES and not res.converged


def test_photon_budget_is_split_into_batches(ogm3):
    tracer = StandInTracer()
    res = sweep(ogm3, tracer, photons=1000, batch_photons=300)
    assert res.batches == 4 and res.photons == 1000 and len(tracer.seeds) == 4
    assert tracer.seeds == [batch_seed(0, i) for i in range(4)] and len(set(tracer.seeds)) == 4
    res = sweep(ogm3, photons=100, batch_photons=1000)  # never fewer than MIN_BATCHES
    assert res.batches == MIN_BATCHES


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
    # 1920 points; with 16 batches the stderr is itself uncertain (t-like tails): 0.85-1.2 for the z spread
    assert 0.85 < np.std(z) < 1.2
    assert 0.92 < np.mean(np.abs(z) < 2) < 0.98
    truth = lobe(ogm3.light_dirs, ogm3.camera_dirs("T")).ravel()
    za = (fa - truth) / a.columns["stderr"]
    assert 0.85 < np.std(za) < 1.2 and abs(np.mean(za)) < 0.1  # unbiased


def test_both_sides(ogm3):
    res = sweep(ogm3, photons=400, batch_photons=100, side="both")
    c = res.columns
    assert len(res) == 3840
    assert np.all(c["side"][:1920] == "T") and np.all(c["side"][1920:] == "R")
    np.testing.assert_array_equal(c["camera_elevation_deg"][:1920], c["camera_elevation_deg"][1920:])
    # reflection sees no ballistic peak: total equals scattered there
    np.testing.assert_array_equal(c["bsstdf"][1920:], c["bsstdf_scattered"][1920:])
    assert np.any(c["bsstdf"][:1920] > c["bsstdf_scattered"][:1920])
    truth_r = lobe(ogm3.light_dirs, ogm3.camera_dirs("R"))
    np.testing.assert_allclose(res.side_block("bsstdf_scattered", "R"), truth_r, rtol=0.5)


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
