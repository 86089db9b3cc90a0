"""Calibrate drafts to the measured fabrics in ``../shared/data/bsdf`` (issue 9): figures against the goals.

For each (measured file, draft) pair, :func:`twin.calibrate.calibrate` with its default
settings (a 600 s search limit) and every parameter free, the fill included (dense screens are
less open than the default 85 % fill allows): log₁₀ RMS on the training incidences (<= 30°) and
the held-out ones (<= 50°), hemispherical T per incidence against the measurement, the
reflection predicted from the transmission-trained microstructure, time, evaluations and the
stopping reason, with the machine's load. Writes per pair ``bench/results/calibrate_<name>.wif``
/ ``.json`` (the report without its point-by-point table) / ``.png`` and the table
``bench/results/bench_calibrate.csv``.

Goals (issue 9): log₁₀ RMS <= 0.20 (training) and <= 0.25 (held out), hemispherical T within
10 % at every incidence <= 50°, <= 10 minutes on the 2-core machine. For reference the
macroscopic two-lobe fit reaches 0.200 on the Mecho file with four parameters.

Draft choices: the Mecho 6216 shade and the Satiné 5500 screen are both roller-shade screens of
flat, dense yarns; Satiné is woven as a basket (2 × 2), so ``basket_2x2.wif``; for Mecho the plain
weave (``plain.wif``), the simplest weave with its near-symmetric transmission.

Usage::

    .venv/bin/python bench/bench_calibrate.py [--only mecho|satine] [--max-seconds 600] [--out bench/results]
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
DATA = REPO.parent / "shared" / "data" / "bsdf"
PAIRS = {"mecho": ("mecho_6216_measured_klems_aniso_high.xml", "plain.wif"),
         "satine": ("cgdb_2011-SA1_Satine5500_5pct_WhitePearl.xml", "basket_2x2.wif")}
FREE = ("cover_warp", "cover_weft", "sigma_t", "albedo", "g", "fill")


def main(argv=None) -> int:
    sys.path.insert(0, str(REPO))
    from twin.calibrate import CalibrationSettings, calibrate
    from twin.calibration_plot import plot_calibration
    from weave.wif_writer import save_wif

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(PAIRS))
    parser.add_argument("--max-seconds", type=float, default=CalibrationSettings().max_seconds)
    parser.add_argument("--out", type=Path, default=REPO / "bench" / "results")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, (measured, draft) in PAIRS.items():
        if args.only and name != args.only:
            continue
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        settings = dataclasses.replace(CalibrationSettings(), max_seconds=args.max_seconds)
        result = calibrate(DATA / measured, REPO / "wif_samples" / draft, free=FREE, settings=settings)
        seconds = time.perf_counter() - t0
        report = result.report()
        stem = args.out / f"calibrate_{name}"
        report.pop("simulated")  # every point (3 MB): what weave-sim calibrate's CALIBRATED.json holds besides
        stem.with_suffix(".json").write_text(json.dumps(report, indent=1, allow_nan=False) + "\n")
        save_wif(result.draft, stem.with_suffix(".wif"))
        plot_calibration(result, stem.with_suffix(".png"), title=f"{measured} with {draft}")
        hemi = result.hemispherical.get("T", {})
        worst = max((abs(v["relative_difference"]), k) for k, v in hemi.items()) if hemi else (None, None)
        row = {"pair": name, "measured": measured, "draft": draft, "seconds": round(seconds, 1),
               "evaluations": len(result.trace), "stopped": result.stopped, "load_start": round(load, 2),
               "load_end": round(os.getloadavg()[0], 2),
               "train_log10_rms": result.metrics["train"].get("log10_rms"),
               "held_out_log10_rms": result.metrics["held_out"].get("log10_rms"),
               "reflection_log10_rms": result.metrics.get("reflection", {}).get("log10_rms"),
               "worst_hemispherical_T": worst[0], "worst_at_deg": worst[1], "verdict": result.verdict(),
               **{k: result.values[k] for k in FREE},
               **{f"{k}_determined": result.determined(k) for k in FREE}}
        rows.append(row)
        print(f"{name}: train {row['train_log10_rms']:.3f}, held out {row['held_out_log10_rms']:.3f}, "
              f"reflection {row['reflection_log10_rms']}, hemispherical T worst {worst[0]:.1%} at {worst[1]}°, "
              f"{seconds:.0f} s ({row['evaluations']} evaluations, {result.stopped}); load {load:.1f}; "
              f"{result.verdict()}", flush=True)
    if rows:
        path = args.out / "bench_calibrate.csv"
        if path.is_file():  # keep the other pairs' rows of an earlier run (--only)
            done = {r["pair"] for r in rows}
            with open(path, newline="") as fh:
                rows = [r for r in csv.DictReader(fh) if r["pair"] not in done] + rows
            rows.sort(key=lambda r: list(PAIRS).index(r["pair"]))
        with open(path, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
