"""Where Monte Carlo suffers: long walks, extreme anisotropy, on the slab against adding–doubling.

The reference is :func:`tracer_checks.adding_doubling_totals` (iadpython with a stable quadrature) at
96 angles; its distance from 64 angles (under 5e-5 here) is added to each tolerance
(:func:`assert_totals_agree`). iadpython's own
quadrature is not used: at 32 angles it is 0.5 % (T, g = 0.99) and 2 % (R, g = −0.99) off.
"""

from __future__ import annotations

import numpy as np
import pytest
from tracer_checks import adding_doubling_totals

pytest.importorskip("iadpython")


def assert_totals_agree(res, albedo, tau, g):
    """R and T of a slab run at normal incidence within 3 of its standard errors of adding–doubling
    with 96 angles, plus how far 64 angles are from it."""
    (r64, t64), (r96, t96) = (adding_doubling_totals(albedo, tau, g, 0.0, q) for q in (64, 96))
    spread = max(abs(r64 - r96), abs(t64 - t96))
    assert abs(res["R"] - r96) <= 3 * res["R_stderr"] + spread, (res["R"], res["R_stderr"], r96)
    assert abs(res["T"] - t96) <= 3 * res["T_stderr"] + spread, (res["T"], res["T_stderr"], t96)


def test01_long_walks_albedo_0999_depth_50(mi):
    """Walks of ~2500 collisions (albedo 0.999, optical depth 50, 32 000 photons): energy kept in
    expectation, R and T those of adding–doubling within 3 standard errors (T = 0.0111 ± 0.0004,
    R = 0.912 ± 0.0012). Fails for a 15 % bias in T or a 0.5 % bias in R."""
    from sim.slab import run_slab

    res = run_slab(50.0, 0.999, 0.0, 0.0, photons=32_000, seed=9)
    total = res["R"] + res["T_scattered"] + res["T_b_sampled"] + res["A"]
    err = np.sqrt(res["R_stderr"] ** 2 + res["T_stderr"] ** 2 + res["A_stderr"] ** 2)
    assert abs(total - 1) <= 4 * err + 1e-5, (total, err)
    assert_totals_agree(res, 0.999, 50.0, 0.0)


@pytest.mark.parametrize("g", [0.99, -0.99])
def test02_extreme_anisotropy_slab(mi, g):
    """|g| = 0.99 (albedo 0.9, optical depth 2, 100 000 photons): R and T within 3 standard errors of
    adding–doubling. Fails for a 1.5 % bias in T (either g) or in R at g = −0.99 (R = 0.55); at
    g = 0.99, R = 0.0025 ± 0.00014 only catches a 25 % bias."""
    from sim.slab import run_slab

    res = run_slab(2.0, 0.9, g, 0.0, photons=100_000, seed=31)
    assert_totals_agree(res, 0.9, 2.0, g)
