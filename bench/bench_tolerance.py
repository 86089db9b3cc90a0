"""The tessellation tolerance against its effect on the sweep: how coarse may the yarn meshes be?

For each fabric, tiles are built at tolerances ``f × the thinnest yarn's thickness`` for a
ladder of fractions f (each the double of the one before), every one traced with the same
batch seeds (common random numbers: the difference between two neighbouring tolerances is
measured far more precisely than either sweep). For each neighbouring pair (f, f/2) the
benchmark reports, over the points that steer the error control (at least 1 % of the peak):

* ``shift_rms``: the root-mean-square systematic difference of the OGM-3 transmission
  sweep (scattered part plus the instrument's ballistic peak) between the two
  tolerances, in units of the standard error the sweep has at ``--rel-error``
  (default 0.02, the strictest sweep goal), corrected for the Monte Carlo noise of the
  difference itself: ``sqrt(max(0, mean((d² - s_d²) / sigma²)))``;
* its noise floor (what ``shift_rms`` would scatter by with no shift at all);
* the mean relative difference (a shift of the whole sweep), T_b's difference, triangles.

The rule is met where ``shift_rms`` < 1/3: halving the tolerance moves the sweep by less
than a third of its standard error. The coarsest fraction that meets it on every fabric is
what :data:`weave.geometry.DEFAULT_TOLERANCE_FRACTION` should be. (What made the first
measurements fail even at 1 % was not the meshes' resolution but two biases that followed the
tolerance: inscribed polygons, about 1.2 % less yarn area per 1 % of tolerance, fixed by
area-preserving rings, :func:`weave.mesh.ring_scale`; and a clearance between warp and
weft equal to the tolerance, which lowered the crimp as the tolerance was halved, now
:data:`weave.geometry.CLEARANCE_FRACTION` of the yarn whatever the tolerance.)

Common random numbers make the difference far more precise than either sweep, but its
noise-corrected mean square is biased upwards with few batches: rerun with ``--seed`` and
more ``--batches`` near the threshold (on one dense real draft 4 batches gave 0.58, 8
batches 0.34-0.35 on two seeds).

Usage::

    .venv/bin/python bench/bench_tolerance.py [FABRIC.wif ...] [--fractions 0.01,0.02,0.04,0.08]
        [--batches 16] [--photons 1024] [--csv bench/results/bench_tolerance.csv]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

DEFAULT_FABRICS = ("wif_samples/plain.wif", "wif_samples/twill_2x2.wif", "wif_samples/satin_5.wif")
RULE = 1.0 / 3.0


def ladder(fabric: Path, fractions, batches: int, photons: int, rel_error: float, seed: int = 0) -> list[dict]:
    """The rows of one fabric: one per neighbouring pair of tolerance fractions."""
    from sim.instrument import Instrument
    from sim.optics import optics_from_settings
    from sim.presets import load_preset
    from sim.scene import build_scene
    from sim.sweep import SIGNAL_FRACTION, batch_seed
    from sim.ballistic import ballistic_transmittance
    from sim.tracer import trace
    from sim.variant import set_variant
    from weave.geometry import build_tile, draft_tile_inputs
    from weave.private_settings import settings
    from weave.wif import read_wif

    set_variant()
    draft = read_wif(fabric)
    repeat, options = draft_tile_inputs(draft)
    thinnest = float(min(np.min(repeat.warp_thickness_mm), np.min(repeat.weft_thickness_mm)))
    optics = optics_from_settings(settings(draft))
    preset = load_preset("ogm3")
    lights, cams = preset.light_dirs, preset.camera_dirs("T")
    instrument = Instrument()
    runs = []
    for f in sorted(fractions):
        t0 = time.perf_counter()
        tile = build_tile(*repeat, dataclasses.replace(options, tolerance_mm=f * thinnest))
        scene = build_scene(tile, optics)
        t_b = ballistic_transmittance(scene, lights)
        peak = instrument.ballistic_peak(t_b, lights, cams)
        totals = np.array([trace(scene, lights, cams, photons, seed=batch_seed(seed, b)).f_scattered + peak
                           for b in range(batches)])
        runs.append(dict(fraction=f, triangles=tile.triangle_count, t_b=t_b, totals=totals,
                         seconds=time.perf_counter() - t0))
        print(f"  {fabric.name}: tolerance {f:g} x {thinnest:g} mm: {tile.triangle_count} triangles, "
              f"{runs[-1]['seconds']:.1f} s", flush=True)

    # The sweep's standard error at rel_error: the finest run's per-point batch spread, scaled so
    # that its median relative error over the steering points equals rel_error
    finest = runs[0]["totals"]
    mean = finest.mean(axis=0)
    keep = mean >= SIGNAL_FRACTION * mean.max()
    spread = finest.std(axis=0, ddof=1) / np.sqrt(batches)
    sigma = spread * (rel_error / np.median(spread[keep] / mean[keep]))
    rows = []
    for fine, coarse in zip(runs[:-1], runs[1:]):
        d = coarse["totals"] - fine["totals"]  # per batch, common random numbers
        d_mean = d.mean(axis=0)[keep]
        d_err = d.std(axis=0, ddof=1)[keep] / np.sqrt(batches)
        s = sigma[keep]
        ms = np.mean((d_mean ** 2 - d_err ** 2) / s ** 2)
        noise = np.sqrt(2.0 * np.mean((d_err / s) ** 4) / keep.sum())  # spread of ms with no shift
        rows.append(dict(
            fabric=fabric.name, fraction=coarse["fraction"], halved=fine["fraction"],
            tolerance_mm=coarse["fraction"] * thinnest, triangles=coarse["triangles"],
            triangles_halved=fine["triangles"],
            shift_rms=float(np.sqrt(max(ms, 0.0))), shift_ms=float(ms), ms_noise=float(noise),
            noise_over_sigma=float(np.median(d_err / s)),
            mean_rel_shift=float(np.mean(d_mean) / np.mean(mean[keep])),
            t_b_shift=float(np.max(np.abs(coarse["t_b"] - fine["t_b"]))),
            meets=bool(np.sqrt(max(ms, 0.0)) < RULE), rel_error=rel_error, batches=batches, seed=seed,
            photons_per_batch=photons, load=os.getloadavg()[0]))
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("fabrics", nargs="*", type=Path, default=[REPO / f for f in DEFAULT_FABRICS])
    p.add_argument("--fractions", default="0.01,0.02,0.04,0.08",
                   help="tolerances as fractions of the thinnest yarn (default 0.01,0.02,0.04,0.08)")
    p.add_argument("--batches", type=int, default=16)
    p.add_argument("--photons", type=int, default=1024, help="photons per light direction per batch")
    p.add_argument("--rel-error", type=float, default=0.02, help="the sweep error the shift is compared with")
    p.add_argument("--seed", type=int, default=0, help="base seed of the batches (rerun with another to see the spread)")
    p.add_argument("--csv", type=Path, default=REPO / "bench" / "results" / "bench_tolerance.csv")
    args = p.parse_args(argv)
    fractions = [float(v) for v in args.fractions.split(",")]
    rows = []
    for fabric in args.fabrics:
        rows += ladder(fabric, fractions, args.batches, args.photons, args.rel_error, args.seed)
    for r in rows:
        print(f"{r['fabric']}: tolerance {r['fraction']:g} vs {r['halved']:g}: shift {r['shift_rms']:.3f} sigma "
              f"(ms {r['shift_ms']:+.4f} +- {r['ms_noise']:.4f}), whole sweep {r['mean_rel_shift']:+.4f}, "
              f"T_b {r['t_b_shift']:.1e}, {r['triangles']} vs {r['triangles_halved']} triangles -> "
              f"{'meets' if r['meets'] else 'MISSES'} < 1/3")
    from bench.results_io import write_records

    write_records(args.csv, rows, float_format=".6g")
    print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
