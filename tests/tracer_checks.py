"""Checks shared by the tracer tests (tests/test_tracer_physics.py, tests/test_sim_weaves.py)."""

from __future__ import annotations

import numpy as np


def check_tally(t, survival=False):
    """Invariants every estimate must satisfy: finite, non-negative, no transmittance above 1,
    R + T + T_b + A = 1 (per photon with ``survival``, else in expectation)."""
    for name in ("f_scattered", "f_stderr", "R", "T", "A", "t_ballistic_sampled", "truncated"):
        v = np.asarray(getattr(t, name))
        assert np.all(np.isfinite(v)), name
        assert np.all(v >= 0), f"{name} has negative entries: {v.min()}"
    for name in ("R", "T", "A", "t_ballistic_sampled"):
        assert np.all(getattr(t, name) <= 1 + 1e-6), name
    assert np.all(t.T + t.t_ballistic_sampled <= 1 + 1e-6)
    total = t.R + t.T + t.t_ballistic_sampled + t.A
    if survival:  # every photon ends in exactly one bin
        np.testing.assert_allclose(total, 1.0, atol=1e-5)
    else:  # Russian roulette: in expectation
        err = np.sqrt(t.R_stderr ** 2 + t.T_stderr ** 2 + t.A_stderr ** 2)
        assert np.all(np.abs(total - 1) <= 4 * err + 1e-5), (total, err)
    assert t.segments > 0 and t.seconds > 0


def z_scores(a, ea, b, eb) -> np.ndarray:
    """(a − b) in units of the combined standard error of two independent estimates."""
    return (np.asarray(a) - np.asarray(b)) / np.hypot(ea, eb)


def assert_hemispherical_agree(a, b, z_max):
    """R, T and A of two independent tallies agree within ``z_max`` combined standard errors."""
    for name in ("R", "T", "A"):
        diff = np.abs(getattr(a, name) - getattr(b, name))
        err = np.hypot(getattr(a, name + "_stderr"), getattr(b, name + "_stderr"))
        assert np.all(diff <= z_max * err), (name, diff / err)
