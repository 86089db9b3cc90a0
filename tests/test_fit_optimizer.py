"""The one nlopt wrapper (fit.optimizer.minimize) and the one parameter type (fit.parameters.Parameter)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fit.optimizer import STOP_REASONS, minimize
from fit.parameters import Parameter


def bowl(x):
    return float(np.sum((np.asarray(x) - 0.3) ** 2))


@pytest.mark.parametrize("k", [1, 3])
def test01_a_box_search_finds_the_minimum_and_says_why_it_stopped(k):
    """BOBYQA (Nelder–Mead in one dimension) reaches a bowl's minimum to its step tolerance; the
    run counts its evaluations, the start's included, and names its stop in words."""
    run = minimize(bowl, np.full(k, 0.8), np.zeros(k), np.ones(k), max_evaluations=200, xtol_abs=1e-6,
                   initial_step=0.1, evaluate_start=True)
    assert np.allclose(run.x, 0.3, atol=1e-4) and run.loss < 1e-8
    assert run.status == "xtol_reached" and run.reason == STOP_REASONS["xtol_reached"] == "step below tolerance"
    assert 1 < run.evaluations <= 200


def test02_the_start_is_evaluated_and_counts_against_the_budget():
    """With evaluate_start the start itself (pulled 10⁻⁶ of the box inside) is the first evaluation
    and takes one from the budget (nlopt's own part is at least one); a search never ends above its
    start."""
    seen = []

    def f(x):
        seen.append(np.array(x))
        return bowl(x)

    run = minimize(f, [0.0, 1.0], [0.0, 0.0], [1.0, 1.0], max_evaluations=1, initial_step=0.2, evaluate_start=True)
    np.testing.assert_array_equal(seen[0], [1e-6, 1 - 1e-6])
    assert run.evaluations == len(seen) == 2 and run.status == "maxeval_reached"
    assert run.loss <= bowl(seen[0])


class Stop(Exception):
    pass


@pytest.mark.parametrize("error", [Stop, ValueError])
def test03_an_error_of_the_objective_passes_through(error):
    """The caller's errors (a time limit, bad input: InputError is a ValueError) are not taken for an
    optimiser failure to retry."""
    calls = []

    def f(x):
        calls.append(1)
        if len(calls) == 4:
            raise error("stop")
        return bowl(x)

    with pytest.raises(error):
        minimize(f, [0.5, 0.5], [0.0, 0.0], [1.0, 1.0], max_evaluations=50, initial_step=0.1, retries=2)
    assert len(calls) == 4


@pytest.mark.parametrize("transform", ["log", "linear"])
def test04_the_unit_box_and_the_step(transform):
    """A parameter's unit coordinate spans its box (per e-fold for log: the middle is the geometric
    mean), clips outside it, and its finite-difference step points inwards at the upper bound."""
    p = Parameter("q", 0.5, 8.0, transform)
    assert p.from_unit(0.0) == 0.5 and p.from_unit(1.0) == pytest.approx(8.0)
    assert p.from_unit(0.5) == pytest.approx(2.0 if transform == "log" else 4.25)
    assert p.to_unit(100.0) == 1.0 and p.to_unit(0.0) == 0.0
    for u in (0.1, 0.37, 0.9):
        assert p.to_unit(p.from_unit(u)) == pytest.approx(u)
    assert p.step(p.lower) > 0 and p.step(p.upper) < 0
    h = p.step(2.0, fraction=0.25)  # a quarter of the box: in the unit coordinate for log, in value for linear
    assert (p.to_unit(2.0 + h) - p.to_unit(2.0) if transform == "log" else h / 7.5) == pytest.approx(0.25)
    assert math.isclose(float(p.to_physical(p.to_internal(3.0))), 3.0)
