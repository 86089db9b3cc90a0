"""Where Monte Carlo suffers: long walks, extreme anisotropy, on the slab against adding–doubling."""

from __future__ import annotations

import time

import numpy as np
import pytest

iadpython = pytest.importorskip("iadpython")


def ad_totals(albedo, tau, g, quad_pts):
    s = iadpython.Sample(a=albedo, b=tau, g=g, d=1, n=1, quad_pts=quad_pts)
    ur1, ut1, _, _ = s.rt()
    return float(ur1), float(ut1)


def test01_long_walks_albedo_0999_depth_50_end_in_bounded_time(mi):
    from sim.slab import run_slab

    start = time.perf_counter()
    res = run_slab(50.0, 0.999, 0.0, 0.0, photons=4000, seed=9)
    assert time.perf_counter() - start < 120
    total = res["R"] + res["T_scattered"] + res["T_b_sampled"] + res["A"]
    err = np.sqrt(res["R_stderr"] ** 2 + res["T_stderr"] ** 2 + res["A_stderr"] ** 2)
    assert abs(total - 1) <= 4 * err + 1e-5, (total, err)
    R_ad, T_ad = ad_totals(0.999, 50.0, 0.0, 16)
    assert abs(res["R"] - R_ad) <= 3 * res["R_stderr"], (res["R"], res["R_stderr"], R_ad)
    assert abs(res["T"] - T_ad) <= 3 * res["T_stderr"] + 1e-4, (res["T"], res["T_stderr"], T_ad)


@pytest.mark.parametrize("g", [0.99, -0.99])
def test02_extreme_anisotropy_slab(mi, g):
    """Tolerance: 3σ plus adding–doubling's own quadrature spread (16 vs 32 angles) at |g| = 0.99."""
    from sim.slab import run_slab

    res = run_slab(2.0, 0.9, g, 0.0, photons=100_000, seed=31)
    (r16, t16), (r32, t32) = ad_totals(0.9, 2.0, g, 16), ad_totals(0.9, 2.0, g, 32)
    assert abs(res["R"] - r32) <= 3 * res["R_stderr"] + abs(r16 - r32)
    assert abs(res["T"] - t32) <= 3 * res["T_stderr"] + abs(t16 - t32)
