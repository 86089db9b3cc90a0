"""Parse + geometry time for each sample draft, with a baseline from the same run.

For every draft in ``wif_samples/`` (and the 641-end WeaveIt draft of ``../shared/data``
when present) it times, best of ``--repeat`` runs:

* ``parse``    — ``weave.wif.read_wif`` (bytes -> Draft),
* ``analyse``  — ``weave.analysis.describe`` (repeat, weave class, floats, cover),
* ``geometry`` — ``weave.geometry.tile_from_draft`` at the default tolerance,

and, as the baseline measured in the same run, the time trimesh needs merely to
concatenate and validate (``is_watertight``) a mesh of the same triangle count, so the
ratio says how far from "free" the geometry stage is. Writes a CSV and a bar chart.

Usage::

    .venv/bin/python bench/bench_parse_geometry.py [--out bench/results] [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def best_time(fn, repeat: int):
    """(best wall time in s, last result) of ``repeat`` calls of ``fn``."""
    best, result = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def drafts() -> list:
    paths = sorted((REPO / "wif_samples").glob("*.wif"))
    big = REPO.parent / "shared" / "data" / "wif" / "weaveit_multibyte_multitreadled_crlf.wif"
    return paths + ([big] if big.is_file() else [])


def main(argv=None) -> int:
    import trimesh

    from bench.results_io import write_records
    from weave.analysis import describe
    from weave.geometry import tile_from_draft
    from weave.wif import read_wif

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "bench" / "results")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)

    rows = []
    print(f"{'draft':<44} {'ends':>5} {'repeat':>7} {'parse ms':>9} {'analyse ms':>10} {'geometry ms':>11} "
          f"{'triangles':>10} {'baseline ms':>11} {'ratio':>6}")
    for path in drafts():
        t_parse, draft = best_time(lambda: read_wif(path), args.repeat)
        t_desc, info = best_time(lambda: describe(draft), args.repeat)
        t_geom, tile = best_time(lambda: tile_from_draft(draft), args.repeat)
        meshes = [y.mesh for y in tile.yarns]
        t_base, _ = best_time(lambda: trimesh.util.concatenate(meshes).is_watertight, args.repeat)
        row = {"draft": path.name, "ends": draft.ends, "picks": draft.picks,
               "repeat": f"{info['repeat'][0]}x{info['repeat'][1]}", "parse_s": t_parse, "analyse_s": t_desc,
               "geometry_s": t_geom, "triangles": tile.triangle_count, "baseline_s": t_base}
        rows.append(row)
        print(f"{path.name:<44} {draft.ends:>5} {row['repeat']:>7} {1e3 * t_parse:>9.1f} {1e3 * t_desc:>10.1f} "
              f"{1e3 * t_geom:>11.1f} {tile.triangle_count:>10} {1e3 * t_base:>11.1f} {t_geom / t_base:>6.1f}")

    write_records(args.out / "bench_parse_geometry.csv", rows)
    plot(rows, args.out / "bench_parse_geometry.png")
    print(f"wrote {args.out / 'bench_parse_geometry.csv'} and .png")
    return 0


def plot(rows, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["draft"].removesuffix(".wif") for r in rows]
    y = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(8, 0.4 * len(rows) + 1.5))
    left = np.zeros(len(rows))
    for key, label in (("parse_s", "parse"), ("analyse_s", "analyse"), ("geometry_s", "geometry")):
        widths = np.array([1e3 * r[key] for r in rows])
        ax.barh(y, widths, left=left, label=label)
        left += widths
    ax.scatter([1e3 * r["baseline_s"] for r in rows], y, marker="|", s=200, color="k",
               label="baseline: trimesh concatenate + watertight check", zorder=3)
    ax.set_yticks(y, names)
    ax.set_xscale("log")
    ax.set_xlabel("time, ms (best of runs)")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("weave-sim: parse + geometry per draft")
    fig.tight_layout()
    fig.savefig(png, dpi=120)


if __name__ == "__main__":
    sys.exit(main())
