"""Tracer throughput and the estimator's figure of merit.

1. **Throughput.** Ray segments per second of the full tracer (next-event estimation
   to the 40 transmission cameras of the OGM-3 preset, all 48 light directions in
   one launch) against raw Mitsuba ``scene.ray_intersect`` on random rays through
   the same tile, in the same run. Goal: at least 50 %.
2. **Figure of merit** 1 / (error² × time) of next-event estimation against bin
   counting (1° aperture cones) at equal settings: same tile, optics, lights,
   cameras. Error: the median relative standard error over the points carrying at
   least 1 % of the peak (reference values: the NEE estimate). Goal: at least 100×.

The tile is ``weave.geometry.build_tile`` of a plain weave (0.3 mm yarns at 0.5 mm
spacing) with fixed yarn optics (σ_t 6/mm, albedo 0.95, g 0.75: this benchmark's own, not
the ``weave.private_settings`` defaults, so its figures do not move with them); lights and
cameras are those of the ``ogm3`` preset (:func:`sim.presets.load_preset`), the error is
:func:`sim.sweep.median_relative_error`. Kernels are compiled by a warm-up launch first;
times exclude compilation.

Usage::

    .venv/bin/python bench/bench_tracer.py [--photons 1024] [--nee-photons 8192] [--bins-photons 524288]
                                           [--variant V] [--csv out/bench_tracer.csv]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

GOAL_THROUGHPUT = 0.5
GOAL_FOM = 100.0


def plain_scene(variant):
    from sim.optics import YarnOptics
    from sim.scene import build_scene
    from sim.variant import set_variant
    from weave.geometry import build_tile

    set_variant(variant)
    plain = np.array([[True, False], [False, True]])
    tile = build_tile(plain, [0.3, 0.3], [0.5, 0.5], [0.3, 0.3], [0.5, 0.5])
    o = YarnOptics(6.0, 0.95, 0.75)
    return tile, build_scene(tile, {"warp": o, "weft": o})


def raw_intersect_rate(scene, tile, n_rays: int, seed: int = 1) -> float:
    """Rays per second of ``scene.ray_intersect`` (full surface interaction) on random rays in the tile."""
    import drjit as dr
    import mitsuba as mi

    rates = []
    for k in range(3):  # first round compiles
        rng = mi.PCG32(n_rays, dr.opaque(mi.UInt64, seed + k))
        lx, ly = tile.period
        z0, z1 = tile.z_range
        o = mi.Point3f(rng.next_float32() * lx, rng.next_float32() * ly, z0 + rng.next_float32() * (z1 - z0))
        d = mi.warp.square_to_uniform_sphere(mi.Point2f(rng.next_float32(), rng.next_float32()))
        dr.eval(o, d)
        dr.sync_thread()
        start = time.perf_counter()
        si = scene.mi_scene.ray_intersect(mi.Ray3f(o, d))
        hits = dr.count(si.is_valid())
        dr.eval(hits)
        dr.sync_thread()
        rates.append(n_rays / (time.perf_counter() - start))
    return float(np.median(rates[1:]))


def run(photons: int, nee_photons: int, bins_photons: int, variant: str | None) -> list[dict]:
    import mitsuba as mi

    from bench.results_io import machine as machine_name
    from sim.presets import load_preset
    from sim.sweep import SIGNAL_FRACTION, median_relative_error
    from sim.tracer import trace

    tile, scene = plain_scene(variant)
    ogm3 = load_preset("ogm3")
    lights, cams = ogm3.light_dirs, ogm3.camera_dirs("T")
    rows = []
    machine = f"{machine_name()}, {mi.variant()}"

    # ---- 1. throughput
    trace(scene, lights[:2], cams, 64, seed=99)  # compile
    t = trace(scene, lights, cams, photons, seed=1)
    tracer_rate = t.segments / t.seconds
    raw_rate = raw_intersect_rate(scene, tile, 2_000_000)
    rows.append(dict(benchmark="throughput", measure="ray segments per second", value=tracer_rate,
                     baseline="raw mitsuba scene.ray_intersect, random rays in the tile", baseline_value=raw_rate,
                     ratio=tracer_rate / raw_rate, goal=GOAL_THROUGHPUT,
                     settings=f"{len(lights)} lights x {len(cams)} cameras, {photons} photons/light, "
                              f"{t.segments / (photons * len(lights)):.0f} segments/photon, {t.seconds:.2f} s",
                     machine=machine))

    # ---- 2. figure of merit, NEE vs bin counting, equal settings (the lights of azimuth 0)
    sub = lights[::len(ogm3.light_azimuth_deg)]  # azimuth 0 at every light elevation
    trace(scene, sub, cams, 64, seed=98, estimator="bins")  # compile
    nee = trace(scene, sub, cams, nee_photons, seed=2)
    bins = trace(scene, sub, cams, bins_photons, seed=3, estimator="bins", aperture_half_angle_deg=1.0)
    err_nee = median_relative_error(nee.f_scattered, nee.f_stderr)
    err_bins = median_relative_error(nee.f_scattered, bins.f_stderr)  # against the NEE values, as err_nee
    empty = float(np.mean(bins.f_scattered[nee.f_scattered >= SIGNAL_FRACTION * nee.f_scattered.max()] == 0))
    fom_nee, fom_bins = 1 / (err_nee ** 2 * nee.seconds), 1 / (err_bins ** 2 * bins.seconds)
    rows.append(dict(benchmark="figure of merit", measure="1/(median rel. error^2 x seconds)", value=fom_nee,
                     baseline="bin counting, 1 deg aperture cones", baseline_value=fom_bins, ratio=fom_nee / fom_bins,
                     goal=GOAL_FOM,
                     settings=f"{len(sub)} lights x {len(cams)} cameras; NEE {nee_photons} photons/light: "
                              f"error {err_nee:.4f} in {nee.seconds:.2f} s; bins {bins_photons} photons/light: "
                              f"error {err_bins:.4f} in {bins.seconds:.2f} s ({empty:.0%} of bins empty)",
                     machine=machine))
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--photons", type=int, default=1024, help="photons per light, throughput run (default 1024)")
    p.add_argument("--nee-photons", type=int, default=8192, help="NEE photons per light, figure of merit")
    p.add_argument("--bins-photons", type=int, default=524_288, help="bin-counting photons per light")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_mono)")
    p.add_argument("--csv", default=str(REPO / "out" / "bench_tracer.csv"), help="CSV file to write")
    args = p.parse_args(argv)
    rows = run(args.photons, args.nee_photons, args.bins_photons, args.variant)
    for r in rows:
        verdict = "meets" if r["ratio"] >= r["goal"] else "MISSES"
        print(f"{r['benchmark']}: {r['value']:.4g} vs {r['baseline']} {r['baseline_value']:.4g} "
              f"-> {r['ratio']:.3g}x ({verdict} goal {r['goal']}x)\n    {r['settings']} [{r['machine']}]")
    from bench.results_io import write_records

    write_records(args.csv, rows)
    print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
