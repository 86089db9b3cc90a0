"""The slab at extreme optical depths (1e3, 1e6, 1e9) and at 89.9° incidence, and the truncation guard.

Reference: adding–doubling (iadpython), index-matched, with the quadrature built as
iadpython builds it (Radau on [0, cos θ_i] and [cos θ_i, 1]) but by a numerically stable
Radau rule: iadpython's own (``scipy.special.legendre`` coefficients) breaks down above
about 24 points, and at 89.9° 16 points are 0.004 short of the converged value. With 96
points the totals are converged to 3e-5 (64 points differ by 2e-5 at 89.9°, checked below).
At these depths (albedo 0.999, g 0.9: μ_eff τ >= 17) the slab is semi-infinite: the three
depths share one R, the reference :func:`semi_infinite_R` (adding–doubling at τ = 1e3, equal to 1e-5 to its values at
1e4 and 1e6; at 1e9 and 89.9° iadpython's doubling itself breaks down with 64 points or more,
from a starting layer of 1e-6 doubled 50 times, and returns R = 0.002).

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

iadpython = pytest.importorskip("iadpython")

ALBEDO, G = 0.999, 0.9
QUAD_PTS = 96


def radau(n: int, a: float, b: float):
    """Radau nodes and weights on [a, b] including b (ascending), from Legendre series (stable for large n)."""
    from numpy.polynomial import legendre

    c = np.zeros(n + 1)
    c[n - 1] = c[n] = 1.0  # P_{n-1} + P_n: its roots are -1 and the interior nodes
    roots = np.sort(np.real(legendre.legroots(c)))
    x = np.concatenate([[-1.0], roots[1:]])
    p = legendre.legval(x[1:], np.eye(n)[n - 1])
    w = np.empty(n)
    w[0] = 2.0 / n**2
    w[1:] = (1 - x[1:]) / (n**2 * p**2)
    return np.flip(x * 0.5 * (a - b) + 0.5 * (a + b)), np.flip(w * 0.5 * (b - a))


def adding_doubling_totals(tau: float, incidence_deg: float, quad_pts: int = QUAD_PTS) -> tuple:
    """(R, T) of the index-matched slab for collimated incidence at ``incidence_deg``."""
    s = iadpython.Sample(a=ALBEDO, b=tau, g=G, d=1, n=1, quad_pts=quad_pts)
    mu0 = math.cos(math.radians(incidence_deg))
    s.nu_0 = mu0
    if mu0 >= 1.0:
        nu, w = radau(quad_pts, 0.0, 1.0)
    else:
        (a1, w1), (a2, w2) = radau(quad_pts // 2, 0.0, mu0), radau(quad_pts // 2, mu0, 1.0)
        nu, w = np.concatenate([a1, a2]), np.concatenate([w1, w2])
    s.nu, s.twonuw = nu, 2 * nu * w  # iadpython only builds its own quadrature when nu is None
    R, T = iadpython.simple_layer_matrices(s)
    j = int(np.argmin(np.abs(nu - mu0)))
    assert abs(nu[j] - mu0) < 1e-9
    return float((s.twonuw @ R)[j]), float((s.twonuw @ T)[j])


@functools.lru_cache(maxsize=None)
def semi_infinite_R(incidence_deg: float) -> float:
    """Reflectance of the semi-infinite slab (module docstring)."""
    return adding_doubling_totals(1e3, incidence_deg)[0]


def test01_reference_is_converged_and_semi_infinite():
    for inc in (0.0, 60.0, 89.9):
        r_inf = semi_infinite_R(inc)
        assert abs(adding_doubling_totals(1e3, inc, 64)[0] - r_inf) < 3e-5, inc
        for tau in (1e4, 1e6):
            r, t = adding_doubling_totals(tau, inc)
            assert abs(r - r_inf) < 1e-5 and t < 1e-12
    # the values the report quotes
    assert semi_infinite_R(0.0) == pytest.approx(0.74595, abs=1e-5)
    assert semi_infinite_R(60.0) == pytest.approx(0.81906, abs=1e-5)
    assert semi_infinite_R(89.9) == pytest.approx(0.94322, abs=1e-5)
    assert semi_infinite_R(89.9) - adding_doubling_totals(1e3, 89.9, 16)[0] > 0.003  # iadpython's default: short


CASES = [(tau, inc) for tau in (1e3, 1e6, 1e9) for inc in (0.0, 89.9)]


@pytest.fixture(scope="module")
def deep_results(mi):
    from sim.slab import run_slab

    return {case: run_slab(case[0], ALBEDO, G, case[1], photons=60_000, seed=11 + k) for k, case in enumerate(CASES)}


@pytest.mark.parametrize("tau,incidence", CASES)
def test02_deep_slab_matches_adding_doubling(deep_results, tau, incidence):
    res = deep_results[(tau, incidence)]
    r_ad = semi_infinite_R(incidence)
    # 3.5 standard errors plus the surface offset's bias (σ_t <= 1/mm: skips < 1e-4 optical depths)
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

    with pytest.warns(TruncationWarning):  # 3000 collisions: about 5e-3 of the weight cut
        res = run_slab(1e3, ALBEDO, G, 0.0, photons=20_000, seed=1, max_collisions=3000)
    assert 1e-4 < res["truncated"] < 1e-2
    with pytest.raises(InputError, match="max-collisions"):  # 200 collisions: 30 % cut
        run_slab(1e3, ALBEDO, G, 0.0, photons=20_000, seed=1, max_collisions=200)
    rc = main(["slab", "--optical-depth", "1e3", "--albedo", "0.999", "--g", "0.9", "--photons", "5000",
               "--max-collisions", "200"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("weave-sim: error:") and "\n" not in err and "--max-collisions" in err
    rc = main(["slab", "--optical-depth", "2", "--albedo", "0.9", "--g", "0.5", "--photons", "5000"])
    out = capsys.readouterr().out
    assert rc == 0 and "truncated 0" in out
