"""Colour sweeps in the fit: per-channel amplitudes (:mod:`fit.channels`) and the sweep-file columns.

References: synthetic sweeps of known parameters and known channel scales (:mod:`fit.synthetic`),
and the models themselves (every one must be linear in its amplitudes for one scale to carry a channel).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fit.models import MODEL_NAMES, get_model
from fit.synthetic import synthetic_sweep
from sim.sweepfile import CHANNELS, CHANNEL_VALUES, COLUMNS, SweepFile, channel_column, format_csv, read_sweep
from weave.errors import InputError

TRUTH = {"A_d": 0.3, "g_d": 0.2, "A_s": 0.5, "g_s": 0.85}
#: Each channel's amplitudes relative to the truth (a reddish fabric).
CHANNEL_FACTORS = (1.4, 0.9, 0.45)
NOISE = 0.01


def _colour_sweep_file(model="two-lobe", truth=TRUTH, factors=CHANNEL_FACTORS) -> SweepFile:
    """A colour sweep table: channel c is the model at ``factors[c]`` × its amplitudes with its own 1 %
    noise, the standard columns their mean (as sim writes it)."""
    m = get_model(model)
    columns, values, errors = None, [], []
    for k, factor in enumerate(factors):
        scaled = {n: v * (factor if p.amplitude else 1.0) for (n, v), p in zip(truth.items(), m.parameters)}
        data = synthetic_sweep(model, m.pack(scaled), noise=NOISE, seed=10 + k)
        values.append(data.value)
        errors.append(data.stderr)
        if columns is None:
            columns = {"light_elevation_deg": data.light_elevation_deg, "light_azimuth_deg": data.light_azimuth_deg,
                       "camera_elevation_deg": data.camera_elevation_deg, "camera_azimuth_deg": data.camera_azimuth_deg,
                       "side": np.full(len(data), "T")}
    mean, err = np.mean(values, axis=0), np.sqrt(np.sum(np.square(errors), axis=0)) / len(factors)
    columns.update(bsstdf=mean, bsstdf_scattered=mean, stderr=err)
    for c, v, e in zip(CHANNELS, values, errors):
        columns.update({channel_column("bsstdf", c): v, channel_column("bsstdf_scattered", c): v,
                        channel_column("stderr", c): e})
    return SweepFile(columns=columns)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test01_every_model_is_linear_in_its_amplitudes(name):
    """One factor on the amplitude parameters scales f by that factor (what a channel scale relies on)."""
    from test_fit_models import THETA, _directions

    model = get_model(name)
    params = np.asarray(THETA[name], dtype=float)
    inc, out = _directions(side=model.side)
    scaled = np.where([p.amplitude for p in model.parameters], 1.7 * params, params)
    np.testing.assert_allclose(model.evaluate(scaled, inc, out), 1.7 * model.evaluate(params, inc, out), rtol=1e-10)


def test02_fit_recovers_known_channel_amplitudes():
    """Channel factors (1.4, 0.9, 0.45) of a two-lobe sweep with 1 % noise: the shape fitted on the
    mean, each channel's scale and amplitudes within 4 standard errors (the scale's and the mean
    amplitude's: 0.05-0.1 %; fails for a 0.3 % bias in a channel's amplitudes), the shared shape within
    3 (fails for g_d 0.0013 or g_s 0.0005 off)."""
    import fit

    result = fit.fit_sweep(_colour_sweep_file(), model="two-lobe", starts=4)
    record = result.to_dict()["channels"]
    assert record["order"] == list(CHANNELS)
    stderr = dict(zip(result.model.param_names, result.stderr))
    for k, factor in enumerate(CHANNEL_FACTORS):
        scale_rel = record["scale_stderr"][k] / record["scale"][k]
        for name in ("A_d", "A_s"):
            rel = 4 * np.hypot(scale_rel, stderr[name] / result.values[name])
            assert record["amplitudes"][name][k] == pytest.approx(factor * TRUTH[name], rel=rel), (name, k)
        # the scale that takes the mean's A_d to the channel's, the mean's own error included
        expected_scale = factor * TRUTH["A_d"] / result.values["A_d"]
        err = np.hypot(record["scale_stderr"][k], expected_scale * stderr["A_d"] / result.values["A_d"])
        assert abs(record["scale"][k] - expected_scale) < 4 * err, (k, record["scale"][k], expected_scale, err)
        # the residuals are the noise (1 % is 0.0043 in log10): its RMS over 1920 points within 4 standard errors
        assert record["log10_rms"][k] == pytest.approx(NOISE / np.log(10), rel=4 / np.sqrt(2 * 1920)), k
    for name in ("g_d", "g_s"):  # the shared shape
        assert abs(result.values[name] - TRUTH[name]) <= 3 * stderr[name], (name, result.values[name], stderr[name])


def test03_channel_columns_round_trip_and_mono_files_still_read(tmp_path):
    """Written and read back, a colour sweep keeps its nine channel columns bit for bit after the standard
    ones; a file without them is monochrome (no channels) as before."""
    sweep = _colour_sweep_file()
    path = tmp_path / "colour.csv"
    path.write_text(format_csv(sweep.columns))
    back = read_sweep(path)
    header = path.read_text().splitlines()[0].split(",")
    assert tuple(header[:len(COLUMNS)]) == COLUMNS
    assert back.channels == CHANNELS
    for c in CHANNELS:
        for name in CHANNEL_VALUES:
            np.testing.assert_array_equal(back.columns[channel_column(name, c)], sweep.columns[channel_column(name, c)])
    mono = {k: v for k, v in sweep.columns.items() if k in COLUMNS}
    (tmp_path / "mono.csv").write_text(format_csv(mono))
    assert read_sweep(tmp_path / "mono.csv").channels == ()


def test04_a_mono_sweep_fits_without_channels():
    import fit

    mono = replace(_colour_sweep_file(), columns={k: v for k, v in _colour_sweep_file().columns.items()
                                                  if k in COLUMNS})
    assert "channels" not in fit.fit_sweep(mono, model="two-lobe", starts=2).to_dict()


def test05_incomplete_or_bad_channel_columns_are_refused(tmp_path):
    """A colour sweep missing one channel column, or with a negative channel error, is bad input naming it."""
    columns = _colour_sweep_file().columns
    partial = {k: v for k, v in columns.items() if k != "bsstdf_g"}
    (tmp_path / "partial.csv").write_text(format_csv(partial))
    with pytest.raises(InputError, match=r"\[bsstdf_g\].*bsstdf_g is missing"):
        read_sweep(tmp_path / "partial.csv")
    bad = dict(columns, stderr_b=-columns["stderr_b"])
    (tmp_path / "bad.csv").write_text(format_csv(bad))
    with pytest.raises(InputError, match=r"line 2 \[stderr_b\].*>= 0"):
        read_sweep(tmp_path / "bad.csv")
