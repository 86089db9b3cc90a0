"""Shadow rays per collision: every camera, or a random subset, by figure of merit.

Next-event estimation sends one shadow ray per camera direction at every collision (40 on
the OGM-3 transmission arc). :func:`sim.tracer.trace` can instead send ``nee_cameras = K``
of them past the first ``nee_full_collisions`` collisions, chosen either uniformly
(stratified, weight C/K) or by the unoccluded value ``p(d·ω)/|cos|`` of each camera
(stratified along its cumulative sum, weight V/K: ``"phase"``); both are unbiased. This
benchmark measures, for each setting, on the same tile, lights and cameras, with the
kernels compiled beforehand and the settings interleaved over ``--rounds`` rounds:

* the error: median relative standard error over the points with at least 1 % of the peak
  (:func:`sim.sweep.median_relative_error`), against a reference run of twice the photons;
* the time and the ray segments traced;
* the figure of merit 1 / (error² × seconds), and 1 / (error² × segments), as ratios to
  every-camera NEE in the same round; and the agreement with the reference (mean z, mean
  z², which must stay near 0 and 1: the subsets are unbiased and their error bars honest).

Usage::

    .venv/bin/python bench/bench_nee_subsets.py [FABRIC.wif ...] [--photons 2048] [--rounds 2]
        [--csv bench/results/bench_nee_subsets.csv]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

DEFAULT_FABRICS = ("wif_samples/plain.wif", "wif_samples/twill_2x2.wif",
                   "../shared/data/wif/fw_two_color_single_treadles.wif")
#: (nee_cameras, nee_full_collisions, nee_sampling); the first is the baseline.
SETTINGS = ((None, 0, "phase"), (20, 1, "uniform"), (8, 1, "uniform"), (8, 0, "uniform"), (4, 0, "uniform"),
            (2, 0, "phase"), (4, 0, "phase"), (8, 0, "phase"), (12, 0, "phase"), (8, 1, "phase"))


def measure(fabric: Path, photons: int, rounds: int) -> list[dict]:
    import warnings

    from sim.pipeline import prepare_fabric
    from sim.presets import load_preset
    from sim.sweep import median_relative_error
    from sim.tracer import trace

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the defaults of real drafts: said elsewhere
        fab = prepare_fabric(fabric)
    preset = load_preset("ogm3")
    lights, cams = preset.light_dirs, preset.camera_dirs("T")

    def run(setting, n, seed):
        k, full, how = setting
        return trace(fab.scene, lights, cams, n, seed=seed, nee_cameras=k, nee_full_collisions=full,
                     nee_sampling=how)

    ref = run(SETTINGS[0], 2 * photons, 1000)
    for s in SETTINGS:
        run(s, 64, 999)  # compile
    figures = {s: [] for s in SETTINGS}
    loads = []
    for r in range(rounds):
        loads.append(os.getloadavg()[0])
        for s in SETTINGS:
            t = run(s, photons, 1 + r)
            err = median_relative_error(ref.f_scattered, t.f_stderr)
            z = (t.f_scattered - ref.f_scattered) / np.hypot(t.f_stderr, ref.f_stderr)
            figures[s].append((err, t.seconds, t.segments, float(np.mean(z)), float(np.mean(z * z))))
    base = np.array(figures[SETTINGS[0]])
    rows = []
    for s in SETTINGS:
        f = np.array(figures[s])
        fom = (base[:, 0] ** 2 * base[:, 1]) / (f[:, 0] ** 2 * f[:, 1])
        fom_seg = (base[:, 0] ** 2 * base[:, 2]) / (f[:, 0] ** 2 * f[:, 2])
        rows.append(dict(fabric=fabric.name, nee_cameras=s[0] or len(cams), nee_full_collisions=s[1],
                         nee_sampling=s[2] if s[0] else "all", photons=photons, rounds=rounds,
                         rel_error=float(f[:, 0].mean()), seconds_min=float(f[:, 1].min()),
                         seconds_max=float(f[:, 1].max()),
                         segments_per_photon=float(f[:, 2].mean() / photons / len(lights)),
                         fom_ratio_min=float(fom.min()), fom_ratio_max=float(fom.max()),
                         fom_segments_ratio=float(fom_seg.mean()), mean_z=float(f[:, 3].mean()),
                         mean_z2=float(f[:, 4].mean()), load_min=min(loads), load_max=max(loads)))
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("fabrics", nargs="*", type=Path, default=[REPO / f for f in DEFAULT_FABRICS])
    p.add_argument("--photons", type=int, default=2048, help="photons per light direction per run")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--csv", type=Path, default=REPO / "bench" / "results" / "bench_nee_subsets.csv")
    args = p.parse_args(argv)
    from bench.results_io import write_records
    from sim.variant import set_variant

    set_variant()
    rows = []
    for fabric in args.fabrics:
        if not fabric.is_file():
            print(f"skipped {fabric}: not found")
            continue
        part = measure(fabric, args.photons, args.rounds)
        rows += part
        for r in part:
            print(f"{r['fabric']}: K={r['nee_cameras']} full={r['nee_full_collisions']} {r['nee_sampling']}: "
                  f"error {r['rel_error']:.4f}, {r['seconds_min']:.2f}-{r['seconds_max']:.2f} s, "
                  f"{r['segments_per_photon']:.0f} segments/photon; FOM x{r['fom_ratio_min']:.2f}-"
                  f"{r['fom_ratio_max']:.2f} (segments x{r['fom_segments_ratio']:.2f}); z {r['mean_z']:+.2f}, "
                  f"z² {r['mean_z2']:.2f}; load {r['load_min']:.1f}-{r['load_max']:.1f}", flush=True)
    write_records(args.csv, rows, float_format=".5g")
    print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
