"""The catalogue engine: fabrics per hour with 1 and 2 Dask workers, and its overhead.

Builds the same catalogue three times, each into a fresh site (nothing from a store):

* **one process**: every stage of every fabric run one after the other in this process by
  :func:`weave_sim.catalogue.engine.execute_stage` (the tasks' own code, without Dask) — the baseline;
* **1 worker**: :func:`weave_sim.catalogue.build_catalogue` on a LocalCluster of one worker process;
* **2 workers**: the same with two.

The overhead of the engine is (1 worker − one process) / one process (goal <= 10 %):
the cluster's start, task shipping, a fresh worker's imports and kernel loads, and the site's
pages (which the baseline also writes). Prints each figure and writes
``bench/results/bench_catalogue.csv`` and ``bench_catalogue.png``.

With ``--goal`` it measures the catalogue goal instead: every draft in ``wif_samples/`` (white and
coloured), at the catalogue's default settings (:class:`weave_sim.catalogue.Settings`: its error, frames,
resolution and samples per pixel) but ``region="all"`` (``--region all``: the sampler of two weaves, whose
whole repeat is over the memory budget, as one entry per region; a draft of one weave as it stands) on the
default LocalCluster, in at most :data:`GOAL_SECONDS`; it prints
the time, each stage's seconds summed over the fabrics and the load, and writes
``bench/results/bench_catalogue_goal.csv`` (a row per run, kept beside the earlier ones).

Usage::

    .venv/bin/python bench/bench_catalogue.py [--fabrics wif_samples/plain.wif ...] [--frames 6]
    .venv/bin/python bench/bench_catalogue.py --goal
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_FABRICS = ("plain.wif", "twill_2x2.wif", "basket_2x2.wif", "satin_5.wif")
#: The catalogue goal: every sample at the default settings in this many seconds or less ...
GOAL_SECONDS = 1200.0
#: ... each draft region by region (the samples include a sampler of two weaves).
GOAL_REGION = "all"


def stage_seconds(entries) -> dict:
    """Seconds spent inside each stage, summed over the fabrics."""
    from weave_sim.catalogue.stages import STAGES

    return {s: sum(e.results[s].get("seconds", 0.0) for e in entries if s in e.results) for s in STAGES}


def in_one_process(fabrics, site: Path, settings) -> tuple:
    """(seconds, stage seconds) to run every stage of ``fabrics`` in this process, then write the site."""
    from weave_sim.catalogue.engine import CatalogueResult, execute_stage, plan
    from weave_sim.catalogue.site import write_site
    from weave_sim.catalogue.stages import NEEDS, STAGES
    from weave_sim.catalogue.store import STORE, Store

    t0 = time.perf_counter()
    settings = settings.resolved()
    store = Store(site / STORE)
    store.root.mkdir(parents=True)
    entries = plan(fabrics, settings)
    for entry in entries:
        for stage in STAGES:
            needed = [entry.results[n] for n in NEEDS[stage]]
            entry.results[stage] = execute_stage(stage, str(entry.path), str(store.root), entry.addresses[stage],
                                                 settings, *needed)
    pairs = [(e.slug, s) for e in entries for s in STAGES]
    write_site(CatalogueResult(site=site, fabrics=entries, computed=pairs, cached=[],
                               seconds=time.perf_counter() - t0), store, settings)
    assert not any(e.failure for e in entries), [e.failure for e in entries]
    return time.perf_counter() - t0, stage_seconds(entries)


def on_dask(fabrics, site: Path, settings, workers: int) -> tuple:
    from weave_sim.catalogue import build_catalogue

    t0 = time.perf_counter()
    result = build_catalogue(fabrics, site, settings=settings, workers=workers, progress=False)
    assert result.exit_status() == 0, [f.failure for f in result.failed]
    return time.perf_counter() - t0, stage_seconds(result.fabrics)


def chart(rows: list, path: Path, load: tuple) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 2.6))
    names = [r["engine"] for r in rows]
    seconds = [r["seconds"] for r in rows]
    ax.barh(names, seconds, color=["0.6", "tab:blue", "tab:green"][:len(rows)])
    for i, r in enumerate(rows):
        ax.text(r["seconds"], i, f"  {r['seconds']:.0f} s, {r['fabrics_per_hour']:.0f} fabrics/h", va="center",
                fontsize=8)
    ax.set_xlim(0, max(seconds) * 1.45)
    ax.invert_yaxis()
    ax.set_xlabel(f"seconds for {rows[0]['fabrics']} fabrics, every stage (load average {load[0]:.1f}-{load[1]:.1f})")
    ax.set_title(f"weave-sim catalogue: engine overhead {rows[1]['overhead']:+.1%} (1 worker against one process)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def goal(out: Path) -> int:
    """The catalogue goal (module docstring): every sample, default settings, default cluster; a CSV row."""
    from bench.results_io import LOAD_AT_START, earlier_rows, load_average, machine, stamp, write_rows
    from weave_sim.catalogue import Settings
    from weave_sim.catalogue.stages import STAGES

    fabrics = sorted((REPO / "wif_samples").glob("*.wif"))
    with tempfile.TemporaryDirectory() as tmp:
        seconds, stages = on_dask(fabrics, Path(tmp) / "site", Settings(region=GOAL_REGION), None)
    met = "yes" if seconds <= GOAL_SECONDS else "no"
    load = f"{LOAD_AT_START:.1f}-{load_average():.1f}"
    print(f"catalogue of {len(fabrics)} samples at the default settings, --region {GOAL_REGION}: {seconds:.0f} s "
          f"(goal <= {GOAL_SECONDS:.0f} s: {met}; load {load}); inside the stages: "
          + ", ".join(f"{k} {v:.0f}" for k, v in stages.items()), flush=True)
    path = out / "bench_catalogue_goal.csv"
    header = ["fabrics", "region", "seconds", "goal_s", "met", *(f"{k}_s" for k in STAGES), "load", "machine",
              "date"]
    row = [len(fabrics), GOAL_REGION, seconds, GOAL_SECONDS, met, *(stages[k] for k in STAGES), load, machine(),
           stamp()["date"]]
    write_rows(path, header, [*earlier_rows(path, header), row], float_format=".4g")
    print(f"wrote {path}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fabrics", nargs="*", type=Path,
                   default=[REPO / "wif_samples" / n for n in DEFAULT_FABRICS])
    p.add_argument("--frames", type=int, default=6)
    p.add_argument("--rel-error", type=float, default=0.03)
    p.add_argument("--out", type=Path, default=REPO / "bench" / "results")
    p.add_argument("--goal", action="store_true",
                   help=f"every sample at the default settings, against the goal of {GOAL_SECONDS:.0f} s")
    args = p.parse_args(argv)
    sys.path.insert(0, str(REPO))
    if args.goal:
        args.out.mkdir(parents=True, exist_ok=True)
        return goal(args.out)
    from bench.results_io import machine, write_rows
    from weave_sim.catalogue import Settings

    settings = Settings(rel_error=args.rel_error, frames=args.frames)
    n = len(args.fabrics)
    rows, loads = [], [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as tmp:
        runs = (("one process", lambda site: in_one_process(args.fabrics, site, settings)),
                ("1 worker", lambda site: on_dask(args.fabrics, site, settings, 1)),
                ("2 workers", lambda site: on_dask(args.fabrics, site, settings, 2)))
        for name, run in runs:
            seconds, stages = run(Path(tmp) / name.replace(" ", "_"))
            loads.append(os.getloadavg()[0])
            rows.append({"engine": name, "fabrics": n, "seconds": seconds, "fabrics_per_hour": 3600.0 * n / seconds,
                         **{f"{k}_s": v for k, v in stages.items()}})
            print(f"{name}: {n} fabrics in {seconds:.1f} s = {3600.0 * n / seconds:.0f} fabrics/h "
                  f"(load {loads[-1]:.1f}); inside the stages: "
                  + ", ".join(f"{k} {v:.1f}" for k, v in stages.items()), flush=True)
    base = rows[0]["seconds"]
    for r in rows:
        r["overhead"] = r["seconds"] / base - 1.0
    print(f"engine overhead (1 worker against one process): {rows[1]['overhead']:+.1%} (goal <= +10 %); "
          f"2 workers: {rows[2]['seconds'] / rows[1]['seconds']:.2f}× the time of 1")
    args.out.mkdir(parents=True, exist_ok=True)
    from weave_sim.catalogue.stages import STAGES

    header = ["engine", "fabrics", "seconds", "fabrics_per_hour", "overhead", *(f"{k}_s" for k in STAGES)]
    write_rows(args.out / "bench_catalogue.csv", [*header, "frames", "rel_error", "load", "machine"],
               ([r[k] for k in header] + [args.frames, args.rel_error, f"{min(loads):.1f}-{max(loads):.1f}",
                                          machine()] for r in rows), float_format=".4g")
    chart(rows, args.out / "bench_catalogue.png", (min(loads), max(loads)))
    print(f"wrote {args.out / 'bench_catalogue.csv'} and .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
