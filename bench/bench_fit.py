"""Fitting speed and accuracy: final loss against time for each nlopt algorithm, plus the fit's own timing.

Usage::

    .venv/bin/python bench/bench_fit.py [OUT_DIR] [--starts-check 50] [--quick]

Writes into OUT_DIR (default ``bench/results/``):

* ``fit_speed_accuracy.csv`` / ``.png``: for every algorithm and evaluation budget, the
  seconds taken and the final loss above the best loss any run found (two-lobe model,
  1920-point OGM-3 sweep with 5 % noise). Local algorithms run from 12 low-discrepancy
  starts (budget = evaluations per start); global ones run alone (budget = total evaluations).
* ``fit_timing.csv``: the default two-lobe fit (12 starts, LD_LBFGS) timed 5 times, and
  for every model the number of 50 starts that reach the same optimum.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import nlopt
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.results_io import write_records  # noqa: E402
from fit.fitting import fit_sweep  # noqa: E402
from fit.models import get_model  # noqa: E402
from fit.objective import Objective  # noqa: E402
from fit.optimizer import TrackedObjective, run_optimizer  # noqa: E402
from fit.starts import data_scale, start_points  # noqa: E402
from fit.synthetic import synthetic_sweep  # noqa: E402
from weave.atomic import atomic_path  # noqa: E402

TRUTH = {"two-lobe": [0.3, 0.2, 0.4, 0.9], "two-lobe-path": [0.3, 0.2, 0.4, 0.9, 0.6],
         "two-lobe-aniso": [0.3, 0.2, 0.4, 0.9, 0.3], "reflect-lobe": [0.25, 0.08, 0.6]}
LOCAL = ("LD_LBFGS", "LD_SLSQP", "LD_MMA", "LD_TNEWTON_PRECOND_RESTART", "LN_BOBYQA", "LN_SBPLX",
         "LN_NELDERMEAD", "LN_COBYLA")
GLOBAL = ("GN_MLSL_LDS", "GN_DIRECT_L", "GN_CRS2_LM", "GN_ISRES", "GN_ESCH")
LOCAL_BUDGETS = (10, 30, 100, 300, 1000)
GLOBAL_BUDGETS = (300, 1000, 3000, 10000, 30000)
STARTS = 12


def _opt(name: str, lower, upper, maxeval: int) -> nlopt.opt:
    opt = nlopt.opt(getattr(nlopt, name), len(lower))
    opt.set_lower_bounds(lower)
    opt.set_upper_bounds(upper)
    opt.set_maxeval(maxeval)
    opt.set_ftol_rel(1e-12)
    opt.set_xtol_rel(1e-10)
    if name == "GN_MLSL_LDS":
        local = _opt("LD_LBFGS", lower, upper, 200)
        opt.set_local_optimizer(local)
    return opt


def run_local(objective: Objective, name: str, budget: int, scale: float) -> tuple[float, float, int]:
    """(seconds, best loss, evaluations) of ``STARTS`` local runs with ``budget`` evaluations each."""
    lower, upper = objective.internal_bounds()
    objective.evaluations = 0
    t0 = time.perf_counter()
    best = np.inf
    for x0 in start_points(objective, scale, STARTS, seed=0):
        best = min(best, run_optimizer(_opt(name, lower, upper, budget), TrackedObjective(objective), x0).loss)
    return time.perf_counter() - t0, best, objective.evaluations


def run_global(objective: Objective, name: str, budget: int, scale: float) -> tuple[float, float, int]:
    """(seconds, loss, evaluations) of one global run with ``budget`` evaluations."""
    lower, upper = objective.internal_bounds()
    objective.evaluations = 0
    x0 = start_points(objective, scale, 1, seed=0)[0]
    t0 = time.perf_counter()
    loss = run_optimizer(_opt(name, lower, upper, budget), TrackedObjective(objective), x0).loss
    return time.perf_counter() - t0, loss, objective.evaluations


def speed_accuracy(quick: bool) -> list[dict]:
    data = synthetic_sweep("two-lobe", TRUTH["two-lobe"], 0.05, 1)
    objective = Objective(get_model("two-lobe"), data)
    scale = data_scale(data)
    rows = []
    local_budgets = LOCAL_BUDGETS[:3] if quick else LOCAL_BUDGETS
    global_budgets = GLOBAL_BUDGETS[:3] if quick else GLOBAL_BUDGETS
    for name in LOCAL:
        for budget in local_budgets:
            sec, loss, ev = run_local(objective, name, budget, scale)
            rows.append({"algorithm": name, "stage": f"local x{STARTS} starts",
                         "derivatives": "gradient" if name.startswith("LD") else "derivative-free",
                         "budget": budget, "evaluations": ev, "seconds": sec, "loss": loss})
    for name in GLOBAL:
        for budget in global_budgets:
            sec, loss, ev = run_global(objective, name, budget, scale)
            rows.append({"algorithm": name, "stage": "global",
                         "derivatives": "gradient (local LD_LBFGS)" if name == "GN_MLSL_LDS" else "derivative-free",
                         "budget": budget, "evaluations": ev, "seconds": sec, "loss": loss})
    best = min(r["loss"] for r in rows)
    for r in rows:
        r["loss_above_best"] = r["loss"] - best
    return rows


def timing(starts_check: int) -> list[dict]:
    rows = []
    data = synthetic_sweep("two-lobe", TRUTH["two-lobe"], 0.05, 1)
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        result = fit_sweep(data, model="two-lobe")
        times.append(time.perf_counter() - t0)
    rows.append({"what": "two-lobe fit, 1920 points, 12 starts, LD_LBFGS (median of 5)",
                 "seconds": float(np.median(times)), "evaluations": result.fit_info["evaluations"],
                 "starts": 12, "starts_at_best": result.fit_info["starts_at_best"]})
    for name, truth in TRUTH.items():
        data = synthetic_sweep(name, truth, 0.05, 2)
        t0 = time.perf_counter()
        result = fit_sweep(data, model=name, starts=starts_check)
        rows.append({"what": f"{name}: {starts_check} starts", "seconds": time.perf_counter() - t0,
                     "evaluations": result.fit_info["evaluations"], "starts": starts_check,
                     "starts_at_best": result.fit_info["starts_at_best"]})
    return rows


def plot(path: Path, rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    for name in dict.fromkeys(r["algorithm"] for r in rows):
        sel = [r for r in rows if r["algorithm"] == name]
        style = "-o" if sel[0]["stage"] != "global" else "--s"
        ax.plot([r["seconds"] for r in sel], [max(r["loss_above_best"], 1e-9) for r in sel], style, ms=4,
                label=f"{name} ({sel[0]['stage']}, {sel[0]['derivatives']})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("seconds")
    ax.set_ylabel("final loss − best loss (floored at 1e-9)")
    ax.set_title("two-lobe fit of a 1920-point sweep: accuracy against time per nlopt algorithm")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", nargs="?", default=str(Path(__file__).resolve().parent / "results"),
                        help="output folder (default bench/results/)")
    parser.add_argument("--starts-check", type=int, default=50, help="starts for the same-optimum check (50)")
    parser.add_argument("--quick", action="store_true", help="the three smallest budgets only")
    args = parser.parse_args(argv)
    out = Path(args.out)
    rows = speed_accuracy(args.quick)
    write_records(out / "fit_speed_accuracy.csv", rows, float_format=".6g")
    plot(out / "fit_speed_accuracy.png", rows)
    times = timing(args.starts_check)
    write_records(out / "fit_timing.csv", times, float_format=".6g")
    for r in times:
        print(f"{r['what']}: {r['seconds']:.3f} s, {r['evaluations']} evaluations, "
              f"{r['starts_at_best']}/{r['starts']} starts at the best optimum")
    print(f"wrote {out / 'fit_speed_accuracy.csv'}, {out / 'fit_speed_accuracy.png'}, {out / 'fit_timing.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
