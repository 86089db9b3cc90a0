"""Calibrate drafts to the measured fabrics in ``../shared/data/bsdf``: figures against the goals.

For each (measured file, draft) pair, :func:`weave_sim.twin.calibrate.calibrate` with its default
settings (a 600 s search limit) and the parameters :data:`FREE`, the fill included (dense screens
are less open than the default 85 % fill allows) and the fibre fuzz (fitted after the bare yarns):
log₁₀ RMS on the training incidences (<= 30°) and the held-out ones (<= 50°), hemispherical T per
incidence against the measurement, the front reflection, the best baseline on the held-out
incidences and the twin's figure over it, time, evaluations and the stopping reason, with the
machine's load (the calibration trains on every block the file has: docs/calibration.md). Writes per pair
``bench/results/calibrate_<name>.wif`` / ``.json`` (the report without its point-by-point table) /
``.png`` and the table ``bench/results/bench_calibrate.csv``.

Goals: log₁₀ RMS <= 0.20 (training) and <= 0.25 (held out), hemispherical T within
10 % at every incidence <= 50°, <= 10 minutes on the 2-core machine. For reference the
macroscopic two-lobe fit reaches 0.200 on the Mecho file with four parameters.

Draft choices: the Mecho 6216 shade and the Satiné 5500 screen are both roller-shade screens of
flat, dense yarns; for both the plain weave (``plain.wif``), the simplest weave with their
near-symmetric transmission and the class that predicts both best in ``--classes`` (Satiné is sold
as a basket weave; ``basket_2x2.wif`` fits it worse: README). ``--classes`` asks the data: each
file calibrated with each weave class (plain, basket, twill, satin: the samples :data:`CLASSES`) under
the same budget (:data:`CLASS_BUDGET`, evaluations), table ``bench_calibrate_classes.csv`` and a
figure per pair (``calibrate_<file>_<class>.png``).

``--cross-validate`` asks the data which free set to use: each file calibrated with its pair's draft and
each candidate of :data:`CANDIDATES` (the bare yarns; + fill and flattening; + the fuzz; + the weft's own
albedo), each under :data:`CLASS_BUDGET`, scored on what it was not trained on, the held-out incidences
(above 30°, up to 50°) of every trained block (:func:`held_out_score`), table ``bench_calibrate_cv.csv``;
the winner (:func:`choose`) is the lowest held-out score, the smaller set kept unless a larger one is lower
by more than twice the difference's standard error (the twins' own Monte Carlo noise).

``--only mecho_front``, ``--only mecho_faces`` and ``--only mecho_fibres`` run the experiments of
:data:`EXPERIMENTS`: the front blocks alone trained and the back predicted (face to face), a 3/1 twill with
the weft's own albedo, and the plain weave with SGGX fibre yarns (:data:`EXPERIMENT_YARNS`) whose fibre
roughness and twist are free beside the default set.
Each row carries every block's train / held-out / predicted log₁₀ RMS and the worst hemispherical
difference over every block.

Usage::

    .venv/bin/python bench/bench_calibrate.py [--only mecho|satine|mecho_front|mecho_faces|mecho_fibres]
        [--classes | --cross-validate]
        [--max-seconds 600] [--free cover_warp,...] [--out bench/results]
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from weave_sim.twin.calibrate import DEFAULT_FREE  # noqa: E402
from weave_sim.twin.scores import worst_ring  # noqa: E402

DATA = REPO.parent / "shared" / "data" / "bsdf"
MECHO, SATINE = "mecho_6216_measured_klems_aniso_high.xml", "cgdb_2011-SA1_Satine5500_5pct_WhitePearl.xml"
#: name -> (measured file, draft); every block the file has is trained (the command's default).
PAIRS = {"mecho": (MECHO, "plain.wif"), "satine": (SATINE, "plain.wif")}
#: name -> (measured file, draft, settings, extra free parameters): the experiments beside the default pairs.
#: ``mecho_front``: the front blocks alone trained, the back predicted (the face-to-face test);
#: ``mecho_faces``: a 3/1 twill, which shows mostly warp on the front and weft on the back, with the weft's own
#: albedo, the one structure that can reflect differently from its two faces (Mecho: R 0.40 front, 0.22 back);
#: ``mecho_surface``: the yarns' rough dielectric surface free (index and roughness), fitted in the surface stage;
#: ``mecho_untimed``: the default pair without the time limit, every stage to its evaluation budget.
EXPERIMENTS = {"mecho_front": (MECHO, "plain.wif", {"train_blocks": ("front T", "front R")}, ()),
               "mecho_faces": (MECHO, "twill_3x1.wif", {}, ("albedo_weft",)),
               "mecho_fibres": (MECHO, "plain.wif", {}, ("fibre_roughness", "twist")),
               "mecho_surface": (MECHO, "plain.wif", {}, ("surface_index", "surface_roughness")),
               "mecho_untimed": (MECHO, "plain.wif", {"max_seconds": None}, ())}
#: Experiment -> the ``[PRIVATE WEAVE-SIM]`` keys set on its draft before the calibration: ``mecho_fibres``'s
#: yarns are SGGX fibres (their roughness and twist start at the schema's 1 and 0; g, in the default set, does
#: nothing there and is reported undetermined).
EXPERIMENT_YARNS = {"mecho_fibres": {"warp fibre model": ("sggx", 0), "weft fibre model": ("sggx", 0)}}
#: Every parameter of the bare yarns, the fill and the flattening, and the fibre fuzz (isotropic: its g,
#: free on Mecho 6216, was not determined); the section exponent stays the ellipse's (README). One place: the
#: command's default (weave-sim calibrate without --free), so the figures here are what a user gets.
FREE = DEFAULT_FREE
#: One sample of each weave class.
CLASSES = {"plain": "plain.wif", "basket": "basket_2x2.wif", "twill": "twill_2x2.wif", "satin": "satin_5.wif"}
#: The weave-class comparison's budget, the same for every class: evaluations, not seconds (so that
#: the machine's load changes its time, not its answer), about half the default search.
CLASS_BUDGET = {"search_evaluations": 45, "refine_evaluations": 12, "seeds": 1, "max_seconds": None}
#: The free sets the cross-validation compares, each the one before it and more (name -> parameters).
_BARE = ("cover_warp", "cover_weft", "sigma_t", "albedo", "g")
CANDIDATES = {"bare yarns": _BARE, "+ fill, flattening": _BARE + ("fill", "flattening"),
              "+ fuzz": _BARE + ("fill", "flattening", "fuzz_depth", "fuzz_height"),
              "+ albedo_weft": _BARE + ("fill", "flattening", "fuzz_depth", "fuzz_height", "albedo_weft")}
#: A larger set wins over a smaller one only where its held-out score is lower by more than this many standard
#: errors of the difference.
CV_STDERRS = 2.0


def calibrate_pair(name: str, measured: str, draft: str, budget: dict, out: Path, stem: str,
                   free: tuple = FREE, yarns: dict | None = None) -> dict:
    """Calibrate one draft to one measured file with the settings ``budget`` changes and the parameters
    ``free``, the draft's ``[PRIVATE WEAVE-SIM]`` keys ``yarns`` set (:data:`EXPERIMENT_YARNS`); write its
    report, draft and figure; the table row."""
    from bench.results_io import stamp
    from weave_sim.twin.calibrate import CalibrationSettings, calibrate
    from weave_sim.twin.calibration_plot import plot_calibration
    from weave.wif import read_wif
    from weave.wif_writer import save_wif

    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    settings = dataclasses.replace(CalibrationSettings(), **budget)
    source = REPO / "wif_samples" / draft
    if yarns:
        base = read_wif(source)
        source = dataclasses.replace(base, private={**base.private, **yarns})
    result = calibrate(DATA / measured, source, free=free, settings=settings)
    seconds = time.perf_counter() - t0
    report = result.report()
    path = out / stem
    report.pop("simulated")  # every point (3 MB): what weave-sim calibrate's CALIBRATED.json holds besides
    path.with_suffix(".json").write_text(json.dumps(report, indent=1, allow_nan=False) + "\n")
    save_wif(result.draft, path.with_suffix(".wif"))
    plot_calibration(result, path.with_suffix(".png"), title=f"{measured} with {draft}")
    worst = worst_ring(result.hemispherical.get("T", {})) or (None, None)
    blocks = result.metrics.get("blocks") or {}
    row = {"pair": name, "measured": measured, "draft": draft, "seconds": round(seconds, 1),
           "evaluations": len(result.trace), "stopped": result.stopped, "load_start": round(load, 2),
           "load_end": round(os.getloadavg()[0], 2),
           "train_log10_rms": result.metrics["train"].get("log10_rms"),
           "held_out_log10_rms": result.metrics["held_out"].get("log10_rms"),
           "reflection_log10_rms": result.metrics.get("reflection", {}).get("log10_rms"),
           "worst_hemispherical_T": worst[0], "worst_at_deg": worst[1], "verdict": result.verdict(),
           **best_baseline(result.comparison().get("held_out") or {}),
           **{f"{block} {which}": (figures.get(which) or {}).get("log10_rms")
              for block, figures in blocks.items() for which in ("train", "held_out", "predicted")
              if figures.get(which)},
           "worst_hemispherical_any": worst_hemispherical(result.hemispherical),
           **{k: result.values[k] for k in free},
           **{f"{k}_determined": result.determined(k) for k in free}}
    row.update(stamp(row))  # the date and the machine, per row: --only keeps the other pairs' rows
    print(f"{name} ({draft}): train {row['train_log10_rms']:.3f}, held out {row['held_out_log10_rms']:.3f}, "
          f"reflection {row['reflection_log10_rms']}, hemispherical T worst {worst[0]:.1%} at {worst[1]}°, "
          f"{seconds:.0f} s ({row['evaluations']} evaluations, {result.stopped}); load {load:.1f}; "
          f"{result.verdict()}", flush=True)
    return row


def worst_hemispherical(hemispherical: dict) -> str | None:
    """The largest |relative difference| of the twin's hemispherical T or R from the measured one over every block
    and incidence, as "block at incidence: difference" (None: no hemispherical figures)."""
    found = [(worst[0], key, worst[1]) for key, rings in hemispherical.items() if (worst := worst_ring(rings))]
    if not found:
        return None
    diff, key, inc = max(found)
    return f"{key} at {inc} deg: {diff:.1%}"


def best_baseline(rows: dict) -> dict:
    """The table's columns of the best baseline on the held-out incidences (``rows``: one held-out set of
    :meth:`CalibrationResult.comparison`): its name and figure, the twin's figure over it and the verdict (the
    goal: at least 30 % below it, ratio <= 0.7)."""
    scored = {name: row for name, row in rows.items() if row["baseline"] is not None}
    if not scored:
        return {"best_baseline": None, "best_baseline_held_out": None, "held_out_over_best": None,
                "verdict_vs_best": None}
    name, row = min(scored.items(), key=lambda item: item[1]["baseline"])
    return {"best_baseline": name, "best_baseline_held_out": row["baseline"],
            "held_out_over_best": row["twin"] / row["baseline"] if row["baseline"] > 0 else None,
            "verdict_vs_best": row["verdict"]}


def write_rows(path: Path, rows: list, order: list) -> None:
    """The table, keeping the rows of other pairs from an earlier run (--only; columns it lacks left empty)."""
    from bench.results_io import write_records

    if path.is_file():
        done = {r["pair"] for r in rows}
        with open(path, newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if r["pair"] not in done] + rows
        rows.sort(key=lambda r: order.index(r["pair"]) if r["pair"] in order else len(order))
        keys = list(dict.fromkeys(k for r in rows for k in r))
        rows = [{k: r.get(k, "") for k in keys} for r in rows]
    write_records(path, rows)
    print(f"wrote {path}")


def held_out_score(result) -> dict:
    """The held-out score of a calibration: per trained block (``trained`` in ``metrics["blocks"]``; a calibration
    without per-block metrics: the front transmission) the log₁₀ RMS of the final simulation on the incidences
    above the training limit, with its standard error (:func:`weave_sim.twin.scores.set_stderr`); the score is
    their RMS over the blocks (equal weight per block, as the objective has), its standard error propagated
    (d score / d ρ_b = ρ_b / (B score)). Returns ``score``, ``stderr``, ``blocks`` (block -> (ρ, SE))."""
    import math

    from fit.objective import ObjectiveOptions
    from weave_sim.twin.objective import value_key
    from weave_sim.twin.scores import set_stderr, side_metrics

    m, prediction = result.measurement, result.final["prediction"]
    blocks = result.metrics.get("blocks") or {}
    names = [b for b, figures in blocks.items() if (figures or {}).get("trained")] or ["front T"]
    held = m.incidence_deg > result.settings.train_max_deg + 1e-9
    found = {}
    for block in names:
        key = value_key(block)
        side = m.side(key)
        if side is None or key not in prediction:
            continue
        points = side.points_of(held.nonzero()[0])
        rho = side_metrics(prediction[key], side, points, ObjectiveOptions()).get("log10_rms")
        if rho is not None:
            found[block] = (rho, set_stderr(prediction[key], side, points) or 0.0)
    if not found:
        return {"score": None, "stderr": None, "blocks": {}}
    rhos = [r for r, _ in found.values()]
    score = math.sqrt(sum(r * r for r in rhos) / len(rhos))
    stderr = (math.sqrt(sum((r * e) ** 2 for r, e in found.values())) / (len(rhos) * score)) if score > 0 else 0.0
    return {"score": score, "stderr": stderr, "blocks": found}


def choose(scores: dict) -> tuple[str, str]:
    """The free set the cross-validation picks from ``scores`` (candidate -> {score, stderr}, smallest set first):
    the smallest, replaced by a larger one whose score is lower by more than :data:`CV_STDERRS` standard errors of
    the difference; (name, why) in one line."""
    names = [n for n in scores if scores[n]["score"] is not None]
    if not names:
        return None, "no candidate has a held-out score"
    chosen, why = names[0], "the smallest set"
    for name in names[1:]:
        a, b = scores[chosen], scores[name]
        margin = CV_STDERRS * (a["stderr"] ** 2 + b["stderr"] ** 2) ** 0.5
        gain = a["score"] - b["score"]
        if gain > margin:
            why = (f"held out {b['score']:.3f}, {gain:.3f} below {chosen} ({a['score']:.3f}), more than "
                   f"{CV_STDERRS:g} SE of the difference ({margin:.3f})")
            chosen = name
        else:
            change = f"{gain:.3f} lower" if gain > 0 else f"{-gain:.3f} higher"
            why += f"; {name} not kept ({change} held out, within {CV_STDERRS:g} SE of the difference, {margin:.3f})"
    return chosen, why


def cross_validate(name: str, measured: str, draft: str, budget: dict = CLASS_BUDGET) -> list:
    """Calibrate ``draft`` to ``measured`` with each of :data:`CANDIDATES` under ``budget``; the table's rows (one per
    candidate, the chosen one flagged) and a line saying which set wins and why."""
    from weave_sim.twin import calibrate as calibration

    settings = dataclasses.replace(calibration.CalibrationSettings(), **budget)
    scores, rows = {}, []
    for candidate, free in CANDIDATES.items():
        t0 = time.perf_counter()
        result = calibration.calibrate(DATA / measured, REPO / "wif_samples" / draft, free=free, settings=settings)
        scored = held_out_score(result)
        scores[candidate] = scored
        rows.append({"pair": name, "candidate": candidate, "free": ",".join(free), "parameters": len(free),
                     "held_out_score": scored["score"], "held_out_stderr": scored["stderr"],
                     "blocks": ";".join(f"{b} {r:.4f}+-{e:.4f}" for b, (r, e) in scored["blocks"].items()),
                     "train_log10_rms": (result.metrics.get("train") or {}).get("log10_rms"),
                     "evaluations": len(result.trace), "seconds": round(time.perf_counter() - t0, 1),
                     "stopped": result.stopped})
        print(f"{name} {candidate}: held out {scored['score']} +- {scored['stderr']} ({len(free)} free)", flush=True)
    chosen, why = choose(scores)
    from bench.results_io import stamp

    for row in rows:
        row.update(chosen=row["candidate"] == chosen, why=why if row["candidate"] == chosen else "")
        row.update(stamp(row))  # per row: --only keeps the other file's rows, with their own date
    print(f"{name}: the cross-validation picks {chosen!r}: {why}", flush=True)
    return rows


def main(argv=None) -> int:
    sys.path.insert(0, str(REPO))
    from weave_sim.twin.calibrate import CalibrationSettings

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(PAIRS) + sorted(EXPERIMENTS))
    parser.add_argument("--classes", action="store_true", help="every weave class against each file")
    parser.add_argument("--cross-validate", action="store_true",
                        help="each candidate free set (CANDIDATES) on each file, scored on the held-out incidences")
    parser.add_argument("--max-seconds", type=float, default=CalibrationSettings().max_seconds,
                        help="search time limit of the file's own pair (the classes run on CLASS_BUDGET)")
    parser.add_argument("--free", default=",".join(FREE), help=f"the parameters fitted (default {','.join(FREE)})")
    parser.add_argument("--out", type=Path, default=REPO / "bench" / "results")
    args = parser.parse_args(argv)
    free = tuple(args.free.split(","))
    args.out.mkdir(parents=True, exist_ok=True)
    rows, order = [], []
    if args.cross_validate:
        for name, (measured, draft) in PAIRS.items():
            if not args.only or name == args.only:
                order.append(name)
                rows += cross_validate(name, measured, draft)
        if rows:
            write_rows(args.out / "bench_calibrate_cv.csv", rows, order)
        return 0
    for name, (measured, draft) in PAIRS.items():
        if args.only and name != args.only:
            continue
        if not args.classes:
            order.append(name)
            rows.append(calibrate_pair(name, measured, draft, {"max_seconds": args.max_seconds}, args.out,
                                       f"calibrate_{name}", free))
            continue
        for weave, sample in CLASSES.items():
            order.append(f"{name}_{weave}")
            rows.append(calibrate_pair(f"{name}_{weave}", measured, sample, CLASS_BUDGET, args.out,
                                       f"calibrate_{name}_{weave}", free))
    for name, (measured, draft, budget, extra) in EXPERIMENTS.items():
        if args.only == name:
            order.append(name)
            rows.append(calibrate_pair(name, measured, draft, {"max_seconds": args.max_seconds, **budget}, args.out,
                                       f"calibrate_{name}", free + extra, EXPERIMENT_YARNS.get(name)))
    if rows:
        write_rows(args.out / ("bench_calibrate_classes.csv" if args.classes else "bench_calibrate.csv"), rows,
                   order if args.classes else [*PAIRS, *EXPERIMENTS])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
