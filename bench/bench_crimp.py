"""The cost of fibre axes that follow the crimp: crimped against fixed-axis SGGX yarns at equal walks.

With ``fibre_crimp="on"`` (:class:`sim.optics.YarnOptics`) σ_t(ω, x) varies along a segment, and the
tracer pays for it: flights by delta tracking (null collisions, each one more ray segment),
shadow rays by ratio tracking, the exact T_b by a midpoint quadrature (:mod:`sim.tracer`,
:mod:`sim.shadow`). This benchmark traces the same crimped 2/2 twill tile (0.3 mm yarns at 0.5 mm,
:func:`weave.geometry.build_tile`; SGGX yarns of σ_t 6/mm, albedo 0.95, r 0.3, no twist: this
benchmark's own optics) with both settings, the ``ogm3`` preset's lights and transmission cameras,
shared lights, the same walks; kernels are compiled by a warm-up launch first and the times exclude
compilation. Per setting a row: seconds, µs per walk, ray segments per walk, the median relative
error (:func:`sim.sweep.median_relative_error`), the figure of merit 1 / (error² × seconds), and the
exact T_b's seconds; ``ratio`` is crimped over fixed (cost, or the figure of merit's inverse).

Usage::

    .venv/bin/python bench/bench_crimp.py [--walks 4096] [--variant V] [--csv bench/results/bench_crimp.csv]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def twill_scenes(variant):
    """The crimped 2/2 twill tile's scenes with fixed-axis and crimped SGGX yarns."""
    from sim.optics import YarnOptics
    from sim.scene import build_scene
    from sim.variant import set_variant
    from weave.geometry import build_tile

    set_variant(variant)
    twill = np.array([[(i + j) % 4 < 2 for i in range(4)] for j in range(4)])
    tile = build_tile(twill, [0.3] * 4, [0.5] * 4, [0.3] * 4, [0.5] * 4)
    scenes = {}
    for crimp in ("off", "on"):
        o = YarnOptics(6.0, 0.95, 0.0, "sggx", 0.3, 0.0, crimp)
        scenes[crimp] = build_scene(tile, {"warp": o, "weft": o})
    return scenes


def run(walks: int, variant: str | None) -> list[dict]:
    import mitsuba as mi

    from bench.results_io import machine as machine_name
    from sim.ballistic import ballistic_transmittance
    from sim.presets import load_preset
    from sim.sweep import median_relative_error
    from sim.tracer import trace

    scenes = twill_scenes(variant)
    ogm3 = load_preset("ogm3")
    lights, cams = ogm3.light_dirs, ogm3.camera_dirs("T")
    machine = f"{machine_name()}, {mi.variant()}"
    found = {}
    for crimp, scene in scenes.items():
        trace(scene, lights, cams, 64, seed=99, lights="shared")  # compile
        ballistic_transmittance(scene, lights[:2], rays_per_light=64)
        t = trace(scene, lights, cams, walks, seed=1, lights="shared")
        start = time.perf_counter()
        ballistic_transmittance(scene, lights)
        t_b_seconds = time.perf_counter() - start
        error = median_relative_error(t.f_scattered, t.f_stderr)
        found[crimp] = dict(seconds=t.seconds, us_per_walk=1e6 * t.seconds / walks, segments_per_walk=t.segments / walks,
                            error=error, fom=1.0 / (error ** 2 * t.seconds), t_b_seconds=t_b_seconds)
    rows = []
    for crimp in ("off", "on"):
        f = found[crimp]
        rows.append(dict(fibre_crimp=crimp, walks=walks, lights=len(lights), cameras=len(cams), **f,
                         cost_ratio=f["seconds"] / found["off"]["seconds"],
                         fom_ratio=found["off"]["fom"] / f["fom"], machine=machine))
    return rows


def line(r: dict) -> str:
    """One row of :func:`run` as a line of text."""
    return (f"crimp {r['fibre_crimp']}: {r['seconds']:.2f} s, {r['us_per_walk']:.0f} us/walk, "
            f"{r['segments_per_walk']:.0f} segments/walk, error {r['error']:.4f}, T_b {r['t_b_seconds']:.2f} s; "
            f"cost x{r['cost_ratio']:.2f}, 1/FOM x{r['fom_ratio']:.2f} [{r['machine']}]")


def main(argv=None) -> int:
    from bench.results_io import write_records  # before the work: its stamp's load starts here

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--walks", type=int, default=4096, help="shared walks per setting (default 4096)")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_mono)")
    p.add_argument("--csv", default=str(REPO / "out" / "bench_crimp.csv"), help="CSV file to write")
    args = p.parse_args(argv)
    rows = run(args.walks, args.variant)
    print("\n".join(map(line, rows)))
    print(f"wrote {write_records(args.csv, rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
