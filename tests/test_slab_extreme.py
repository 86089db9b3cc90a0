"""The slab at extreme optical depths (1e3, 1e6, 1e9) and at 89.9° incidence, and the truncation guard.

Reference: adding–doubling (iadpython), index-matched, with the stable Radau quadrature of
:func:`tracer_checks.adding_doubling_totals` at 96 points (iadpython's own rule breaks down above
about 24 points, and at 89.9° 16 points are 0.004 short of the converged value). At these depths
(albedo 0.999, g 0.9: μ_eff τ >= 17) the slab is semi-infinite: the three depths share one R, the
reference :func:`semi_infinite_R` (adding–doubling at τ = 1e3; at 1e9 and 89.9° iadpython's doubling
itself breaks down with 64 points or more, from a starting layer of 1e-6 doubled 50 times, and
returns R = 0.002). It checks itself once as it is computed: converged in the quadrature and
independent of the depth.

Before the slab kept σ_t = τ / (1 mm) (free paths of 1e-9 mm at τ = 1e9 next to
coordinates of 1 mm), ``weave-sim slab --optical-depth 1e9 --albedo 0.999 --g 0.9
--incidence 89.9`` returned R = 0, A = 0.9997; now the thickness carries τ with σ_t <= 1/mm.
"""

from __future__ import annotations

import functools
import json
import math
import warnings

import numpy as np
import pytest

from weave.errors import InputError
from weave_sim.cli.main import main

from tracer_checks import adding_doubling_totals

pytest.importorskip("iadpython")

ALBEDO, G = 0.999, 0.9
QUAD_PTS = 96


@functools.lru_cache(maxsize=None)
def semi_infinite_R(incidence_deg: float) -> float:
    """Reflectance of the semi-infinite slab (module docstring), checked as it is computed: 64
    quadrature points within 3e-5 of the 96 used (the tests' bias allowance is 5e-4), and τ = 1e4 and
    1e6 within 1e-5 of τ = 1e3 with T < 1e-12 (R = 0.74595 at 0°, 0.81906 at 60°, 0.94322 at 89.9°)."""
    r_inf = adding_doubling_totals(ALBEDO, 1e3, G, incidence_deg, QUAD_PTS)[0]
    assert abs(adding_doubling_totals(ALBEDO, 1e3, G, incidence_deg, 64)[0] - r_inf) < 3e-5, incidence_deg
    for tau in (1e4, 1e6):
        r, t = adding_doubling_totals(ALBEDO, tau, G, incidence_deg, QUAD_PTS)
        assert abs(r - r_inf) < 1e-5 and t < 1e-12, (incidence_deg, tau, r, t)
    return r_inf


CASES = [(tau, inc) for tau in (1e3, 1e6, 1e9) for inc in (0.0, 89.9)]


@pytest.fixture(scope="module")
def deep_results(mi):
    from sim.slab import run_slab

    return {case: run_slab(case[0], ALBEDO, G, case[1], photons=60_000, seed=11 + k) for k, case in enumerate(CASES)}


@pytest.mark.validate
@pytest.mark.parametrize("tau,incidence", CASES)
def test02_deep_slab_matches_adding_doubling(deep_results, tau, incidence):
    res = deep_results[(tau, incidence)]
    r_ad = semi_infinite_R(incidence)
    # 3.5 standard errors plus the surface offset's bias (σ_t <= 1/mm: skips < 1e-4 optical depths):
    # 0.7 % of R at 0°, 0.3 % at 89.9°; fails for a 1 % bias in R in every case (seeds 11-16: within 1.3σ)
    assert abs(res["R"] - r_ad) <= 3.5 * res["R_stderr"] + 5e-4, (res["R"], res["R_stderr"], r_ad)
    assert res["T"] < 1e-6 and res["T_b"] == 0.0
    assert res["truncated"] == 0.0
    assert 0.5 < res["sigma_t_per_mm"] <= 1.0 and res["thickness_mm"] >= tau
    err = math.hypot(res["R_stderr"], res["A_stderr"])
    assert abs(res["R"] + res["T"] + res["A"] - 1) < 4 * err + 1e-4


def test03_thickness_carries_the_optical_depth():
    from sim.slab import THICKNESS_MM, slab_thickness

    assert slab_thickness(0.0) == slab_thickness(0.5) == slab_thickness(1.0) == THICKNESS_MM
    for tau in (1.5, 2.0, 8.0, 1e3, 1e6, 1e9, 1e15):
        t = slab_thickness(tau)
        assert t >= tau and 0.5 < tau / t <= 1.0 and math.log2(t).is_integer()


@pytest.mark.validate
def test04_cli_deep_slab_gives_the_semi_infinite_reflectance(mi, capsys):
    rc = main(["slab", "--optical-depth", "1e9", "--albedo", "0.999", "--g", "0.9", "--incidence", "89.9",
               "--photons", "40000", "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    r_ad = semi_infinite_R(89.9)
    assert abs(res["R"] - r_ad) <= 3.5 * res["R_stderr"] + 5e-4
    assert res["truncated"] == 0.0 and res["max_collisions"] == 20000


def test05_truncation_thresholds():
    from sim.truncation import TRUNCATION_ERROR, TRUNCATION_WARN, TruncationWarning, check_truncated

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_truncated([0.0, TRUNCATION_WARN], what="x", remedy="y") == TRUNCATION_WARN
        assert check_truncated(None, what="x", remedy="y") == 0.0
    with pytest.warns(TruncationWarning, match="cut at the collision bound"):
        check_truncated([0.0, 2 * TRUNCATION_WARN], what="x", remedy="do this")
    with pytest.raises(InputError, match="do this"):
        check_truncated(np.array([1.5 * TRUNCATION_ERROR]), what="x", remedy="do this", section="--max-collisions")


def test06_truncated_walks_warn_or_refuse(mi, capsys):
    """A deep, nearly conservative slab with a low collision bound: the cut weight is reported."""
    from sim.slab import run_slab
    from sim.truncation import TruncationWarning

    # 3000 collisions: about 5e-3 of the weight cut (seeds 1-3: 0.0047-0.0049 at 5000 photons, 0.0047-0.0051 at
    # 20000; about 25 photons' worth of 5000, so either bound lies over 4 Poisson errors away)
    with pytest.warns(TruncationWarning):
        res = run_slab(1e3, ALBEDO, G, 0.0, photons=5000, seed=1, max_collisions=3000)
    assert 1e-4 < res["truncated"] < 1e-2
    with pytest.raises(InputError, match="max-collisions"):  # 200 collisions: 30 % cut
        run_slab(1e3, ALBEDO, G, 0.0, photons=5000, seed=1, max_collisions=200)
    rc = main(["slab", "--optical-depth", "1e3", "--albedo", "0.999", "--g", "0.9", "--photons", "5000",
               "--max-collisions", "200"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("weave-sim: error:") and "\n" not in err and "--max-collisions" in err
    rc = main(["slab", "--optical-depth", "2", "--albedo", "0.9", "--g", "0.5", "--photons", "5000"])
    out = capsys.readouterr().out
    assert rc == 0 and "truncated 0" in out
