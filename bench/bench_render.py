"""The curtain render: 640 × 480 at 64 spp with the weave_bsstdf plugin, and an animation's time per frame.

Renders :func:`weave_sim.render.render_scene.render_fabric` (what ``weave-sim render`` runs) with the
largest model (two-lobe-streak: two stretched lobes and two streaks, plus reflect-lobe and a
ballistic table), and in the same run the same scene with the stock-Mitsuba approximation that
``export --format mitsuba`` writes (a mask over a two-sided diffuse) as the baseline: what the
Python plugin costs against a built-in BSDF. Goal: the still in 60 s or less on the 2-core machine.

Usage::

    .venv/bin/python bench/bench_render.py [--frames 4] [--spp 64] [--variant llvm_ad_rgb]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GOAL_SECONDS = 60.0
STREAK = {"A_d": 0.25, "g_d": 0.2, "eta_d": 0.3, "A_s": 0.15, "g_s": 0.8, "eta_s": -0.25, "A_x": 0.06, "w_x": 0.12,
          "r_x": 0.35, "A_y": 0.05, "w_y": 0.25, "r_y": -0.2, "kappa": 0.4}
REFLECT = {"A_l": 0.2, "A_r": 0.1, "g_r": -0.4}
BALLISTIC = "0:0.3, 20:0.28, 40:0.18, 60:0.05, 80:0, 90:0"


def main(argv=None) -> int:
    sys.path.insert(0, str(REPO))
    from bench.results_io import machine, write_records
    from weave_sim.render.render_scene import RenderOptions, render_fabric

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=4)
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--variant", default=None)
    p.add_argument("--out", type=Path, default=REPO / "bench" / "results")
    args = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t, r = tmp / "T.json", tmp / "R.json"
        for path, model, side, values in ((t, "two-lobe-streak", "T", STREAK), (r, "reflect-lobe", "R", REFLECT)):
            path.write_text(json.dumps({"model": model, "side": side,
                                        "parameters": {k: {"value": v} for k, v in values.items()}}))
        stock = {"type": "mask", "opacity": 0.45, "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse"}}}
        cases = [("plugin still", {}, 1), ("stock approximation still (baseline)", {"bsdf": stock}, 1),
                 (f"plugin animation, {args.frames} frames", {}, args.frames)]
        for name, extra, frames in cases:
            load = os.getloadavg()[0]
            options = RenderOptions(spp=args.spp, frames=frames, variant=args.variant)
            result = render_fabric(tmp / "c.png", t, r, BALLISTIC, options, **extra)
            per_frame = result.seconds["frames"]
            rows.append({"case": name, "resolution": "640x480", "spp": args.spp, "frames": frames,
                         "total_s": result.seconds["total"], "first_frame_s": per_frame[0],
                         "later_frame_s": (sum(per_frame[1:]) / (len(per_frame) - 1)) if len(per_frame) > 1 else "",
                         "load_start": load, "load_end": os.getloadavg()[0], "machine": machine()})
            print(f"{name}: {result.seconds['total']:.1f} s in all, first frame {per_frame[0]:.1f} s"
                  + (f", later frames {rows[-1]['later_frame_s']:.1f} s each" if frames > 1 else "")
                  + f" (load {load:.1f} -> {rows[-1]['load_end']:.1f})", flush=True)
    plugin, stock = rows[0]["first_frame_s"], rows[1]["first_frame_s"]
    print(f"plugin / stock BSDF: {plugin / stock:.2f}x per frame; still goal <= {GOAL_SECONDS:.0f} s: "
          f"{'met' if rows[0]['total_s'] <= GOAL_SECONDS else 'NOT met'} ({rows[0]['total_s']:.1f} s)")
    write_records(args.out / "bench_render.csv", rows, float_format=".4g")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
